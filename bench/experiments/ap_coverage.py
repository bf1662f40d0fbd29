"""AP's part of ``interval_coverage``: clustered scored attempts, the population AP they estimate, and
the 95 % intervals of AP compared (the report's and candidates), for ``--kinds ap``.

Design (the success-rate design of ``interval_coverage`` plus a score): trial i has m_i executed
attempts (uniform on ``--attempts``) and a heap normal score z_i; its success probability is
p_i = F^-1(Phi(z_i)), F the Beta distribution with mean p and concentration ``--kappa``, so the
outcomes are those of the rate cells. Each attempt's confidence is q = ``sep`` y + ``heap`` z_i + e,
e standard normal: ``sep`` says how well q ranks successes above failures on one heap, ``heap``
how much lower q is on a hard heap (the ranking across heaps, which the clustering acts on).
The population AP is the area under the precision-recall curve of the attempt population,
integral of precision(t) d recall(t) over thresholds t, by quadrature (Gauss-Hermite over z, a fine
grid over t); the AP of a finite sample is biased towards it from above at small samples.

Intervals of AP over trials (all share the bootstrap resamples of a replication):

- ``percentile``: the report's interval before this change, the percentile interval of the
  trial-weighted AP of ``bootstrap.ap_replicates``;
- ``report``: the report's own, ``bootstrap.metric_interval`` for the AP metric (since issue 35 the
  studentized (bootstrap-t) interval with the leave-one-trial-out jackknife's standard errors of the
  sample and of each replicate, ``bootstrap.ap_interval``); None where the report has none;
- ``basic``: the reflected percentile interval, 2 AP - the percentile limits;
- ``expanded``: the percentile interval at the expanded level of Hesterberg (2015), tail
  Phi(-sqrt(n / (n - 1)) t(n - 1) quantile), which widens it at small n;
- ``bca``: bias-corrected and accelerated, the acceleration from the leave-one-trial-out jackknife;
- ``boot_t``: AP +- t(n - 1) quantile x the replicates' standard deviation;
- ``jack_t``: AP +- t(n - 1) quantile x the leave-one-trial-out jackknife standard error;
- ``student_jack_floor``: ``report`` with its t* quantiles no narrower than t(n - 1)'s.

``--kinds apdiff``: the paired difference AP(policy) - AP(reference) on the same heaps
(``draw_scored_pair``), with ``percentile`` (before), ``report`` (``bootstrap.paired_difference_interval``:
the same studentized interval, one pair left out of both arms, t* no narrower than t(n - 1)'s) and
``student_jack`` (``report`` without the floor).
"""

from __future__ import annotations

import types

import numpy as np
from scipy import stats

from benchbin.report.average_precision import average_precision
from benchbin.report.bootstrap import metric_interval, replicate_jackknife_se, resample_counts, unit_weighted_ap
from benchbin.report.stats import studentized_interval
from benchbin.report.metric_registry import METRIC

AP_METHODS = ("percentile", "report", "basic", "expanded", "bca", "boot_t", "jack_t", "student_jack_floor")
LEVEL = 0.95


def draw_scored(rng, n, p, kappa, lo, hi, sep, heap):
    """One replication's (q, y, a_trial): the attempts of n trials, trial by trial."""
    z = rng.standard_normal(n)
    pi = stats.beta.ppf(stats.norm.cdf(z), p * kappa, (1 - p) * kappa)
    m = rng.integers(lo, hi + 1, size=n)
    a_trial = np.repeat(np.arange(n), m)
    y = rng.random(len(a_trial)) < pi[a_trial]
    q = sep * y + heap * z[a_trial] + rng.standard_normal(len(a_trial))
    return q, y, a_trial


