"""Average precision of a policy's confidence q against the outcomes of its executed grasps, and
why it is undefined where it is (the paper prints N/A there)."""

from __future__ import annotations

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
