"""How many paired trials detect a difference in success rate.

A success rate is a ratio of per-trial sums, r = sum(s_i) / sum(n_i); linearised (the delta
method, as for any cluster-sampled ratio), its paired difference has variance sd^2 / T with the
per-pair value z_i = (s_Ai - r_A n_Ai) / mean(n_A) - (s_Bi - r_B n_Bi) / mean(n_B). That sd holds
both the spread between heaps and within a heap, and the pairing's correlation. Then a two-sided
test at level alpha has the requested power when T >= ((z_{1-alpha/2} + z_power) sd / delta)^2.

Without a pilot run the sd is an assumption, stated with the result: both policies succeed with
probability ``rate`` on independent attempts (no heap effect, no pairing gain), m attempts per
trial, so sd^2 = 2 rate (1 - rate) / m.
"""

from __future__ import annotations

import math

import numpy as np

from .stats import z_quantile


def paired_sd(a, r) -> float | None:
    """The sd of the linearised per-pair difference in success rate of two paired Cells (same
    trials in the same order); None with fewer than 2 pairs or no executed attempt in an arm."""
    if len(a.seeds) < 2 or a.executed.sum() <= 0 or r.executed.sum() <= 0:
        return None
    za = (a.successes - a.executed * (a.successes.sum() / a.executed.sum())) / a.executed.mean()
    zr = (r.successes - r.executed * (r.successes.sum() / r.executed.sum())) / r.executed.mean()
    return float(np.std(za - zr, ddof=1))


def _z(alpha: float, power: float) -> float:
    return z_quantile(1 - alpha / 2) + z_quantile(power)


def trials_needed(sd: float, delta: float, alpha: float = 0.05, power: float = 0.8) -> int:
    """Paired trials for a two-sided level-alpha test to detect ``delta`` with ``power``."""
    if delta <= 0:
        raise ValueError(f"delta must be > 0 (got {delta!r})")
    return max(2, math.ceil((_z(alpha, power) * sd / delta) ** 2))


def detectable_difference(sd: float, n_pairs: int, alpha: float = 0.05, power: float = 0.8) -> float:
    """The smallest difference ``n_pairs`` paired trials detect with ``power`` at level alpha."""
    return _z(alpha, power) * sd / math.sqrt(n_pairs)


def assumed_sd(rate: float, attempts_per_trial: float) -> float:
    """The stated assumption without a pilot: independent Bernoulli(rate) attempts in both arms."""
    return math.sqrt(2 * rate * (1 - rate) / attempts_per_trial)


def assumed_attempts(heap_size: float, rate: float, max_attempts: int) -> float:
    """Attempts a trial takes to clear ``heap_size`` objects at ``rate``, capped by the horizon."""
    return min(float(max_attempts), heap_size / rate)