def population_ap(p, kappa, sep, heap, nodes=61, grid=8001) -> float:
    """The AP of the attempt population of ``draw_scored`` (m_i independent of the outcomes, so every
    attempt weighs the same): integral of S1 / (S1 + S0) f1 / p over thresholds t, with
    S1(t) = E_z[p(z) P(q > t | y = 1, z)], S0(t) = E_z[(1 - p(z)) P(q > t | y = 0, z)] and
    f1 = -dS1/dt."""
    x, w = np.polynomial.hermite_e.hermegauss(nodes)
    w = w / w.sum()
    pz = stats.beta.ppf(stats.norm.cdf(x), p * kappa, (1 - p) * kappa)
    reach = 9.0 + abs(heap) * 10.0
    t = np.linspace(-reach, reach + sep, grid)[:, None]
    s1 = (stats.norm.sf(t - sep - heap * x) * (w * pz)).sum(1)
    s0 = (stats.norm.sf(t - heap * x) * (w * (1 - pz))).sum(1)
    f1 = (stats.norm.pdf(t - sep - heap * x) * (w * pz)).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        prec = np.where(s1 + s0 > 0, s1 / (s1 + s0), 1.0)
    return float(np.trapezoid(prec * f1, t[:, 0]) / np.sum(w * pz))


def _quantiles(sorted_finite: np.ndarray, probs) -> np.ndarray:
    return np.quantile(sorted_finite, np.clip(np.asarray(probs, dtype=float), 0.0, 1.0))


def ap_intervals(q, y, a_trial, counts) -> dict[str, tuple[float, float] | None]:
    """Every method's interval of one replication's AP from its bootstrap ``counts`` (B, n)."""
    n = counts.shape[1]
    theta = average_precision(q, y)
    out: dict[str, tuple[float, float] | None] = dict.fromkeys(AP_METHODS)
    if theta is None:
        return out
    cell = types.SimpleNamespace(q=q, y=y, a_trial=a_trial)
    out["report"] = metric_interval(METRIC["ap"], cell, counts)
    star = unit_weighted_ap(q, y, a_trial, counts)
    star = np.sort(star[np.isfinite(star)])
    if 2 * len(star) < len(counts):
        return out
    a2 = (1 - LEVEL) / 2
    tq = stats.t.ppf(1 - a2, n - 1)
    lo, hi = _quantiles(star, [a2, 1 - a2])
    out["percentile"] = (lo, hi)
    out["basic"] = (2 * theta - hi, 2 * theta - lo)
    tail = stats.norm.cdf(-np.sqrt(n / (n - 1)) * tq)
    out["expanded"] = tuple(_quantiles(star, [tail, 1 - tail]))
    jack = unit_weighted_ap(q, y, a_trial, 1.0 - np.eye(n))  # leave one trial out
    jack = jack[np.isfinite(jack)]
    d = jack.mean() - jack
    acc = float(np.sum(d**3) / (6 * np.sum(d**2) ** 1.5)) if np.sum(d**2) > 0 else 0.0
    below = (np.sum(star < theta) + 0.5 * np.sum(star == theta)) / len(star)
    z0 = stats.norm.ppf(np.clip(below, 1e-10, 1 - 1e-10))
    zs = stats.norm.ppf([a2, 1 - a2])
    out["bca"] = tuple(_quantiles(star, stats.norm.cdf(z0 + (z0 + zs) / (1 - acc * (z0 + zs)))))
    sd = float(np.std(star, ddof=1))
    out["boot_t"] = (theta - tq * sd, theta + tq * sd)
    k = len(jack)
    se_j = float(np.sqrt((k - 1) / k * np.sum(d**2)))
    out["jack_t"] = (theta - tq * se_j, theta + tq * se_j)
    stat = lambda w: unit_weighted_ap(q, y, a_trial, w)  # noqa: E731
    se = float(replicate_jackknife_se(stat, np.ones((1, n)))[0])
    star_all, se_star = unit_weighted_ap(q, y, a_trial, counts), replicate_jackknife_se(stat, counts)
    out["student_jack_floor"] = studentized_interval(theta, se, star_all, se_star, n, (0.0, 1.0), t_floor=True)
    return out


def ap_coverage_cell(n, p, args, rng):
    """Coverage of every AP method in one cell: (covered counts, mean widths, the population AP, the
    mean sample AP)."""
    truth = population_ap(p, args.kappa, args.ap_separation, args.ap_heap)

    def one():
        q, y, a_trial = draw_scored(rng, n, p, args.kappa, *args.attempts, args.ap_separation, args.ap_heap)
        counts = resample_counts(rng, n, args.resamples)
        return ap_intervals(q, y, a_trial, counts), average_precision(q, y)

    return _coverage(AP_METHODS, truth, args.replications, one)


