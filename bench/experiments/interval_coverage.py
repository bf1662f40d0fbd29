"""Coverage of 95 % intervals for a rate over clustered attempts (a ratio of per-trial sums) and for
the paired difference of two such rates, by simulation.

Each replication draws T trials (heaps). Trial i has m_i executed attempts (uniform on
``--attempts LO HI``) and its own success probability p_i ~ Beta with mean p and concentration
``--kappa`` (intra-heap correlation 1 / (kappa + 1)); its successes are Binomial(m_i, p_i). The rate
is sum(successes) / sum(attempts), whose population value is p (m and p are independent). For paired
differences two policies meet the same heaps: their p_i are Beta margins of a Gaussian copula with
correlation ``--rho`` (the heap is easy or hard for both), mean p (reference) and p + ``--delta``
(policy), and each draws its own m_i; the difference is policy - reference, population value
``delta``.

Intervals (all over trials, the unit that is resampled):

- ``percentile``: the report's interval before issue 35, the percentile cluster bootstrap;
- ``bca``: bias-corrected and accelerated cluster bootstrap (Efron 1987; acceleration from the
  leave-one-trial-out jackknife);
- ``student``: the studentized (bootstrap-t) cluster bootstrap, each replicate's standard error by
  the delta method of the ratio estimator on its resampled trials;
- ``student_jack``: the same with jackknife standard errors (of the sample and of each replicate);
- ``student_floor``: ``student`` with its t* quantiles never inside those of t(n - 1);
- ``report``: the report's interval since issue 35 as it computes it (``benchbin.report.bootstrap.
  terms_interval``, one call per replication with the same resamples: order-statistic quantiles,
  clipped to the metric's range): ``student`` for a rate, ``student_floor`` for a difference;
- ``delta_t``: the delta-method (linearised) standard error of the ratio estimator with the
  small-sample factor n / (n - 1), and a t(n - 1) quantile;
- ``jack_t``: the leave-one-trial-out jackknife standard error with a t(n - 1) quantile.

Every replication draws fresh bootstrap resamples; all methods of a replication share them.
Coverage is the fraction of replications whose interval holds the population value, with its
binomial standard error. Costs about 1 min for the default 2000 replications of all 24 cells at
999 resamples, on one core (NumPy, vectorised over replications).

``--kinds ap`` adds AP (average precision) cells at the rate cells' designs, each attempt scored
``sep`` y + ``heap`` z + noise, z the heap's normal score (``--ap-separation``, ``--ap-heap``), with
the report's AP interval and candidates (``bench/experiments/ap_coverage.py``); one replication at
a time, about 8-20 ms each at 999 resamples.

    python -m bench.experiments.interval_coverage --json PATH
    python -m bench.experiments.interval_coverage --kinds ap --replications 1000 --json PATH
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import stats

from bench.experiments.ap_coverage import AP_DIFF_METHODS, AP_METHODS, ap_coverage_cell, ap_diff_coverage_cell
from bench.figures import Figures, add_json_argument
from benchbin.report.bootstrap import terms_interval

METHODS = ("percentile", "bca", "student", "student_jack", "student_floor", "delta_t", "jack_t", "report")
LEVEL = 0.95
CHUNK_ELEMENTS = 6_000_000  # replications x resamples x trials held at once


def draw_rates(rng, reps, n, p, kappa, lo, hi, u=None):
    """(successes, attempts), each (reps, n): clustered attempts, per-trial rates Beta(mean p)."""
    a, b = p * kappa, (1 - p) * kappa
    u = rng.random((reps, n)) if u is None else u
    pi = stats.beta.ppf(u, a, b)
    m = rng.integers(lo, hi + 1, size=(reps, n)).astype(float)
    return rng.binomial(m.astype(int), pi).astype(float), m


def draw_pairs(rng, reps, n, p, delta, kappa, rho, lo, hi):
    """Two policies on the same heaps: (k_ref, m_ref, k_pol, m_pol), Gaussian copula of the p_i."""
    z = rng.standard_normal((reps, n))
    za = rho * z + np.sqrt(1 - rho**2) * rng.standard_normal((reps, n))
    zb = rho * z + np.sqrt(1 - rho**2) * rng.standard_normal((reps, n))
    ka, ma = draw_rates(rng, reps, n, p, kappa, lo, hi, stats.norm.cdf(za))
    kb, mb = draw_rates(rng, reps, n, p + delta, kappa, lo, hi, stats.norm.cdf(zb))
    return ka, ma, kb, mb


def _ratio(num, den):
    with np.errstate(invalid="ignore", divide="ignore"):
        return num.sum(-1) / den.sum(-1)


def _lin(num, den, r):
    """Linearised residuals (num - r den) / mean(den) of the ratio estimator, per trial."""
    n = num.shape[-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        return (num - r[..., None] * den) / (den.sum(-1, keepdims=True) / n)


def _se_from_lin(u):
    n = u.shape[-1]
    return np.sqrt(np.sum((u - u.mean(-1, keepdims=True)) ** 2, -1) / (n * (n - 1)))


def _jackknife(num_parts, den_parts, sign):
    """Leave-one-trial-out values (reps, n) of sum_k sign_k * ratio_k."""
    out = 0.0
    for num, den, s in zip(num_parts, den_parts, sign):
        with np.errstate(invalid="ignore", divide="ignore"):
            out = out + s * (num.sum(-1, keepdims=True) - num) / (den.sum(-1, keepdims=True) - den)
    return out


def _t_quantiles(star, theta, se_star, a2):
    """Quantiles of t* = (theta* - theta) / se* (se* = 0: +-inf, or 0 when theta* = theta)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (star - theta[:, None]) / se_star
    t = np.where((se_star == 0) & (star == theta[:, None]), 0.0, t)
    t = np.where(np.isnan(star), np.nan, np.clip(t, -1e6, 1e6))
    return np.nanquantile(t, [a2, 1 - a2], axis=1)


