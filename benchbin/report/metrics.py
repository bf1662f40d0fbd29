"""The report's rows: the registry's metrics (``metric_registry.py``) and the counts behind them
per (condition, policy) of a run's records, and picks per hour as the paper computes it."""

from __future__ import annotations

from collections import Counter, defaultdict

import numpy as np

from .average_precision import ap_undefined_reason, average_precision
from .metric_registry import PPH, REGISTRY, Totals

# the AP functions lived here before average_precision.py: learn/train_loop.py and the tests import them from here
__all__ = ["ap_undefined_reason", "average_precision", "picks_per_hour_of", "summarise"]


def picks_per_hour_of(successes: int, executed: int, plan_time_total_s: float, robot_cycle_s: float) -> float | None:
    """Successes per hour of robot time: every executed attempt costs a robot cycle, every call to
    the policy (also those that found no grasp) its planning time. When the policy always returns a
    grasp this is the paper's PPH, 3600 / (cycle + mean plan time) x success rate."""
    return PPH.value(Totals(successes, executed, plan_time_total_s, 0, 0, robot_cycle_s, np.empty(0), np.empty(0)))


def summarise(run) -> list[dict]:
    """One row per (condition, policy) in protocol order. ``attempts`` counts executed grasps;
    calls that returned no grasp are counted in ``no_grasp`` (they cost planning time, not a robot
    cycle, and are not failed grasps). Each metric of the registry is None where undefined; ``ap_reason``
    (a metric's ``undefined_key``) says why."""
    protocol = run.meta["protocol"]
    cycle = protocol["timing"]["robot_cycle_s"]
    cond_order = [c["name"] for c in protocol["conditions"]]
    pol_order = [p["label"] or p["name"] for p in protocol["policies"]]
    trials = defaultdict(list)
    for t in run.trials:
        trials[(t["condition"], t["policy"])].append(t)
    attempts = defaultdict(list)
    for a in run.attempts:
        attempts[(a["condition"], a["policy"])].append(a)
    rows = []
    for c in cond_order:
        for p in pol_order:
            ts, every = trials.get((c, p), []), attempts.get((c, p), [])
            ats = [a for a in every if a["reason"] != "no_grasp"]  # executed attempts
            scored = [a for a in ats if a["q"] is not None]
            plan_times = [a["plan_time_s"] for a in every if a["plan_time_s"] is not None]
            n0 = sum(t["n_objects_initial"] for t in ts)
            totals = Totals(
                successes=sum(bool(a["success"]) for a in ats),
                executed=len(ats),
                plan_s=float(np.sum(plan_times)),
                n0=n0,
                removed=sum(t["n_objects_initial"] - t["n_objects_remaining"] for t in ts),
                cycle_s=cycle,
                q=np.array([a["q"] for a in scored], dtype=float),
                y=np.array([a["success"] for a in scored], dtype=bool),
            )
            row = {
                "condition": c,
                "policy": p,
                "trials": len(ts),
                "attempts": totals.executed,
                "no_grasp": len(every) - totals.executed,
                "successes": totals.successes,
            }
            for m in REGISTRY:
                row[m.name] = m.value(totals)
                if m.undefined_key:
                    row[m.undefined_key] = m.undefined_reason(totals)
            row.update(
                {
                    "mean_plan_time_s": float(np.mean(plan_times)) if plan_times else None,
                    "trial_errors": sum(1 for t in ts if t["stop_reason"] == "error"),
                    "reasons": dict(Counter(a["reason"] for a in every)),
                    "stop_reasons": dict(Counter(t["stop_reason"] for t in ts)),
                }
            )
            rows.append(row)
    return rows
