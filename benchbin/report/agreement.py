"""Agreement of the dynamic outcome with the quasi-static model's verdict on the same grasp.

An executed attempt may carry ``info.model_verdict`` (``benchbin.results.frames.MODEL_VERDICT``):
true when the wrench-space model accepts the grasp that was executed (collision-free approach and
robust epsilon > delta), false when it rejects it. Per policy over its judged attempts: the 2 x 2
confusion table (outcome x verdict) and the agreement rate, the fraction where they say the same.
"""

from __future__ import annotations


def agreement_rows(attempts, label_of) -> list[dict]:
    """One row per policy label (``label_of(run, policy)``) with judged attempts, in first-seen
    order. ``attempts``: a DataFrame with ``run``, ``policy``, ``reason``, ``success`` and
    ``model_verdict`` columns. Empty when no attempt carries a verdict."""
    judged = attempts[attempts["model_verdict"].notna() & (attempts["reason"] != "no_grasp")]
    out = {}
    for run, pol, ok, verdict in zip(judged["run"], judged["policy"], judged["success"], judged["model_verdict"]):
        r = out.setdefault(label_of(run, pol), {"policy": label_of(run, pol), "n": 0, "success_accept": 0,
                                                "success_reject": 0, "failure_accept": 0, "failure_reject": 0})
        r["n"] += 1
        r[f"{'success' if ok else 'failure'}_{'accept' if verdict else 'reject'}"] += 1
    for r in out.values():
        r["agreement"] = (r["success_accept"] + r["failure_reject"]) / r["n"]
    return list(out.values())
