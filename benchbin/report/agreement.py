"""Agreement of the dynamic outcome with the quasi-static model's verdict on the same grasp.

An executed attempt may carry ``info.model_verdict`` (``benchbin.results.frames.MODEL_VERDICT``):
true when the wrench-space model accepts the grasp that was executed (collision-free approach and
robust epsilon > delta), false when it rejects it, and ``info.quasi_static`` with the model's reason
(``collision`` with ``collides_with``, ``missed``, ``epsilon_below_threshold``). Per group (policy
label, optionally split by condition or friction) over its judged attempts: the 2 x 2 confusion
table (outcome x verdict), the agreement rate (the fraction where they say the same), the model's
precision (of the grasps it accepts, the fraction that lift) and recall (of the grasps that lift,
the fraction it accepts) as a predictor of a lift, each with a Wilson interval, and the reasons
behind the disagreements: the model's reason where a rejected grasp lifted, the dynamic outcome
where an accepted grasp did not.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from .stats import wilson

# friction bins of ``by="friction"`` (the same edges as the README's fidelity tables)
FRICTION_EDGES = (0.0, 0.2, 0.35, 0.5, 0.7)
BY = ("policy", "condition", "friction")


def friction_bin(mu) -> str:
    if mu is None or not np.isfinite(mu):
        return "unknown"
    edges = list(FRICTION_EDGES)
    for lo, hi in zip(edges, edges[1:]):
        if lo <= mu < hi:
            return f"[{lo:g}, {hi:g})"
    return f"[{edges[-1]:g}, 1]"


def model_reason(info: dict) -> str:
    """The recorded quasi-static verdict's reason, a collision naming what it hit (table, bin wall, object)."""
    qs = info.get("quasi_static") if isinstance(info, dict) else None
    if not isinstance(qs, dict):
        return "unknown"
    reason = str(qs.get("reason", "unknown"))
    hits = qs.get("collides_with")
    if reason == "collision" and hits:
        kinds = sorted(
            {"table" if h == "table" else "bin wall" if str(h).startswith("bin") else "object" for h in hits}
        )
        reason += f" ({', '.join(kinds)})"
    return reason


def _dynamic_reason(reason: str, info: dict) -> str:
    gap = info.get("gap_m") if isinstance(info, dict) else None
    if reason == "slipped" and isinstance(gap, (int, float)):
        return "slipped (jaws closed fully)" if gap < 1e-3 else "slipped"
    return reason


def agreement_rows(attempts, label_of, by: str = "policy", trials=None, conditions=None) -> list[dict]:
    """One row per group with judged attempts, in first-seen order. ``attempts``: a DataFrame with
    ``run``, ``policy``, ``reason``, ``success``, ``model_verdict`` and ``info`` columns (and
    ``condition``, ``trial_uid`` for ``by`` = condition / friction; friction is the trial's
    ``info.friction`` from ``trials``; ``conditions``, the order of condition rows, else by name).
    ``label_of(run, policy)`` names a policy. Empty when no attempt carries a verdict."""
    if by not in BY:
        raise ValueError(f"by must be one of {', '.join(BY)} (got {by!r})")
    judged = attempts[attempts["model_verdict"].notna() & (attempts["reason"] != "no_grasp")]
    if by == "friction":
        if trials is None:
            raise ValueError("by='friction' needs the trials table (their info.friction)")
        mu = {(r, u): (i or {}).get("friction") for r, u, i in zip(trials["run"], trials["trial_uid"], trials["info"])}
        groups = [friction_bin(mu.get((r, u))) for r, u in zip(judged["run"], judged["trial_uid"])]
    elif by == "condition":
        groups = list(judged["condition"])
    else:
        groups = [None] * len(judged)
    out: dict = {}
    cols = zip(
        judged["run"],
        judged["policy"],
        judged["success"],
        judged["model_verdict"],
        judged["reason"],
        judged["info"],
        groups,
    )
    for run, pol, ok, verdict, reason, info, group in cols:
        label = label_of(run, pol)
        r = out.setdefault(
            (label, group),
            {
                "policy": label,
                **({by: group} if by != "policy" else {}),
                "n": 0,
                "success_accept": 0,
                "success_reject": 0,
                "failure_accept": 0,
                "failure_reject": 0,
                "lifted_but_rejected": Counter(),
                "accepted_but_failed": Counter(),
            },
        )
        r["n"] += 1
        r[f"{'success' if ok else 'failure'}_{'accept' if verdict else 'reject'}"] += 1
        info = info if isinstance(info, dict) else {}
        if ok and not verdict:
            r["lifted_but_rejected"][model_reason(info)] += 1
        elif verdict and not ok:
            r["accepted_but_failed"][_dynamic_reason(reason, info)] += 1
    rows = []
    for r in out.values():
        sa, fa, sr = r["success_accept"], r["failure_accept"], r["success_reject"]
        agree = sa + r["failure_reject"]
        r["agreement"] = agree / r["n"]
        r["agreement_wilson"] = wilson(agree, r["n"])
        r["precision"] = sa / (sa + fa) if sa + fa else None
        r["precision_wilson"] = wilson(sa, sa + fa)
        r["recall"] = sa / (sa + sr) if sa + sr else None
        r["recall_wilson"] = wilson(sa, sa + sr)
        for key in ("lifted_but_rejected", "accepted_but_failed"):
            r[key] = dict(r[key].most_common())
        rows.append(r)
    if by != "policy":  # each group's policies together, groups in order
        order = {p: i for i, p in enumerate(dict.fromkeys(r["policy"] for r in rows))}
        rows.sort(key=lambda r: (_group_key(by, r[by], conditions), order[r["policy"]]))
    return rows


def _group_key(by: str, group, conditions):
    known = [friction_bin(e) for e in FRICTION_EDGES] if by == "friction" else list(conditions or [])
    return (known.index(group), "") if group in known else (len(known), str(group))
