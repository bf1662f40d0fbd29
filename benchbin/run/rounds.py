"""Sequential runs in paired rounds: which trials come next, and where each comparison stands.

Round r holds trials ``[r * round_size, (r + 1) * round_size)`` of every condition (capped by the
condition's ``trials``), run by the reference and every policy whose comparison with it in that
condition is still undecided after the trials before the round. Every policy in a round meets the
same heaps (the trial seeds of ``jobs.py``). The rounds are a function of the recorded outcomes
only, so a resumed run replays the same rounds, skips what is on disk, and runs the rest; the
worker count and the order in which trials finish change nothing.

The family of decisions is every (condition, policy) pair against the reference; each is tested
at ``alpha / number of pairs`` (Bonferroni on e-values), so the chance of any wrong "different"
or "equivalent" in the run is at most ``alpha``.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..report.metric_registry import METRIC, paired_trial_values
from .jobs import TrialJob, trial_seed
from .sequential import assess_pair

TEST_NAME = (
    "a betting e-process on the paired per-trial differences (a uniform mixture of 20 bet sizes "
    "per side; valid at any stopping time by Ville's inequality), Bonferroni across comparisons"
)


def trial_value(trial: dict, attempts: list[dict], metric: str) -> float | None:
    """One trial's value for the comparison, in [0, 1]; None for a trial that ended in an error or
    whose value is undefined, so that its pair is left out (``metric_registry.paired_trial_values``,
    the report's definition too). ``success_rate``: successes / executed attempts (calls that
    returned no grasp execute nothing; a trial that executed nothing has none). ``percent_cleared``:
    the fraction of the heap removed."""
    if trial.get("stop_reason") == "error":
        return None
    m = METRIC.get(metric)
    if m is None or m.per_trial is None:
        raise ValueError(f"unknown sequential metric {metric!r}")
    executed = [a for a in attempts if a["reason"] != "no_grasp"]
    n0 = trial["n_objects_initial"]
    counts = SimpleNamespace(
        successes=np.array([sum(bool(a["success"]) for a in executed)], dtype=float),
        executed=np.array([len(executed)], dtype=float),
        n0=np.array([n0], dtype=float),
        removed=np.array([n0 - trial["n_objects_remaining"]], dtype=float),
    )
    v = float(paired_trial_values(m, counts)[0])
    return v if np.isfinite(v) else None


class SequentialPlan:
    """The rounds of one protocol's sequential comparison. ``values`` maps (condition, trial,
    policy label) to ``trial_value`` for every recorded trial."""

    def __init__(self, protocol):
        spec = protocol.sequential
        self.spec = spec
        self.protocol_seed = protocol.seed
        self.labels = [p.key for p in protocol.policy_entries()]
        self.reference = spec.reference
        self.others = [p for p in self.labels if p != spec.reference]
        self.caps = {c.name: c.trials for c in protocol.conditions}
        self.alpha_pair = spec.alpha / (len(self.caps) * len(self.others))

    def paired(self, values: dict, condition: str, policy: str, before: int | None = None) -> tuple[list, int]:
        """The differences policy - reference over the trials (below ``before``) both recorded, in
        trial order, and how many such trials were left out because one of the two has no value
        (it errored, or its value is undefined: ``trial_value``)."""
        diffs, excluded = [], 0
        t = 0
        while (
            (before is None or t < before)
            and (condition, t, self.reference) in values
            and (condition, t, policy) in values
        ):
            a, b = values[(condition, t, policy)], values[(condition, t, self.reference)]
            if a is None or b is None:
                excluded += 1
            else:
                diffs.append(a - b)
            t += 1
        return diffs, excluded

    def assess(self, values: dict, condition: str, policy: str, before: int | None = None):
        diffs, _ = self.paired(values, condition, policy, before)
        return assess_pair(diffs, self.alpha_pair, self.spec.margin)

    def round_jobs(self, r: int, values: dict) -> list[TrialJob]:
        """The jobs of round ``r``; every earlier round must be recorded in ``values``. Empty when
        every comparison is decided or has used its condition's trials."""
        start = r * self.spec.round_size
        jobs = []
        for cond, cap in self.caps.items():
            if start >= cap:
                continue
            active = [p for p in self.others if not self.assess(values, cond, p, before=start).resolved]
            if not active:
                continue
            running = [p for p in self.labels if p == self.reference or p in active]
            for t in range(start, min(start + self.spec.round_size, cap)):
                seed = trial_seed(self.protocol_seed, cond, t)
                jobs.extend(TrialJob(cond, t, p, seed) for p in running)
        return jobs

    def summary(self, values: dict, rounds: int, finished: bool) -> dict:
        """What run.json records under ``sequential``."""
        pairs = []
        for cond, cap in self.caps.items():
            for p in self.others:
                diffs, excluded = self.paired(values, cond, p)
                a = assess_pair(diffs, self.alpha_pair, self.spec.margin)
                trials = len(diffs) + excluded
                stopped_by = "test" if a.resolved else ("max_trials" if trials >= cap else None)
                pairs.append(
                    {
                        "condition": cond,
                        "policy": p,
                        "reference": self.reference,
                        "trials": trials,
                        "excluded_trials": excluded,
                        "max_trials": cap,
                        "stopped_by": stopped_by,
                        **a.to_dict(),
                    }
                )
        ref_trials = {c: sum(1 for (cc, _, p) in values if cc == c and p == self.reference) for c in self.caps}
        return {
            "test": TEST_NAME,
            "metric": self.spec.metric,
            "reference": self.reference,
            "alpha": self.spec.alpha,
            "alpha_per_pair": self.alpha_pair,
            "threshold": 1.0 / self.alpha_pair,
            "margin": self.spec.margin,
            "round_size": self.spec.round_size,
            "rounds": rounds,
            "finished": finished,
            "trials_run": sum(1 for _ in values),
            "trials_max": sum(self.caps.values()) * len(self.labels),
            "reference_trials": ref_trials,
            "fixed_design_power": 0.8,
            "pairs": pairs,
        }
