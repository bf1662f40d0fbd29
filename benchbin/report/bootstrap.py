"""The cluster bootstrap over trials, vectorised.

A replicate draws T trials with replacement; it is stored as a (B, T) matrix of how often each
trial was drawn (integer draws counted with one ``bincount``), so every ratio metric of every
replicate is two matrix-vector products and AP is a weighted step-function area computed for all
replicates at once (attempts weighted by their trial's count; sorted once). Replicates are made in
blocks to bound memory.
"""

from __future__ import annotations

import numpy as np

from .cells import RATIO_METRICS, Cell, ratio
from .metrics import ap_undefined_reason, average_precision
from .stats import percentile_interval

BLOCK_ELEMENTS = 4_000_000  # replicates x attempts held at once by the AP replicates


def resample_counts(rng: np.random.Generator, n: int, b: int) -> np.ndarray:
    """(b, n) draw counts of b bootstrap resamples of n units: row sums are n."""
    draws = rng.integers(0, n, size=(b, n))
    flat = (draws + n * np.arange(b)[:, None]).ravel()
    return np.bincount(flat, minlength=b * n).reshape(b, n).astype(np.float64)


def weighted_average_precision(scores: np.ndarray, labels: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """AP (``metrics.average_precision``) of every row of ``weights`` (R, N): each attempt counted
    ``weights[r, i]`` times. Attempts with equal score form one threshold; a row without a
    weighted positive gives NaN."""
    s = np.asarray(scores, dtype=float)
    y = np.asarray(labels, dtype=float)
    w = np.atleast_2d(np.asarray(weights, dtype=float))
    if len(s) == 0:
        return np.full(len(w), np.nan)
    order = np.argsort(-s, kind="mergesort")
    s, y, w = s[order], y[order], w[:, order]
    last = np.r_[np.flatnonzero(np.diff(s)), len(s) - 1]
    tp = np.cumsum(w * y, axis=1)[:, last]
    n = np.cumsum(w, axis=1)[:, last]
    pos = tp[:, -1:]
    precision = np.divide(tp, n, out=np.zeros_like(tp), where=n > 0)
    recall = np.divide(tp, pos, out=np.zeros_like(tp), where=pos > 0)
    step = np.diff(recall, axis=1, prepend=0.0)
    ap = np.sum(step * precision, axis=1)
    ap[pos[:, 0] <= 0] = np.nan
    return ap


def ap_replicates(q: np.ndarray, y: np.ndarray, a_group: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """AP of each replicate whose (B, G) group counts weight attempts by ``counts[:, a_group]``."""
    b = len(counts)
    step = max(1, BLOCK_ELEMENTS // max(1, len(q)))
    return np.concatenate([weighted_average_precision(q, y, counts[i:i + step][:, a_group])
                           for i in range(0, b, step)]) if b else np.zeros(0)


def ratio_replicates(num: np.ndarray, den: np.ndarray, counts: np.ndarray) -> np.ndarray:
    d = counts @ den
    return np.divide(counts @ num, d, out=np.full(len(counts), np.nan), where=d > 0)


def point_values(cell: Cell) -> dict[str, float | None]:
    out = {m: ratio(*cell.parts(m)) for m in RATIO_METRICS}
    out["ap"] = None if ap_undefined_reason(cell.q, cell.y) else average_precision(cell.q, cell.y)
    return out


def cell_intervals(cell: Cell, b: int, rng: np.random.Generator) -> dict[str, tuple[float, float] | None]:
    """95 % percentile intervals of every metric by the cluster bootstrap over the cell's trials;
    None where the metric is undefined or the cell has fewer than 2 trials (one heap says nothing
    about the spread between heaps)."""
    point = point_values(cell)
    if cell.n_trials < 2:
        return {m: None for m in point}
    counts = resample_counts(rng, cell.n_trials, b)
    out = {m: percentile_interval(ratio_replicates(*cell.parts(m), counts)) if point[m] is not None else None
           for m in RATIO_METRICS}
    out["ap"] = percentile_interval(ap_replicates(cell.q, cell.y, cell.a_trial, counts)) \
        if point["ap"] is not None else None
    return out
