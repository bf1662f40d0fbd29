"""The report's metrics per (condition, policy), one ``Metric`` each: the key it has in the JSON,
the column title, how it is computed, its interval, which way is better and how it is printed.

Tables, cells, comparisons, the paper's numbers, the sequential section and the JSON rows read
this list; adding a metric is one entry in ``REGISTRY`` (a new ``kind`` also needs its
replicates in ``bootstrap.py`` and its permutation null in ``compare.py``).

A metric is computed from what a (condition, policy)'s trials leave: executed attempts,
successes, the planning time of every call (no-grasp calls included), objects in the initial heap
and removed, the robot cycle, and the confidences q and outcomes of the scored executed attempts.
A ``Cell`` holds these per trial (arrays: their sums give the value, resampling the trials gives
the interval); ``Totals`` holds them summed (``metrics.summarise``). The same definition serves
both, so a cell's value equals the report row's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .average_precision import ap_undefined_reason, average_precision

RATIO = "ratio"  # sum over trials of a numerator / sum of a denominator (attempts on a heap are not independent)
RANKING = "ranking"  # average precision of q against the outcomes of the scored executed attempts
CLUSTER_BOOTSTRAP = "cluster bootstrap over trials (studentized)"  # bootstrap.ratio_interval
# AP: bootstrap.ap_interval
CLUSTER_JACKKNIFE = "cluster bootstrap over trials (studentized, jackknife standard errors)"


@dataclass(frozen=True)
class Totals:
    """What a metric is computed from, summed over a (condition, policy)'s trials (a ``Cell`` has
    the same fields per trial)."""

    successes: float
    executed: float  # executed attempts (calls that returned no grasp execute nothing)
    plan_s: float  # planning time of every call
    n0: float  # objects in the initial heaps
    removed: float
    cycle_s: float  # robot motion per executed attempt
    q: np.ndarray  # confidences of the executed attempts that have one
    y: np.ndarray  # their outcomes


def ratio(num, den) -> float | None:
    """sum(num) / sum(den); None where the denominator sums to 0."""
    d = float(np.sum(den))
    return float(np.sum(num)) / d if d > 0 else None


@dataclass(frozen=True)
class Metric:
    name: str  # the JSON key: a row's value, ``<name>_ci``, a comparison's ``metric``
    label: str  # column title
    short: str  # its name in running text ("AP n/a for ...")
    definition: str  # how it is computed, in words (docs/reports.md lists them)
    kind: str  # RATIO or RANKING
    higher_is_better: bool
    scale: int  # printed as scale x value (100: a fraction printed in %)
    decimals: int  # printed decimals of scale x value (the paper's numbers: none)
    parts: Callable[[Any], tuple] | None = None  # RATIO: (numerator, denominator) of a Cell or Totals
    interval: str = CLUSTER_BOOTSTRAP  # the row's ``<name>_ci`` and the comparisons' paired intervals
    wilson: tuple[str, str] | None = None  # row fields (k, n): also a Wilson interval, units independent
    undefined_key: str | None = None  # the row field (after the value) saying why the value is None
    in_paper: bool = True  # the paper's Tables 2-3 print it (their columns: the registry's order)
    power: bool = False  # its comparisons carry the power analysis (power.py: the success rate's)
    per_trial: str | None = None  # the sequential comparison's per-trial value, in words (None: not offered)
    fraction: float = 1.0  # scale of a per-trial value to a fraction in [0, 1] (``paired_trial_values``)

    @property
    def ci_key(self) -> str:
        return f"{self.name}_ci"

    @property
    def wilson_key(self) -> str:
        return f"{self.name}_wilson"

    def value(self, x) -> float | None:
        """The metric of a Cell or Totals ``x``; None where undefined."""
        if self.kind == RATIO:
            return ratio(*self.parts(x))
        return None if ap_undefined_reason(x.q, x.y) else average_precision(x.q, x.y)

    def undefined_reason(self, x) -> str | None:
        """Why ``value(x)`` is None (None where it is defined)."""
        if self.kind == RATIO:
            return "no attempt or object to count" if float(np.sum(self.parts(x)[1])) <= 0 else None
        return ap_undefined_reason(x.q, x.y)

    def text(self, x, whole: bool = False) -> str:
        """``x`` as the tables print it: scale x value with ``decimals`` (``whole``: none); "-" for None."""
        return "-" if x is None else f"{self.scale * x:.{0 if whole else self.decimals}f}"

    def difference_text(self, d: float) -> str:
        """A difference of two values, signed."""
        return f"{self.scale * d:+.{self.decimals}f}"

    def from_paper(self, printed) -> float | None:
        """A value as the paper prints it (scale x value; None for N/A) as the metric's value."""
        return None if printed is None else printed / self.scale


