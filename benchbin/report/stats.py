"""Textbook pieces the report's statistics are built from: the Wilson score interval, Holm's
step-down correction, percentile and studentized (bootstrap-t) intervals of resampled statistics,
Monte-Carlo and exact permutation p-values, and the seeding that makes every report reproducible."""

from __future__ import annotations

import math
import zlib

import numpy as np

LEVEL = 0.95  # every interval in a report
MIN_TRIALS = 10  # fewer trials: the intervals' coverage is not checked (docs/findings/statistics.md)


def z_quantile(p: float) -> float:
    """The standard normal quantile (1.959963... for 0.975)."""
    from scipy.stats import norm

    return float(norm.ppf(p))


def wilson(k: int, n: int, level: float = LEVEL) -> tuple[float, float] | None:
    """Wilson score interval for k successes in n independent trials (Wilson 1927); None when n = 0.
    8 of 10 gives [0.490, 0.943]."""
    if n <= 0:
        return None
    z = z_quantile(0.5 + level / 2)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def holm(pvalues: list[float | None]) -> list[float | None]:
    """Holm's step-down adjusted p-values (Holm 1979) for one family; None entries (tests that
    could not be made) are left out of the family and stay None."""
    idx = [i for i, p in enumerate(pvalues) if p is not None]
    m = len(idx)
    out: list[float | None] = [None] * len(pvalues)
    running = 0.0
    for rank, i in enumerate(sorted(idx, key=lambda i: (pvalues[i], i))):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        out[i] = running
    return out


def percentile_interval(samples: np.ndarray, level: float = LEVEL) -> tuple[float, float] | None:
    """The central ``level`` percentile interval of resampled values, ignoring undefined (NaN)
    replicates; None when fewer than half of them are defined."""
    s = np.asarray(samples, dtype=float)
    s = s[np.isfinite(s)]
    if len(s) == 0 or 2 * len(s) < len(np.asarray(samples)):
        return None
    a = (1 - level) / 2
    lo, hi = np.quantile(s, [a, 1 - a])
    return (float(lo), float(hi))


def t_quantile(p: float, df: int) -> float:
    """Student's t quantile (2.262... for 0.975 with 9 degrees of freedom)."""
    from scipy.stats import t

    return float(t.ppf(p, df))


def studentized_interval(
    estimate: float,
    se: float,
    replicates: np.ndarray,
    replicate_se: np.ndarray,
    n: int,
    bounds: tuple[float, float] = (-math.inf, math.inf),
    t_floor: bool = False,
    level: float = LEVEL,
) -> tuple[float, float] | None:
    """The bootstrap-t interval of ``estimate`` (standard error ``se``, from ``n`` units) given its
    resampled values and their standard errors: [estimate - t*_hi se, estimate - t*_lo se] with
    t* = (replicate - estimate) / replicate_se; with ``t_floor`` its quantiles are taken no narrower
    than those of t(n - 1) (for a near-symmetric statistic such as a paired difference of rates the
    bootstrap-t quantiles are too short at 10-20 units, while for a skewed one, a rate near 0 or 1,
    the floor over-widens the short side: docs/findings/statistics.md). A replicate with standard
    error 0 counts as t* = 0 when it equals the estimate, else as +-infinity. The interval is
    clipped to ``bounds`` (the range the statistic can take); None when ``se`` is not finite,
    n < 2, fewer than half of the replicates are defined, or a limit is infinite after clipping."""
    r = np.asarray(replicates, dtype=float)
    v = np.asarray(replicate_se, dtype=float)
    if n < 2 or not math.isfinite(estimate) or not math.isfinite(se):
        return None
    ok = np.isfinite(r) & np.isfinite(v)
    if 2 * np.count_nonzero(ok) < len(r):
        return None
    r, v = r[ok], v[ok]
    dev = r - estimate
    t = np.zeros_like(dev)
    pos = v > 0
    t[pos] = dev[pos] / v[pos]
    tie = 1e-12 * max(1.0, abs(estimate))
    t[~pos & (dev > tie)] = np.inf
    t[~pos & (dev < -tie)] = -np.inf
    a = (1 - level) / 2
    t = np.sort(t)
    lo, hi = (
        t[max(0, math.ceil(f * len(t) - 1e-9) - 1)] for f in (a, 1 - a)
    )  # smallest t* with >= f of them at or below
    tq = t_quantile(1 - a, n - 1) if t_floor else 0.0
    with np.errstate(invalid="ignore"):  # an infinite quantile times se = 0 stays the estimate
        lo_lim = estimate - max(hi, tq) * se if se > 0 else estimate
        hi_lim = estimate - min(lo, -tq) * se if se > 0 else estimate
    lo_lim, hi_lim = max(lo_lim, bounds[0]), min(hi_lim, bounds[1])
    if not (math.isfinite(lo_lim) and math.isfinite(hi_lim)):
        return None
    return (float(lo_lim), float(hi_lim))


def permutation_p_value(observed: float, null: np.ndarray, exact: bool) -> float | None:
    """Two-sided p-value of ``observed`` against its permutation distribution ``null``: the
    fraction with |T*| >= |T| when ``null`` enumerates every permutation (it then holds the
    identity), else (1 + that count) / (1 + B) (Phipson & Smyth 2010: never 0). Undefined (NaN)
    replicates are left out."""
    t = np.asarray(null, dtype=float)
    t = t[np.isfinite(t)]
    if not math.isfinite(observed) or len(t) == 0:
        return None
    tol = 1e-12 * max(1.0, abs(observed))
    hits = int(np.count_nonzero(np.abs(t) >= abs(observed) - tol))
    return hits / len(t) if exact else (1 + hits) / (1 + len(t))


def seeded_rng(seed: int, *parts: str) -> np.random.Generator:
    """A generator that depends only on the report seed and the names given (condition, policy,
    what is resampled), so adding a policy or a run changes no other interval."""
    words = [abs(int(seed))] + [zlib.crc32(p.encode()) for p in parts]
    return np.random.default_rng(np.random.SeedSequence(words))