def _report_intervals(num_parts, den_parts, sign, idx):
    """The report's own interval of every replication (None: no interval, counted as not covering)."""
    reps, b, n = idx.shape
    lo, hi = np.full(reps, np.nan), np.full(reps, np.nan)
    for r in range(reps):
        counts = np.bincount((idx[r] + n * np.arange(b)[:, None]).ravel(), minlength=b * n).reshape(b, n)
        terms = [(s, nu[r], de[r]) for nu, de, s in zip(num_parts, den_parts, sign)]
        got = terms_interval(terms, counts.astype(float), t_floor=len(terms) > 1)
        if got is not None:
            lo[r], hi[r] = got
    return lo, hi


def intervals(num_parts, den_parts, sign, b, rng):
    """Every method's (lo, hi), each (reps,), for the statistic sum_k sign_k * ratio_k (a rate: one
    part; a paired difference: two parts on the same trials)."""
    reps, n = num_parts[0].shape
    theta = sum(s * _ratio(nu, de) for nu, de, s in zip(num_parts, den_parts, sign))
    u = sum(s * _lin(nu, de, _ratio(nu, de)) for nu, de, s in zip(num_parts, den_parts, sign))
    se = _se_from_lin(u)
    tq = stats.t.ppf(0.5 + LEVEL / 2, n - 1)
    a2 = (1 - LEVEL) / 2
    out = {"delta_t": (theta - tq * se, theta + tq * se)}
    jack = _jackknife(num_parts, den_parts, sign)
    jm = jack.mean(-1, keepdims=True)
    se_j = np.sqrt((n - 1) / n * np.sum((jack - jm) ** 2, -1))
    out["jack_t"] = (theta - tq * se_j, theta + tq * se_j)

    idx = rng.integers(0, n, size=(reps, b, n))
    star = 0.0
    ustar = 0.0
    bns, bds = [], []
    for nu, de, s in zip(num_parts, den_parts, sign):
        bn = np.take_along_axis(nu[:, None, :], idx, axis=2)
        bd = np.take_along_axis(de[:, None, :], idx, axis=2)
        bns.append(bn)
        bds.append(bd)
        r = _ratio(bn, bd)
        star = star + s * r
        ustar = ustar + s * _lin(bn, bd, r)
    se_star = _se_from_lin(ustar)
    jstar = _jackknife(bns, bds, sign)
    se_jstar = np.sqrt((n - 1) / n * np.sum((jstar - jstar.mean(-1, keepdims=True)) ** 2, -1))
    del bns, bds, jstar
    lo, hi = np.nanquantile(star, [a2, 1 - a2], axis=1)
    out["percentile"] = (lo, hi)

    # BCa
    with np.errstate(invalid="ignore", divide="ignore"):
        below = np.mean(star < theta[:, None], 1) + 0.5 * np.mean(star == theta[:, None], 1)
        z0 = stats.norm.ppf(np.clip(below, 1e-10, 1 - 1e-10))
        d = jm - jack
        acc = np.sum(d**3, -1) / (6 * np.sum(d**2, -1) ** 1.5)
        acc = np.where(np.isfinite(acc), acc, 0.0)
        zs = stats.norm.ppf([a2, 1 - a2])
        probs = []
        for z in zs:
            adj = stats.norm.cdf(z0 + (z0 + z) / (1 - acc * (z0 + z)))
            probs.append(adj)
    q = np.empty((2, reps))
    srt = np.sort(np.where(np.isfinite(star), star, np.nan), axis=1)
    ok = np.sum(np.isfinite(srt), 1)
    for j, adj in enumerate(probs):
        pos = np.clip(adj * (ok - 1), 0, None)
        i0 = np.floor(pos).astype(int)
        i1 = np.minimum(i0 + 1, ok - 1)
        f = pos - i0
        rows = np.arange(reps)
        q[j] = srt[rows, i0] * (1 - f) + srt[rows, i1] * f
    out["bca"] = (q[0], q[1])

    tlo, thi = _t_quantiles(star, theta, se_star, a2)
    out["student"] = (theta - thi * se, theta - tlo * se)
    out["student_floor"] = (theta - np.maximum(thi, tq) * se, theta - np.minimum(tlo, -tq) * se)
    tlo, thi = _t_quantiles(star, theta, se_jstar, a2)
    out["student_jack"] = (theta - thi * se_j, theta - tlo * se_j)
    out["report"] = _report_intervals(num_parts, den_parts, sign, idx)
    return out