def _coverage(methods, truth, reps, one):
    """(covered counts, mean widths, truth, mean estimate) of ``reps`` calls of ``one()``, each
    giving (every method's interval or None, the sample estimate or None)."""
    covered = dict.fromkeys(methods, 0)
    width = dict.fromkeys(methods, 0.0)
    est = []
    for _ in range(reps):
        got, theta = one()
        if theta is not None:
            est.append(theta)
        for meth, ci in got.items():
            if ci is not None:
                covered[meth] += int(ci[0] <= truth + 1e-12 and truth - 1e-12 <= ci[1])
                width[meth] += ci[1] - ci[0]
    return covered, {m: w / reps for m, w in width.items()}, truth, float(np.mean(est))


AP_DIFF_METHODS = ("percentile", "report", "student_jack")


def draw_scored_pair(rng, n, p, delta, kappa, rho, lo, hi, sep, heap):
    """Two policies' attempts on the same n heaps: ((q, y, a_trial) of the reference at mean p, the
    same of the policy at mean p + delta). Each has its own heap normal score, correlated ``rho``
    with the other's (a Gaussian copula, as ``interval_coverage.draw_pairs``), its own attempt
    counts and scores; each marginal is ``draw_scored``'s, so the population difference is
    ``population_ap(p + delta) - population_ap(p)``."""
    z = rng.standard_normal(n)
    arms = []
    for mean in (p, p + delta):
        zi = rho * z + np.sqrt(1 - rho**2) * rng.standard_normal(n)
        pi = stats.beta.ppf(stats.norm.cdf(zi), mean * kappa, (1 - mean) * kappa)
        m = rng.integers(lo, hi + 1, size=n)
        a_trial = np.repeat(np.arange(n), m)
        y = rng.random(len(a_trial)) < pi[a_trial]
        arms.append((sep * y + heap * zi[a_trial] + rng.standard_normal(len(a_trial)), y, a_trial))
    return arms[0], arms[1]


def ap_diff_intervals(ref, pol, counts) -> dict[str, tuple[float, float] | None]:
    """Every method's interval of AP(pol) - AP(ref) over paired trials from bootstrap ``counts``."""
    from benchbin.report.bootstrap import paired_difference_interval

    n = counts.shape[1]
    out: dict[str, tuple[float, float] | None] = dict.fromkeys(AP_DIFF_METHODS)
    ta, tr = average_precision(pol[0], pol[1]), average_precision(ref[0], ref[1])
    if ta is None or tr is None:
        return out
    cells = [types.SimpleNamespace(q=q, y=y, a_trial=a) for q, y, a in (pol, ref)]
    out["report"] = paired_difference_interval(METRIC["ap"], cells[0], cells[1], counts)

    def stat(w):
        return unit_weighted_ap(*pol, w) - unit_weighted_ap(*ref, w)

    star = stat(counts)
    fin = star[np.isfinite(star)]
    if 2 * len(fin) >= len(star):
        out["percentile"] = tuple(np.quantile(fin, [(1 - LEVEL) / 2, (1 + LEVEL) / 2]))
    se = float(replicate_jackknife_se(stat, np.ones((1, n)))[0])
    se_star = replicate_jackknife_se(stat, counts)
    out["student_jack"] = studentized_interval(ta - tr, se, star, se_star, n, (-1.0, 1.0), t_floor=False)
    return out


def ap_diff_coverage_cell(n, p, args, rng):
    """Coverage of every AP-difference method in one cell: (covered counts, mean widths, the
    population difference, the mean sample difference)."""
    sep, heap = args.ap_separation, args.ap_heap
    truth = population_ap(p + args.delta, args.kappa, sep, heap) - population_ap(p, args.kappa, sep, heap)

    def one():
        ref, pol = draw_scored_pair(rng, n, p, args.delta, args.kappa, args.rho, *args.attempts, sep, heap)
        counts = resample_counts(rng, n, args.resamples)
        ta, tr = average_precision(pol[0], pol[1]), average_precision(ref[0], ref[1])
        return ap_diff_intervals(ref, pol, counts), None if ta is None or tr is None else ta - tr

    return _coverage(AP_DIFF_METHODS, truth, args.replications, one)