SUCCESS_RATE = Metric(
    "success_rate",
    "Success %",
    "success rate",
    "successes / executed attempts",
    RATIO,
    higher_is_better=True,
    scale=100,
    decimals=1,
    parts=lambda c: (c.successes, c.executed),
    wilson=("successes", "attempts"),
    power=True,
    per_trial="per-trial success rate",
)
AP = Metric(
    "ap",
    "AP %",
    "AP",
    "average precision of q against the outcomes of the scored executed attempts",
    RANKING,
    higher_is_better=True,
    scale=100,
    decimals=1,
    interval=CLUSTER_JACKKNIFE + ", attempts weighted by their trial's draws",
    undefined_key="ap_reason",
)
PERCENT_CLEARED = Metric(
    "percent_cleared",
    "% Cleared",
    "% cleared",
    "100 x objects removed / objects in the initial heaps",
    RATIO,
    higher_is_better=True,
    scale=1,
    decimals=1,
    parts=lambda c: (100.0 * c.removed, c.n0),
    per_trial="per-trial fraction of the heap cleared",
    fraction=0.01,
)
PPH = Metric(
    "pph",
    "PPH",
    "PPH",
    "3600 x successes / (executed attempts x robot cycle + planning time of every call)",
    RATIO,
    higher_is_better=True,
    scale=1,
    decimals=0,
    parts=lambda c: (3600.0 * c.successes, c.executed * c.cycle_s + c.plan_s),
)

REGISTRY: tuple[Metric, ...] = (SUCCESS_RATE, AP, PERCENT_CLEARED, PPH)  # the tables' column order
METRIC = {m.name: m for m in REGISTRY}
NAMES = tuple(METRIC)
RATIO_NAMES = tuple(m.name for m in REGISTRY if m.kind == RATIO)


def metric(name: str) -> Metric:
    if name not in METRIC:
        raise ValueError(f"unknown metric {name!r} (known: {', '.join(NAMES)})")
    return METRIC[name]


def paired_trial_values(m: Metric, x) -> np.ndarray:
    """The value of each trial of ``x`` (a Cell, or per-trial arrays with its fields) for a paired
    comparison of the ratio metric ``m``: its numerator / denominator times ``m.fraction`` (a
    fraction in [0, 1] for the success rate and % cleared; PPH stays per hour); NaN where the
    denominator is 0 (a trial that executed nothing has no success rate).

    The one definition of a paired trial, used by the report's paired comparison
    (``compare.compare_cells``) and the sequential design (``run/rounds.trial_value``): a pair in
    which either trial's value is NaN is left out of that metric's comparison in both. Why not
    score an empty trial 0: the success rate is a rate per executed attempt, and a trial that
    executed nothing has no attempt to count; scoring it 0 would make the sequential mean a
    different quantity from the report's successes / attempts and could reverse its sign. What such
    a trial did (nothing) shows in % cleared and PPH, whose denominators are not 0."""
    if m.kind != RATIO:
        raise ValueError(f"{m.name}: paired trial values are defined for ratio metrics only")
    num, den = (np.asarray(v, dtype=float) for v in m.parts(x))
    num, den = np.broadcast_arrays(num, den)
    out = np.full(den.shape, np.nan)
    ok = den > 0
    out[ok] = m.fraction * num[ok] / den[ok]
    return out


def registry_markdown() -> str:
    """The registry as the Markdown table of docs/reports.md (tests/unit/test_metrics.py checks it)."""
    lines = [
        "| key | column | computed as | interval | higher is better |",
        "|---|---|---|---|---|",
    ]
    for m in REGISTRY:
        extra = f"; Wilson over `{m.wilson[1]}` in the details" if m.wilson else ""
        better = "yes" if m.higher_is_better else "no"
        lines.append(f"| `{m.name}` | {m.label} | {m.definition} | {m.interval}{extra} | {better} |")
    return "\n".join(lines)