def coverage_cell(kind, n, p, args, rng):
    """Coverage of every method in one cell: (counts of covered, replications run)."""
    covered = dict.fromkeys(METHODS, 0)
    width = dict.fromkeys(METHODS, 0.0)
    chunk = max(1, CHUNK_ELEMENTS // (args.resamples * n))
    done = 0
    while done < args.replications:
        reps = min(chunk, args.replications - done)
        if kind == "rate":
            k, m = draw_rates(rng, reps, n, p, args.kappa, *args.attempts)
            got, truth = intervals([k], [m], [1.0], args.resamples, rng), p
        else:
            ka, ma, kb, mb = draw_pairs(rng, reps, n, p, args.delta, args.kappa, args.rho, *args.attempts)
            got, truth = intervals([kb, ka], [mb, ma], [1.0, -1.0], args.resamples, rng), args.delta
        for meth in METHODS:
            lo, hi = got[meth]
            covered[meth] += int(np.sum((lo <= truth + 1e-12) & (truth - 1e-12 <= hi)))
            width[meth] += float(np.nansum(hi - lo))
        done += reps
    return covered, {mth: w / done for mth, w in width.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--replications", type=int, default=2000, help="replications per cell (default 2000)")
    ap.add_argument("--resamples", type=int, default=999, help="bootstrap resamples per interval (default 999)")
    ap.add_argument("--trials", type=int, nargs="+", default=[5, 10, 20, 60])
    ap.add_argument("--rates", type=float, nargs="+", default=[0.2, 0.5, 0.8])
    ap.add_argument("--attempts", type=int, nargs=2, default=[2, 20], metavar=("LO", "HI"))
    ap.add_argument("--kappa", type=float, default=4.0, help="Beta concentration of the per-trial rates")
    ap.add_argument("--rho", type=float, default=0.7, help="copula correlation of the two policies' rates")
    ap.add_argument("--delta", type=float, default=0.1, help="policy - reference rate")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--kinds", nargs="+", choices=("rate", "diff", "ap", "apdiff"), default=["rate", "diff"], help="cells to run"
    )
    ap.add_argument("--ap-separation", type=float, default=1.0, help="AP cells: q's shift for a success")
    ap.add_argument("--ap-heap", type=float, default=0.5, help="AP cells: q's weight of the heap's normal score")
    add_json_argument(ap)
    args = ap.parse_args(argv)
    with Figures(__spec__, args, argv) as fig:
        t0, c0 = time.perf_counter(), time.process_time()
        header = f"{'kind':5} {'p':>4} {'T':>3} " + " ".join(f"{m:>13}" for m in METHODS)
        fig["design"] = {k: getattr(args, k) for k in ("attempts", "kappa", "rho", "delta", "resamples", "seed")}
        if {"ap", "apdiff"} & set(args.kinds):
            fig["design"].update(ap_separation=args.ap_separation, ap_heap=args.ap_heap)
        print(
            f"coverage of 95 % intervals, {args.replications} replications a cell (binomial se "
            f"{100 * np.sqrt(0.95 * 0.05 / args.replications):.2f} points at 95 %)"
        )
        ratio_kinds = [k for k in ("rate", "diff") if k in args.kinds]
        if ratio_kinds:
            print(header)
        for kind in ratio_kinds:
            for p in args.rates:
                for n in args.trials:
                    rng = np.random.default_rng([args.seed, int(1000 * p), n, kind == "diff"])
                    cov, wid = coverage_cell(kind, n, p, args, rng)
                    row = {"kind": kind, "p": p, "trials": n, "replications": args.replications}
                    row.update({m: cov[m] / args.replications for m in METHODS})
                    row.update({f"{m}_width": wid[m] for m in METHODS})
                    fig.append("rows", row)
                    print(f"{kind:5} {p:4.1f} {n:3d} " + " ".join(f"{row[m]:13.3f}" for m in METHODS), flush=True)
        if "ap" in args.kinds:
            _ap_cells(args, fig)
        if "apdiff" in args.kinds:
            _ap_cells(args, fig, diff=True)
        fig["wall_s"] = time.perf_counter() - t0
        fig["cpu_s"] = time.process_time() - c0
        print(f"wall {fig['wall_s']:.0f} s, cpu {fig['cpu_s']:.0f} s")
    return 0


def _ap_cells(args, fig, diff: bool = False) -> None:
    """The AP cells (``diff``: the paired AP difference, policy at p + delta minus reference at p):
    coverage of each method, with the population value and the mean sample value."""
    methods, kind, cell = (
        (AP_DIFF_METHODS, "apdiff", ap_diff_coverage_cell) if diff else (AP_METHODS, "ap", ap_coverage_cell)
    )
    print(f"{'kind':6} {'p':>4} {'T':>3} {'AP':>6} {'mean':>6} " + " ".join(f"{m:>9}" for m in methods))
    for p in args.rates:
        for n in args.trials:
            rng = np.random.default_rng([args.seed, int(1000 * p), n, 3 if diff else 2])
            cov, wid, truth, mean = cell(n, p, args, rng)
            row = {"kind": kind, "p": p, "trials": n, "replications": args.replications, "ap": truth, "mean_ap": mean}
            row.update({m: cov[m] / args.replications for m in methods})
            row.update({f"{m}_width": wid[m] for m in methods})
            fig.append("rows", row)
            cells = " ".join(f"{row[m]:9.3f}" for m in methods)
            print(f"{kind:6} {p:4.1f} {n:3d} {truth:6.3f} {mean:6.3f} {cells}", flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
