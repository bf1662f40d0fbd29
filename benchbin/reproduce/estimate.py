"""How long a stage will take: its units (``Stage.units``) times seconds per unit, from the rate
this chain measured on its finished stages of the same family when it has one, else from the
reference rates below (measured on the project's 2-core machines, the sources named; they are
upper bounds there, most runs shared the cores).

A family's rate is seconds of the whole stage per unit, its fixed costs spread over the units (a
smoke run's rates are mostly fixed cost, so they overestimate a larger chain: each chain keeps its
own).
"""

from __future__ import annotations

from dataclasses import dataclass

#: family -> (seconds per unit, where the figure comes from)
REFERENCE_RATES: dict[str, tuple[float, str]] = {
    "dexnet20-datapoint": (
        0.0015,
        "dataset-dexnet20: 150,000 datapoints in 2.5 min with warm grasp databases (findings/datasets-and-training.md),"
        " plus the databases",
    ),
    "dexnet21-rollout+image": (
        0.71,
        "dataset-dexnet21 eps 0.9: 4,000 rollouts with 5 image candidates per state in 47 min on 2 workers",
    ),
    "dexnet21-rollout": (0.18, "dataset-dexnet21 eps 0.9: 8,000 rollouts of actions alone in 23.7 min on 2 workers"),
    "train-scratch": (0.0027, "train-dexnet20: 310-390 crops/s (train-dexnet21-supervised: ~410 crops/s)"),
    "train-frozen": (
        0.003,
        "train-dexnet21-eps0.9: 10 frozen-conv epochs of 128,064 crops in 63 min, feature pass included",
    ),
    "baseline-fit": (0.0012, "train-svm: 2.7 min and train-rf: 2.4 min on 136,735 training rows, features included"),
    "classification": (0.006, "table1: two fits and four scorings, about 6 min on 59,053 datapoints"),
    "trials": (2.2, "table2 rows: 180 trials of heaps of 5 in 6.5 min on 2 workers (findings/table2-analysis.md)"),
    "trials-qs": (
        3.2,
        "table2 under quasi_static: 300 trials of heaps of 5 in 16.1 min on 2 workers, sharing the cores "
        "(findings/judges.md)",
    ),
    "trials-typical": (
        100.0,
        "table3: 30 trials of heaps of 10 and 20 in 50 min (soft bodies; findings/object-sets.md)",
    ),
    "claims": (2.0, "the six verdicts' bootstraps: seconds"),
}

#: datapoints a Dex-Net 2.1 rollout gives (findings/datasets-and-training.md), for the size of a
#: dataset not made yet: with 5 image candidates per state (160,123 from 4,000 rollouts), or its
#: executed actions alone (59,053 from 8,000)
DATAPOINTS_PER_ROLLOUT = {True: 40.0, False: 7.4}


def expected_datapoints(spec) -> float | None:
    """The datapoints a dataset section asks for: a 2.0 dataset's ``max_datapoints`` (its objects may
    give fewer), a 2.1 dataset's rollouts times the datapoints a rollout gives."""
    if spec.kind == "dexnet-2.1":
        return spec.rollouts * DATAPOINTS_PER_ROLLOUT[spec.image_grasps is not None]
    return None if spec.max_datapoints is None else float(spec.max_datapoints)


@dataclass
class Estimate:
    seconds: float | None
    source: str  # "measured" (this chain) or "reference", or why there is none

    def text(self) -> str:
        if self.seconds is None:
            return f"no estimate ({self.source})"
        return f"~{duration(self.seconds)} ({self.source})"


def measured_rates(states: dict[str, dict], families: dict[str, str]) -> dict[str, float]:
    """Seconds per unit by family, over this chain's stages that ran to the end (``states``: stage
    name -> state, ``families``: stage name -> family)."""
    total: dict[str, list[float]] = {}
    for name, st in states.items():
        if st.get("status") == "done" and st.get("units") and st.get("elapsed_s") is not None:
            t = total.setdefault(families.get(name, ""), [0.0, 0.0])
            t[0] += float(st["elapsed_s"])
            t[1] += float(st["units"])
    return {f: s / u for f, (s, u) in total.items() if u > 0}


def estimate(family: str, units: float | None, measured: dict[str, float]) -> Estimate:
    if units is None:
        return Estimate(None, "its size is known once its inputs are made")
    if family in measured:
        return Estimate(units * measured[family], f"measured here: {measured[family]:.3g} s per unit")
    if family in REFERENCE_RATES:
        return Estimate(units * REFERENCE_RATES[family][0], "reference rate")
    return Estimate(None, f"no rate for {family or 'this stage'} yet")


def duration(seconds: float) -> str:
    """A duration in words: ``42 s``, ``3.5 min``, ``2.1 h``, ``3.2 days``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    if seconds < 172800:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


def clock(seconds: float) -> str:
    """``h:mm:ss``."""
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"
