"""Per (condition, policy) arrays the statistics resample: one entry per trial (the unit that is
resampled, since attempts on one heap are not independent) and one per scored attempt (for AP).

Every metric but AP is a ratio of per-trial sums, sum(num) / sum(den), as the metric registry
(``metric_registry.py``) defines it; ``metrics.summarise`` reads the same definitions, so a cell's
point values equal the report's rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .metric_registry import METRIC, NAMES, RATIO_NAMES

METRICS = NAMES  # every metric's name, in the registry's order
RATIO_METRICS = RATIO_NAMES
__all__ = ["Cell", "METRICS", "RATIO_METRICS", "build_cells"]


@dataclass
class Cell:
    run: str
    condition: str
    policy: str  # the policy's label in its run
    label: str  # how the report names it (the label, or "label (run)" when runs share labels)
    seeds: np.ndarray  # (T,) heap seed of each trial: the pairing key
    executed: np.ndarray  # (T,) executed attempts
    successes: np.ndarray
    plan_s: np.ndarray  # planning time of every call, no_grasp included
    n0: np.ndarray  # objects in the initial heap
    removed: np.ndarray
    cycle_s: float
    q: np.ndarray  # (A,) confidences of the executed attempts that have one
    y: np.ndarray  # (A,) their outcomes
    a_trial: np.ndarray  # (A,) index of each one's trial

    @property
    def n_trials(self) -> int:
        return len(self.seeds)

    def parts(self, metric: str) -> tuple[np.ndarray, np.ndarray]:
        """Per-trial numerator and denominator of a ratio metric (by its name in the registry)."""
        m = METRIC.get(metric)
        if m is None or m.parts is None:
            raise ValueError(f"not a ratio metric: {metric!r}")
        return m.parts(self)

    def subset(self, idx: np.ndarray) -> "Cell":
        """The cell restricted to the trials ``idx`` (in that order), attempts re-indexed."""
        idx = np.asarray(idx, dtype=int)
        where = np.full(self.n_trials, -1)
        where[idx] = np.arange(len(idx))
        keep = where[self.a_trial] >= 0
        return Cell(
            self.run,
            self.condition,
            self.policy,
            self.label,
            self.seeds[idx],
            self.executed[idx],
            self.successes[idx],
            self.plan_s[idx],
            self.n0[idx],
            self.removed[idx],
            self.cycle_s,
            self.q[keep],
            self.y[keep],
            where[self.a_trial[keep]],
        )


def build_cells(run, run_name: str, label_of) -> dict[tuple[str, str], Cell]:
    """One Cell per (condition, policy label) of a ``frames.Run`` that has at least one trial;
    ``label_of(policy)`` is the name the report gives the policy."""
    import pandas as pd

    cycle = float(run.protocol["timing"]["robot_cycle_s"])
    trials, attempts = run.trials, run.attempts
    executed = attempts[attempts["reason"] != "no_grasp"]
    per_uid = (
        pd.DataFrame(
            {
                "executed": executed.groupby("trial_uid").size(),
                "successes": executed.groupby("trial_uid")["success"].sum(),
                "plan_s": attempts.groupby("trial_uid")["plan_time_s"].sum(min_count=1),
            }
        )
        .reindex(trials["trial_uid"])
        .fillna(0.0)
    )
    scored = executed[executed["q"].notna()]
    out = {}
    for (cond, pol), t in trials.groupby(["condition", "policy"], sort=False):
        t = t.sort_values(["trial", "trial_uid"])
        uids = t["trial_uid"].to_numpy()
        pos = {u: i for i, u in enumerate(uids)}
        s = scored[scored["trial_uid"].isin(pos)]
        sums = per_uid.loc[uids]
        out[(cond, pol)] = Cell(
            run=run_name,
            condition=cond,
            policy=pol,
            label=label_of(pol),
            seeds=t["seed"].to_numpy(dtype=np.int64),
            executed=sums["executed"].to_numpy(float),
            successes=sums["successes"].to_numpy(float),
            plan_s=sums["plan_s"].to_numpy(float),
            n0=t["n_objects_initial"].to_numpy(float),
            removed=(t["n_objects_initial"] - t["n_objects_remaining"]).to_numpy(float),
            cycle_s=cycle,
            q=s["q"].to_numpy(float),
            y=s["success"].to_numpy(bool),
            a_trial=np.array([pos[u] for u in s["trial_uid"]], dtype=int),
        )
    return out
