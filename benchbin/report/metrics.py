"""The paper's metrics per (condition, policy): success rate, average precision of q against
outcomes, percent cleared and picks per hour."""

from __future__ import annotations

from collections import Counter, defaultdict

import numpy as np


def average_precision(scores, labels) -> float | None:
    """Area under the precision-recall curve as a step function over distinct thresholds (the
    definition of scikit-learn's ``average_precision_score``). None when there is no positive."""
    s = np.asarray(scores, dtype=float)
    y = np.asarray(labels, dtype=bool)
    if len(s) == 0 or not y.any():
        return None
    order = np.argsort(-s, kind="mergesort")
    s, y = s[order], y[order]
    last_of_group = np.r_[np.flatnonzero(np.diff(s)), len(s) - 1]
    tp = np.cumsum(y)[last_of_group]
    n = last_of_group + 1
    precision = tp / n
    recall = tp / y.sum()
    prev = np.r_[0.0, recall[:-1]]
    return float(np.sum((recall - prev) * precision))


def ap_undefined_reason(scores, labels) -> str | None:
    """Why AP means nothing for these executed attempts (None when it is defined): no attempt, no
    confidence q, one q for every attempt (nothing is ranked: the paper prints N/A), or no success."""
    s = np.asarray(scores, dtype=float)
    if len(s) == 0:
        return "no scored grasp (the policy gives no confidence q, or executed nothing)"
    if len(s) > 1 and np.all(s == s[0]):
        return f"q is constant ({s[0]:.3g}): it ranks no grasp above another"
    if not np.asarray(labels, dtype=bool).any():
        return "no successful grasp"
    return None


def picks_per_hour_of(successes: int, executed: int, plan_time_total_s: float, robot_cycle_s: float) -> float | None:
    """Successes per hour of robot time: every executed attempt costs a robot cycle, every call to
    the policy (also those that found no grasp) its planning time. When the policy always returns a
    grasp this is the paper's PPH, 3600 / (cycle + mean plan time) x success rate."""
    total = executed * robot_cycle_s + plan_time_total_s
    return 3600.0 * successes / total if total > 0 else None


def summarise(run) -> list[dict]:
    """One row per (condition, policy) in protocol order. ``attempts`` counts executed grasps;
    calls that returned no grasp are counted in ``no_grasp`` (they cost planning time, not a robot
    cycle, and are not failed grasps). ``ap`` is None where AP is undefined, ``ap_reason`` says why."""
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
            n_att = len(ats)
            succ = sum(bool(a["success"]) for a in ats)
            rate = succ / n_att if n_att else None
            scored = [a for a in ats if a["q"] is not None]
            ap_reason = ap_undefined_reason([a["q"] for a in scored], [a["success"] for a in scored])
            ap = None if ap_reason else average_precision([a["q"] for a in scored], [a["success"] for a in scored])
            n0 = sum(t["n_objects_initial"] for t in ts)
            cleared = sum(t["n_objects_initial"] - t["n_objects_remaining"] for t in ts)
            plan_times = [a["plan_time_s"] for a in every if a["plan_time_s"] is not None]
            mean_plan = float(np.mean(plan_times)) if plan_times else 0.0
            rows.append(
                {
                    "condition": c,
                    "policy": p,
                    "trials": len(ts),
                    "attempts": n_att,
                    "no_grasp": len(every) - n_att,
                    "successes": succ,
                    "success_rate": rate,
                    "ap": ap,
                    "ap_reason": ap_reason,
                    "percent_cleared": 100.0 * cleared / n0 if n0 else None,
                    "pph": picks_per_hour_of(succ, n_att, float(np.sum(plan_times)), cycle) if every else None,
                    "mean_plan_time_s": mean_plan if plan_times else None,
                    "trial_errors": sum(1 for t in ts if t["stop_reason"] == "error"),
                    "reasons": dict(Counter(a["reason"] for a in every)),
                    "stop_reasons": dict(Counter(t["stop_reason"] for t in ts)),
                }
            )
    return rows
