"""Power for the test the report runs (report/power.py) against independent references: every sign
flip enumerated by itertools, the report's own permutation test, scipy's exact permutation test in
a brute-force simulation with another seed, and the promises (no n below the attainable-p bound;
power at the promised n reaches the target)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats

from benchbin.report.cells import Cell
from benchbin.report.compare import compare_cells
from benchbin.report.power import (
    detectable_difference,
    min_attainable_p,
    min_pairs,
    sign_flip_p,
    simulated_power,
    trials_needed,
)
from benchbin.report.stats import seeded_rng


def _enumerated_p(d) -> float:
    t = abs(sum(d))
    flips = [abs(sum(s * x for s, x in zip(signs, d))) for signs in itertools.product((1, -1), repeat=len(d))]
    return sum(f >= t - 1e-12 for f in flips) / len(flips)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 11])
def test_sign_flip_p_is_every_sign_flip_enumerated(n):
    rng = np.random.default_rng(n)
    d = np.round(rng.normal(0.3, 1, size=(20, n)), 1)  # rounded: ties and zeros too
    d[0] = 0.5  # all equal: the smallest p
    want = [_enumerated_p(list(row)) for row in d]
    assert sign_flip_p(d) == pytest.approx(want, abs=1e-12)
    assert sign_flip_p(d[:1])[0] == pytest.approx(min_attainable_p(n))


def _cell(successes, label="a"):
    n = len(successes)
    return Cell(
        "run", "c", label, label, np.arange(n, dtype=np.int64), np.full(n, 4.0), np.asarray(successes, float),
        np.full(n, 0.1), np.full(n, 4.0), np.asarray(successes, float), 7.2, np.zeros(0), np.zeros(0, bool),
        np.zeros(0, int),
    )  # fmt: skip


def test_it_is_the_report_test_when_every_trial_has_the_same_attempts():
    rng = np.random.default_rng(3)
    for _ in range(5):
        sa, sr = rng.integers(0, 5, 7), rng.integers(0, 5, 7)
        (row,) = [
            c
            for c in compare_cells(_cell(sa), _cell(sr, "r"), 10, 4096, seeded_rng(0))
            if c["metric"] == "success_rate"
        ]
        assert row["exact"] and row["p_value"] == pytest.approx(sign_flip_p((sa - sr).astype(float))[0])
        nonzero = int(np.count_nonzero(sa - sr))
        assert row["min_p"] == pytest.approx(min_attainable_p(nonzero))


def test_no_n_below_the_attainable_p_bound():
    assert [min_pairs(a) for a in (0.5, 0.25, 0.05, 0.05 / 4, 0.01)] == [2, 3, 6, 8, 8]
    for sd in (0.0, 0.01, 0.1, 0.3):
        for delta in (0.05, 0.3, 0.9):
            for family in (1, 2, 5):
                n = trials_needed(sd, delta, 0.05, 0.8, family)
                assert min_attainable_p(n) <= 0.05 / family
                assert n >= min_pairs(0.05 / family)
    assert trials_needed(0.0, 0.3) == 6  # a pilot with sd 0: the bound, not 2
    assert detectable_difference(0.3, 5) is None and detectable_difference(0.3, 7, family=4) is None
    assert simulated_power(4, 10.0, 0.05) == 0.0


def _brute_power(n, effect, level, draws, seed):
    rng = np.random.default_rng(seed)
    d = effect + rng.standard_normal((draws, n))
    res = stats.permutation_test(
        (d, np.zeros_like(d)),
        lambda x, y, axis: np.mean(x - y, axis=axis),
        permutation_type="samples",
        n_resamples=np.inf,
        vectorized=True,
        axis=1,
    )
    return float(np.mean(res.pvalue <= level * (1 + 1e-9)))


@pytest.mark.parametrize("sd, delta, family", [(0.25, 0.3, 1), (0.2, 0.3, 3), (0.4, 0.6, 2)])
def test_power_at_the_promised_n_reaches_the_target_in_a_brute_force_simulation(sd, delta, family):
    n = trials_needed(sd, delta, 0.05, 0.8, family)
    assert n <= 12  # scipy enumerates every flip
    got = _brute_power(n, delta / sd, 0.05 / family, 1500, seed=99)
    assert got >= 0.8 - 0.035  # 3.4 standard errors of 1500 draws
    if n - 1 >= min_pairs(0.05 / family):  # and one pair fewer would not do (same draws)
        assert simulated_power(n - 1, delta / sd, 0.05 / family) < 0.8


def test_the_normal_limit_above_the_enumerated_pairs_agrees_with_enumeration():
    from benchbin.report import power

    rng = np.random.default_rng(7)
    d = 0.8 + rng.standard_normal((400, 14))
    limit = sign_flip_p(d)
    old, power.EXACT_PAIRS = power.EXACT_PAIRS, 14
    try:
        exact = sign_flip_p(d)
    finally:
        power.EXACT_PAIRS = old
    assert np.mean(np.abs(limit - exact)) < 0.01
    assert abs(np.mean(limit <= 0.05) - np.mean(exact <= 0.05)) < 0.03
