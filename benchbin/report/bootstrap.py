"""The cluster bootstrap over trials, vectorised.

A replicate draws T trials with replacement; it is stored as a (B, T) matrix of how often each
trial was drawn (integer draws counted with one ``bincount``), so every ratio metric of every
replicate is two matrix-vector products and AP is a weighted step-function area computed for all
replicates at once (attempts weighted by their trial's count; sorted once; two matrix products).

Every metric's interval, and a paired difference's, is the studentized (bootstrap-t) interval of
``stats.studentized_interval``. Each replicate's standard error is, for a ratio metric, the
delta-method (linearised) one of the ratio estimator on its resampled trials; for AP, which has
none in closed form, the leave-one-trial-out jackknife's on that replicate (``replicate_jackknife_se``).
A difference's t quantiles are never narrower than t(n - 1)'s. Their coverage at 5-60 trials:
docs/findings/statistics.md (bench/experiments/interval_coverage.py).
"""

from __future__ import annotations

import numpy as np

from .cells import Cell
from .metric_registry import RATIO, REGISTRY, Metric, paired_trial_values
from .stats import studentized_interval

BLOCK_ELEMENTS = 4_000_000  # replicates x thresholds held at once by the AP replicates


def resample_counts(rng: np.random.Generator, n: int, b: int) -> np.ndarray:
    """(b, n) draw counts of b bootstrap resamples of n units: row sums are n."""
    draws = rng.integers(0, n, size=(b, n))
    flat = (draws + n * np.arange(b)[:, None]).ravel()
    return np.bincount(flat, minlength=b * n).reshape(b, n).astype(np.float64)


