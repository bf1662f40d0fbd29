"""How many paired trials the report's own test needs to detect a difference in success rate.

The report tests a paired difference with the exact sign-flip permutation test (``compare.py``:
the arms of each pair swapped or not, every swap enumerated) and corrects the whole family of its
tests by Holm. That test cannot reject with few pairs whatever the difference: with n pairs whose
differences are all non-zero its smallest two-sided p is 2^(1-n) (0.125 at 4 pairs), and under
Holm over m tests a comparison is sure to be rejected only at p <= alpha / m. So the trials
needed are never below ``min_pairs(alpha / m)``, and the power is that of the sign-flip test at
level alpha / m (Holm's first step: a lower bound of its power under Holm, the power when the
other comparisons of the family show nothing).

Power is simulated: the per-pair linearised difference (the delta method, as for any
cluster-sampled ratio: z_i = (s_Ai - r_A n_Ai) / mean(n_A) - (s_Bi - r_B n_Bi) / mean(n_B), whose
sd holds the spread between heaps and within them and the pairing's correlation) is drawn normal
with mean delta and the pilot's sd; the sign-flip test of sum(d) is done exactly by enumerating
its 2^(n-1) distinct |sums| up to ``EXACT_PAIRS`` pairs, and above by the normal limit of the
sign-flip distribution (p = 2 (1 - Phi(|sum d| / sqrt(sum d^2)))). ``DRAWS`` draws from a fixed
seed (common random numbers, so power grows smoothly with n and the effect), cached.

Without a pilot run the sd is an assumption, stated with the result: both policies succeed with
probability ``rate`` on independent attempts (no heap effect, no pairing gain), m attempts per
trial, so sd^2 = 2 rate (1 - rate) / m.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .stats import z_quantile

EXACT_PAIRS = 12  # exact enumeration of the sign flips up to here
# Above this many pairs the sign-flip test is its limit, the paired t test: the trials needed are
# the t test's (``t_test_trials``), not simulated (a small effect would need thousands of pairs,
# each a simulation of DRAWS x pairs).
LARGE_PAIRS = 100
DRAWS = 4000  # simulated experiments per power value
SEED = 20260035
_CHUNK = 500


def paired_sd(a, r) -> float | None:
    """The sd of the linearised per-pair difference in success rate of two paired Cells (same
    trials in the same order); None with fewer than 2 pairs or no executed attempt in an arm."""
    if len(a.seeds) < 2 or a.executed.sum() <= 0 or r.executed.sum() <= 0:
        return None
    za = (a.successes - a.executed * (a.successes.sum() / a.executed.sum())) / a.executed.mean()
    zr = (r.successes - r.executed * (r.successes.sum() / r.executed.sum())) / r.executed.mean()
    return float(np.std(za - zr, ddof=1))


def min_attainable_p(n_pairs: int) -> float:
    """The smallest two-sided p of the exact sign-flip test with ``n_pairs`` non-zero differences."""
    return 1.0 if n_pairs < 1 else 2.0 ** (1 - n_pairs)


def min_pairs(level: float) -> int:
    """The fewest pairs whose smallest attainable p is <= ``level`` (6 at 0.05, 8 at 0.05 / 4)."""
    if not 0 < level < 1:
        raise ValueError(f"level must lie in (0, 1) (got {level!r})")
    n = 1
    while min_attainable_p(n) > level:
        n += 1
    return n


def family_level(alpha: float, family: int) -> float:
    """The level a comparison must reach to be rejected by Holm over ``family`` tests whatever the
    others show: alpha / family."""
    if family < 1:
        raise ValueError(f"family must be >= 1 (got {family!r})")
    return alpha / family


def sign_flip_p(d: np.ndarray) -> np.ndarray:
    """Two-sided p-value of the sign-flip test of sum(d) for each row of ``d`` (draws, n): exact by
    enumeration up to ``EXACT_PAIRS`` columns, else the normal limit of the sign-flip distribution."""
    d = np.atleast_2d(np.asarray(d, dtype=float))
    n = d.shape[1]
    t = np.abs(d.sum(axis=1))
    if n > EXACT_PAIRS:
        from scipy.stats import norm  # scipy is heavy to import; only the large-n branch needs it

        s = np.sqrt((d * d).sum(axis=1))
        z = np.divide(t, s, out=np.zeros_like(t), where=s > 0)
        return np.where(s > 0, 2 * norm.sf(z), 1.0)
    rows = np.arange(2 ** (n - 1))[:, None]  # the first sign fixed: -S gives the same |sum|
    signs = 1.0 - 2.0 * ((rows >> np.arange(n)) & 1)
    out = np.empty(len(d))
    for i in range(0, len(d), _CHUNK):
        null = np.abs(d[i : i + _CHUNK] @ signs.T)
        tol = 1e-12 * np.maximum(1.0, t[i : i + _CHUNK])
        out[i : i + _CHUNK] = (null >= (t[i : i + _CHUNK] - tol)[:, None]).mean(axis=1)
    return out


@lru_cache(maxsize=4096)
def simulated_power(n_pairs: int, effect: float, level: float, draws: int = DRAWS, seed: int = SEED) -> float:
    """The chance that the sign-flip test at ``level`` rejects with ``n_pairs`` normal differences of
    mean ``effect`` (in sd units), from ``draws`` seeded draws. ``effect`` inf: sd 0."""
    if min_attainable_p(n_pairs) > level:
        return 0.0
    if math.isinf(effect):
        return 1.0
    z = np.random.default_rng([seed, n_pairs]).standard_normal((draws, n_pairs))
    return float(np.mean(sign_flip_p(effect + z) <= level * (1 + 1e-12)))


def _effect(sd: float, delta: float) -> float:
    if sd < 0 or not math.isfinite(sd):
        raise ValueError(f"sd must be finite and >= 0 (got {sd!r})")
    return math.inf if sd == 0 else delta / sd


def normal_trials_needed(sd: float, delta: float, alpha: float = 0.05, power: float = 0.8) -> int:
    """The normal approximation (z test, known sd) the report used before: the lower start of the
    search, and the "before" of bench/experiments/power_tables.py."""
    return max(2, math.ceil(((z_quantile(1 - alpha / 2) + z_quantile(power)) * sd / delta) ** 2))


def trials_needed(sd: float, delta: float, alpha: float = 0.05, power: float = 0.8, family: int = 1) -> int:
    """Paired trials for the report's exact sign-flip test, at level alpha / ``family`` (Holm over
    that many tests), to detect ``delta`` with ``power`` (simulated); never fewer than the pairs
    whose smallest attainable p reaches that level. Above ``LARGE_PAIRS`` pairs, the paired t
    test's n (the test's limit there)."""
    if delta <= 0:
        raise ValueError(f"delta must be > 0 (got {delta!r})")
    level = family_level(alpha, family)
    effect = _effect(sd, delta)
    n = min_pairs(level)
    if math.isinf(effect):
        return n
    normal = normal_trials_needed(sd, delta, level, power)
    if normal > LARGE_PAIRS:
        return max(n, t_test_trials(effect, level, power, normal))
    n = max(n, normal - 2)
    while simulated_power(n, effect, level) < power:
        n += 1
        if n > LARGE_PAIRS:
            return max(n, t_test_trials(effect, level, power, n))
    return n


def t_test_trials(effect: float, level: float, power: float, start: int) -> int:
    """The paired t test's trials for ``effect`` (sd units) at two-sided ``level`` with ``power``:
    the least n >= ``start`` with ((t(1 - level/2; n-1) + t(power; n-1)) / effect)^2 <= n (G*Power's
    paired-t figures, to a pair)."""
    from scipy.stats import t  # scipy's import is heavy: only for the large-n case

    n = max(2, start)
    while ((t.ppf(1 - level / 2, n - 1) + t.ppf(power, n - 1)) / effect) ** 2 > n:
        n += 1
    return n


def detectable_difference(
    sd: float, n_pairs: int, alpha: float = 0.05, power: float = 0.8, family: int = 1
) -> float | None:
    """The smallest difference ``n_pairs`` paired trials detect with ``power`` by the exact test at
    level alpha / ``family``; None where no difference can be detected (the smallest attainable p
    is above that level)."""
    level = family_level(alpha, family)
    if min_attainable_p(n_pairs) > level:
        return None
    if sd == 0:
        return 0.0
    lo, hi = 0.0, 1.0
    while simulated_power(n_pairs, hi, level) < power:
        lo, hi = hi, 2 * hi
    for _ in range(30):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if simulated_power(n_pairs, mid, level) < power else (lo, mid)
        if hi - lo < 1e-4:
            break
    return hi * sd


def assumed_sd(rate: float, attempts_per_trial: float) -> float:
    """The stated assumption without a pilot: independent Bernoulli(rate) attempts in both arms."""
    return math.sqrt(2 * rate * (1 - rate) / attempts_per_trial)


def assumed_attempts(heap_size: float, rate: float, max_attempts: int) -> float:
    """Attempts a trial takes to clear ``heap_size`` objects at ``rate``, capped by the horizon."""
    return min(float(max_attempts), heap_size / rate)