def unit_weighted_ap(scores: np.ndarray, labels: np.ndarray, unit: np.ndarray, u: np.ndarray) -> np.ndarray:
    """AP (``metrics.average_precision``) of every row of ``u`` (R, U): attempt i counted
    ``u[r, unit[i]]`` times (its trial's bootstrap count, or a permutation's 0/1). Attempts with
    equal score form one threshold; a row without a weighted positive gives NaN.

    Only thresholds that hold a positive add to AP (recall steps there), so the weighted true
    positives and attempt counts are needed at those thresholds only: both are ``u`` times a small
    (units x positive thresholds) matrix of cumulative counts, one matrix product each."""
    s = np.asarray(scores, dtype=float)
    y = np.asarray(labels, dtype=bool)
    u = np.atleast_2d(np.asarray(u, dtype=float))
    if not y.any():
        return np.full(len(u), np.nan)
    order = np.argsort(-s, kind="mergesort")
    s, y, unit = s[order], y[order], np.asarray(unit, dtype=int)[order]
    group = np.r_[0, np.cumsum(np.diff(s) != 0)]  # threshold index of each sorted attempt
    pos_groups = np.unique(group[y])  # thresholds that hold a positive
    k = np.searchsorted(pos_groups, group)  # first positive threshold at or after each attempt
    keep = k < len(pos_groups)
    n_units, g = u.shape[1], len(pos_groups)
    seen = np.zeros((n_units, g))
    np.add.at(seen, (unit[keep], k[keep]), 1.0)
    hits = np.zeros((n_units, g))
    np.add.at(hits, (unit[y], k[y]), 1.0)
    seen, cum_hits = np.cumsum(seen, axis=1), np.cumsum(hits, axis=1)
    step = max(1, BLOCK_ELEMENTS // g)
    out = []
    for i in range(0, len(u), step):
        blk = u[i : i + step]
        tp, n = blk @ cum_hits, blk @ seen
        total = tp[:, -1:]
        gain = blk @ hits  # the recall step at each threshold: tp's increments, without a diff
        precision = np.divide(tp, n, out=np.zeros_like(tp), where=n > 0)
        ap = np.divide(
            np.sum(gain * precision, axis=1), total[:, 0], out=np.full(len(blk), np.nan), where=total[:, 0] > 0
        )
        out.append(ap)
    return np.concatenate(out)


def weighted_average_precision(scores: np.ndarray, labels: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """AP of every row of per-attempt ``weights`` (R, N)."""
    return unit_weighted_ap(scores, labels, np.arange(len(scores)), weights)


def ap_replicates(q: np.ndarray, y: np.ndarray, a_trial: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """AP of each bootstrap replicate: attempts weighted by their trial's count in ``counts`` (B, T)."""
    return unit_weighted_ap(q, y, a_trial, counts)


JACKKNIFE_ELEMENTS = 8_000_000  # replicates x trials x trials: about 0.63 of it held as leave-out weights


def replicate_jackknife_se(stat, counts: np.ndarray) -> np.ndarray:
    """The leave-one-draw-out jackknife standard error of ``stat`` in every row of ``counts`` (B, T):
    ``stat`` maps a weights matrix (R, T) of trials to R values. A row with counts c_j leaves out one
    draw of each drawn trial j (c_j identical leave-outs), se^2 = (T - 1) / T sum_j c_j (v_j - v)^2,
    v = sum_j c_j v_j / T; undefined (NaN) leave-outs are left out of the sum and of v's weights.
    With ``counts`` a row of ones it is the ordinary leave-one-trial-out jackknife of the sample."""
    counts = np.atleast_2d(np.asarray(counts, dtype=float))
    b, n = counts.shape
    out = np.full(b, np.nan)
    per = max(1, JACKKNIFE_ELEMENTS // (n * n))
    for i in range(0, b, per):
        blk = counts[i : i + per]
        rep, unit = np.nonzero(blk > 0)
        rows = blk[rep].copy()
        rows[np.arange(len(rep)), unit] -= 1.0
        v = np.asarray(stat(rows), dtype=float)
        w = np.where(np.isfinite(v), blk[rep, unit], 0.0)
        v = np.where(np.isfinite(v), v, 0.0)
        wsum = np.bincount(rep, w, minlength=len(blk))
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.bincount(rep, w * v, minlength=len(blk)) / wsum
            ss = np.bincount(rep, w * (v - mean[rep]) ** 2, minlength=len(blk))
            out[i : i + len(blk)] = np.where(wsum > 1, np.sqrt((n - 1) / n * ss * n / wsum), np.nan)
    return out


def ap_interval(stat, n: int, counts: np.ndarray, difference: bool) -> tuple[float, float] | None:
    """The 95 % studentized cluster-bootstrap interval of an AP (``difference`` False: clipped to
    [0, 1]) or of a paired difference of two (True: t* no narrower than t(n - 1)'s, as for the
    ratios' differences; clipped to [-1, 1]). ``stat`` maps trial weights (R, n) to R values; the
    sample's and every replicate's standard error are leave-one-trial-out jackknife ones
    (``replicate_jackknife_se``)."""
    ones = np.ones((1, n))
    value = float(stat(ones)[0])
    se = float(replicate_jackknife_se(stat, ones)[0])
    star, se_star = stat(counts), replicate_jackknife_se(stat, counts)
    bounds = (-1.0, 1.0) if difference else (0.0, 1.0)
    return studentized_interval(value, se, star, se_star, n, bounds, t_floor=difference)


def ratio_replicates(num: np.ndarray, den: np.ndarray, counts: np.ndarray) -> np.ndarray:
    d = counts @ den
    return np.divide(counts @ num, d, out=np.full(len(counts), np.nan), where=d > 0)


def ratio_terms_se(terms: list[tuple[float, np.ndarray, np.ndarray]], counts: np.ndarray) -> tuple:
    """(values, standard errors), each (B,), of sum_k sign_k x ratio_k for every row of ``counts``
    (B, T): ``terms`` are (sign, per-trial numerator, per-trial denominator) on the same T trials
    (one term: a rate; two: a paired difference). The standard error is the delta method's:
    residuals u_i = sum_k sign_k (num_ki - ratio_k den_ki) / mean(den_k), weighted by the counts,
    variance sum_i w_i u_i^2 / (T (T - 1)) (their weighted mean is 0). NaN where a denominator is 0."""
    counts = np.atleast_2d(np.asarray(counts, dtype=float))
    n = counts.shape[1]
    value = np.zeros(len(counts))
    u = np.zeros(counts.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        for sign, num, den in terms:
            num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
            d = counts @ den
            r = np.where(d > 0, (counts @ num) / d, np.nan)
            value += sign * r
            u += sign * (num[None, :] - r[:, None] * den[None, :]) / (d[:, None] / n)
        se = np.sqrt(np.sum(counts * u * u, axis=1) / (n * (n - 1))) if n > 1 else np.full(len(counts), np.nan)
    return value, se


def ratio_bounds(num: np.ndarray, den: np.ndarray) -> tuple[float, float]:
    """The range of sum(num) / sum(den) over any weights: from 0 when the parts are non-negative; up to
    1 (a fraction) or 100 (a percentage) when every trial's numerator is at most that times its
    denominator; unbounded otherwise."""
    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    if np.any(num < 0) or np.any(den < 0):
        return (-np.inf, np.inf)
    top = next((c for c in (1.0, 100.0) if np.all(num <= c * den)), np.inf)
    return (0.0, top)


def terms_interval(
    terms: list[tuple[float, np.ndarray, np.ndarray]], counts: np.ndarray, t_floor: bool
) -> tuple[float, float] | None:
    """The 95 % studentized cluster-bootstrap interval of sum_k sign_k x ratio_k (see ``ratio_terms_se``)
    from the bootstrap ``counts`` (B, T), clipped to the range the terms allow; ``t_floor``: quantiles
    no narrower than t(T - 1)'s (``stats.studentized_interval``)."""
    n = np.asarray(counts).shape[1]
    value, se = ratio_terms_se(terms, np.ones((1, n)))
    star, se_star = ratio_terms_se(terms, counts)
    lo = hi = 0.0
    for sign, num, den in terms:
        b = ratio_bounds(num, den)
        lo, hi = (lo + sign * b[0], hi + sign * b[1]) if sign > 0 else (lo + sign * b[1], hi + sign * b[0])
    return studentized_interval(float(value[0]), float(se[0]), star, se_star, n, (lo, hi), t_floor=t_floor)


def ratio_interval(num: np.ndarray, den: np.ndarray, counts: np.ndarray) -> tuple[float, float] | None:
    """The 95 % interval of the ratio metric sum(num) / sum(den) over bootstrap ``counts`` of its trials."""
    return terms_interval([(1.0, num, den)], counts, t_floor=False)


def metric_interval(metric: Metric, cell: Cell, counts: np.ndarray) -> tuple[float, float] | None:
    """The report's 95 % interval of a metric of a cell: studentized, by the delta method's standard
    errors for ratios and the jackknife's for AP (``ap_interval``)."""
    if metric.kind == RATIO:
        return ratio_interval(*metric.parts(cell), counts)

    def stat(w: np.ndarray) -> np.ndarray:
        return ap_replicates(cell.q, cell.y, cell.a_trial, w)

    return ap_interval(stat, counts.shape[1], counts, difference=False)


def paired_difference_interval(metric: Metric, a: Cell, r: Cell, counts: np.ndarray) -> tuple[float, float] | None:
    """The 95 % interval of metric(a) - metric(r) over paired trials (``a``'s trial i met the heap of
    ``r``'s trial i; ``counts`` resample the pairs, both arms with the same draw): studentized with the
    t(n - 1) floor, the delta method's standard errors for ratios, the jackknife's (one pair left out
    of both arms) for AP."""
    if metric.kind == RATIO:
        return terms_interval([(1.0, *metric.parts(a)), (-1.0, *metric.parts(r))], counts, t_floor=True)

    def stat(w: np.ndarray) -> np.ndarray:
        return metric_replicates(metric, a, w) - metric_replicates(metric, r, w)

    return ap_interval(stat, counts.shape[1], counts, difference=True)


def point_values(cell: Cell) -> dict[str, float | None]:
    """Every metric of the registry for the cell (None where undefined)."""
    return {m.name: m.value(cell) for m in REGISTRY}


def metric_replicates(metric: Metric, cell: Cell, counts: np.ndarray) -> np.ndarray:
    """The metric of each bootstrap replicate (B, T) ``counts`` of the cell's trials."""
    if metric.kind == RATIO:
        return ratio_replicates(*metric.parts(cell), counts)
    return ap_replicates(cell.q, cell.y, cell.a_trial, counts)


def contributing_trials(metric: Metric, cell: Cell) -> np.ndarray:
    """Indices of the trials that add to the metric: a ratio's with a denominator above 0 (a trial
    that executed nothing has no success rate), AP's with a scored attempt. The others change
    neither the estimate nor any replicate's value, only how many trials a replicate draws that do."""
    if metric.kind == RATIO:  # the one definition of a trial's value (metric_registry.paired_trial_values)
        return np.flatnonzero(np.isfinite(paired_trial_values(metric, cell)))
    return np.unique(np.asarray(cell.a_trial, dtype=int))


def cell_intervals(cell: Cell, b: int, rng: np.random.Generator) -> dict[str, tuple[float, float] | None]:
    """95 % intervals of every metric by the cluster bootstrap over the cell's trials (``metric_interval``),
    over the trials that add to it (``contributing_trials``: resampling the others too would make
    the number of heaps behind a replicate random, and a resample of mostly empty trials has no
    spread, so the interval ran to the metric's whole range); None where the metric is undefined
    or fewer than 2 trials add to it (one heap says nothing about the spread between heaps).
    Where every trial adds, every metric uses the same resamples; the others get their own draws
    after those."""
    point = point_values(cell)
    if cell.n_trials < 2:
        return {m: None for m in point}
    counts = resample_counts(rng, cell.n_trials, b)
    out: dict[str, tuple[float, float] | None] = {}
    for m in REGISTRY:
        keep = contributing_trials(m, cell)
        if point[m.name] is None or len(keep) < 2:
            out[m.name] = None
        elif len(keep) == cell.n_trials:
            out[m.name] = metric_interval(m, cell, counts)
        else:
            out[m.name] = metric_interval(m, cell.subset(keep), resample_counts(rng, len(keep), b))
    return out
