"""The report's interval of a ratio metric and of a paired difference (the studentized cluster
bootstrap of benchbin/report/bootstrap.py and stats.py) against a brute-force loop: every
replicate's trials listed one by one, its ratio and delta-method standard error recomputed from
them, t* sorted and its order statistics taken, the t(n - 1) floor and the metric's range applied
by hand; and its coverage on a small simulation of clustered attempts."""

import math

import numpy as np
import pytest
from scipy import stats

from benchbin.report.bootstrap import (
    cell_intervals,
    paired_difference_interval,
    ratio_interval,
    ratio_terms_se,
    resample_counts,
)
from benchbin.report.cells import Cell
from benchbin.report.metric_registry import METRIC
from benchbin.report.stats import percentile_interval, studentized_interval


def brute_value_se(terms, idx):
    """sum_k sign_k ratio_k of the trials ``idx`` (a list, repeats allowed) and its delta-method se."""
    n = len(idx)
    value, u = 0.0, [0.0] * n
    for sign, num, den in terms:
        s_num = sum(num[i] for i in idx)
        s_den = sum(den[i] for i in idx)
        r = s_num / s_den
        value += sign * r
        for j, i in enumerate(idx):
            u[j] += sign * (num[i] - r * den[i]) / (s_den / n)
    return value, math.sqrt(sum(x * x for x in u) / (n * (n - 1)))


def brute_interval(terms, draws, bounds, floor):
    """The studentized interval by loops; ``draws`` (B, n) holds each replicate's trial indices."""
    n = draws.shape[1]
    theta, se = brute_value_se(terms, list(range(n)))
    ts = []
    for row in draws:
        v, s = brute_value_se(terms, list(row))
        if s > 0:
            ts.append((v - theta) / s)
        else:
            ts.append(0.0 if abs(v - theta) <= 1e-12 else math.copysign(math.inf, v - theta))
    ts.sort()
    b = len(ts)
    lo_t = next(x for j, x in enumerate(ts) if (j + 1) / b >= 0.025 - 1e-12)  # at least 2.5 % at or below it
    hi_t = next(x for j, x in enumerate(ts) if (j + 1) / b >= 0.975 - 1e-12)
    tq = stats.t.ppf(0.975, n - 1) if floor else 0.0
    lo = theta - max(hi_t, tq) * se
    hi = theta - min(lo_t, -tq) * se
    return max(lo, bounds[0]), min(hi, bounds[1])


def draws_of(counts):
    """Trial indices of each replicate from its draw counts (the order does not matter)."""
    return np.array([np.repeat(np.arange(counts.shape[1]), row.astype(int)) for row in counts])


def small_cell(successes, executed, seed=0):
    rng = np.random.default_rng(seed)
    s, e = np.asarray(successes, float), np.asarray(executed, float)
    t = len(e)
    n0 = np.full(t, 12.0)
    return Cell(
        "run", "c", "p", "p", np.arange(t), e, s, rng.uniform(1, 20, t), n0, np.minimum(s, n0), 7.0,
        np.zeros(0), np.zeros(0, bool), np.zeros(0, int),
    )  # fmt: skip


A = small_cell([3, 9, 0, 5, 7, 2, 11, 4], [5, 12, 3, 9, 8, 6, 14, 4], seed=1)
R = small_cell([1, 8, 1, 2, 6, 0, 9, 4], [4, 13, 2, 10, 9, 5, 12, 6], seed=2)


@pytest.mark.parametrize("name", ["success_rate", "percent_cleared", "pph"])
def test_rate_interval_equals_the_brute_force_loop(name):
    m = METRIC[name]
    counts = resample_counts(np.random.default_rng(4), A.n_trials, 400)
    num, den = m.parts(A)
    bounds = {"success_rate": (0, 1), "percent_cleared": (0, 100), "pph": (0, math.inf)}[name]
    want = brute_interval([(1.0, num, den)], draws_of(counts), bounds, floor=False)
    assert ratio_interval(num, den, counts) == pytest.approx(want, rel=1e-10)


@pytest.mark.parametrize("name", ["success_rate", "percent_cleared", "pph"])
def test_paired_difference_interval_equals_the_brute_force_loop(name):
    m = METRIC[name]
    counts = resample_counts(np.random.default_rng(5), A.n_trials, 400)
    top = {"success_rate": 1, "percent_cleared": 100, "pph": math.inf}[name]
    terms = [(1.0, *m.parts(A)), (-1.0, *m.parts(R))]
    want = brute_interval(terms, draws_of(counts), (-top, top), floor=True)
    assert paired_difference_interval(m, A, R, counts) == pytest.approx(want, rel=1e-10)


def test_vectorised_values_and_standard_errors_equal_the_loop():
    counts = resample_counts(np.random.default_rng(6), A.n_trials, 50)
    terms = [(1.0, A.successes, A.executed), (-1.0, R.successes, R.executed)]
    value, se = ratio_terms_se(terms, counts)
    for row, v, s in zip(draws_of(counts), value, se):
        bv, bs = brute_value_se(terms, list(row))
        assert (v, s) == pytest.approx((bv, bs), rel=1e-10)


def test_cell_intervals_use_the_studentized_interval_for_ratios_and_the_jackknife_one_for_ap():
    rng = np.random.default_rng(8)
    t = 12
    executed = rng.integers(3, 15, t).astype(float)
    successes = rng.binomial(executed.astype(int), 0.6).astype(float)
    a_trial = np.repeat(np.arange(t), executed.astype(int))
    y = np.concatenate([np.arange(int(n)) < s for n, s in zip(executed, successes)])
    c = Cell(
        "run", "c", "p", "p", np.arange(t), executed, successes, rng.uniform(1, 9, t), np.full(t, 20.0),
        successes, 7.0, rng.random(len(y)), y, a_trial,
    )  # fmt: skip
    got = cell_intervals(c, 300, np.random.default_rng(3))
    counts = resample_counts(np.random.default_rng(3), t, 300)
    for name in ("success_rate", "percent_cleared", "pph"):
        top = {"success_rate": 1, "percent_cleared": 100, "pph": math.inf}[name]
        want = brute_interval([(1.0, *METRIC[name].parts(c))], draws_of(counts), (0, top), floor=False)
        assert got[name] == pytest.approx(want, rel=1e-10), name
    from benchbin.report.bootstrap import ap_interval, ap_replicates

    want = ap_interval(lambda w: ap_replicates(c.q, c.y, c.a_trial, w), t, counts, difference=False)
    assert got["ap"] == pytest.approx(want, rel=1e-12)
    # the studentized interval, not the percentile one (test_bootstrap_reference checks it by loops)
    assert got["ap"] != pytest.approx(percentile_interval(ap_replicates(c.q, c.y, c.a_trial, counts)), abs=1e-3)


def test_the_t_floor_widens_short_bootstrap_quantiles_and_bounds_clip():
    # replicates with t* inside +-1: the t(4) quantile 2.776 sets both limits
    got = studentized_interval(0.5, 0.1, np.linspace(0.45, 0.55, 101), np.full(101, 0.1), 5, t_floor=True)
    assert got == pytest.approx((0.5 - 0.2776445, 0.5 + 0.2776445), rel=1e-6)
    # without the floor: the bootstrap-t quantiles, t* from -0.5 to 0.5 (2.5 % and 97.5 % order statistics)
    got = studentized_interval(0.5, 0.1, np.linspace(0.45, 0.55, 101), np.full(101, 0.1), 5)
    assert got == pytest.approx((0.5 - 0.048 * 1.0, 0.5 + 0.048 * 1.0), rel=1e-6)
    # long bootstrap quantiles are kept; the range clips them
    star = np.r_[np.full(10, 0.9), np.full(91, 0.5)]  # t* = 4 for 10 % of the replicates
    lo, hi = studentized_interval(0.5, 0.1, star, np.full(101, 0.1), 30, bounds=(0.0, 1.0), t_floor=True)
    assert lo == pytest.approx(0.5 - 4 * 0.1) and hi == pytest.approx(0.5 + stats.t.ppf(0.975, 29) * 0.1)
    assert studentized_interval(0.95, 0.1, star, np.full(101, 0.1), 30, bounds=(0.0, 1.0), t_floor=True)[1] == 1.0


def test_zero_standard_errors_and_undefined_replicates():
    # se* = 0 above the estimate: t* = +inf; as more than 2.5 % of them are, the lower limit is unbounded
    # (bootstrap-t: the upper tail of t* sets the lower limit) and only the range gives it
    star = np.r_[np.full(5, 0.9), np.linspace(0.4, 0.6, 95)]
    se_star = np.r_[np.zeros(5), np.full(95, 0.1)]
    assert studentized_interval(0.5, 0.1, star, se_star, 10, t_floor=True) is None
    lo, hi = studentized_interval(0.5, 0.1, star, se_star, 10, bounds=(0.0, 1.0), t_floor=True)
    assert lo == 0.0 and hi == pytest.approx(0.5 + stats.t.ppf(0.975, 9) * 0.1)
    # all trials alike: se = 0, the interval is the point
    assert studentized_interval(0.5, 0.0, np.full(20, 0.5), np.zeros(20), 10) == (0.5, 0.5)
    # mostly undefined replicates, too few units, an undefined estimate
    assert studentized_interval(0.5, 0.1, np.r_[np.full(60, np.nan), np.ones(40)], np.ones(100), 10) is None
    assert studentized_interval(0.5, 0.1, np.ones(10), np.ones(10), 1) is None
    assert studentized_interval(math.nan, 0.1, np.ones(10), np.ones(10), 5) is None


def test_a_constant_rate_gives_the_point():
    c = small_cell([2, 4, 6], [4, 8, 12])
    counts = resample_counts(np.random.default_rng(0), 3, 100)
    assert ratio_interval(c.successes, c.executed, counts) == pytest.approx((0.5, 0.5))


def test_coverage_at_ten_trials_beats_the_percentile_interval():
    """Rate 0.5, 10 trials of 2-20 attempts, per-trial rates Beta(2, 2): the studentized interval
    covers within 2.5 points of 95 % on 500 replications (binomial se 1 point), the percentile one
    about 5 points less (bench/experiments/interval_coverage.py measures it at 2000 a cell)."""
    rng = np.random.default_rng(35)
    hits = pct = 0
    reps = 500
    for _ in range(reps):
        m = rng.integers(2, 21, 10).astype(float)
        k = rng.binomial(m.astype(int), rng.beta(2, 2, 10)).astype(float)
        counts = resample_counts(rng, 10, 999)
        lo, hi = ratio_interval(k, m, counts)
        hits += lo <= 0.5 <= hi
        plo, phi = percentile_interval((counts @ k) / (counts @ m))
        pct += plo <= 0.5 <= phi
    assert 0.925 <= hits / reps <= 0.975
    assert hits - pct >= 10


def test_the_report_notes_rows_and_comparisons_below_ten_trials():
    from types import SimpleNamespace

    from benchbin.report.sections import _small_n_notes

    rows = [
        {"condition": "heap5", "policy": "a", "trials": 4},
        {"condition": "heap5", "policy": "b", "trials": 10},
        {"condition": "heap9", "policy": "a", "trials": 1},  # one trial: no interval at all, not noted
    ]
    comps = [{"condition": "heap5", "policy": "b", "reference": "a", "n_pairs": 4}] * 2  # two metrics, one note
    note = _small_n_notes(SimpleNamespace(rows=rows, comparisons=comps))
    assert note[0].startswith("> Fewer than 10 trials: heap5 / a (4), heap5 / b vs a (4 pairs). ")
    assert "heap5 / b (10)" not in note[0] and "heap9" not in note[0] and note[1] == ""
    assert _small_n_notes(SimpleNamespace(rows=rows[1:], comparisons=[])) == []


def test_trials_that_executed_nothing_are_left_out_of_the_rates_resamples():
    """A cell of 24 trials of which 6 executed grasps: the success rate's interval is the one over
    those 6 (its own draws, after the shared ones). Over all 24, a replicate drawing mostly empty
    trials has no spread, and the interval was (0.068, 1.0); % cleared (every trial has objects)
    keeps the shared draws of all 24."""
    executed = np.array([0.0] * 18 + [6, 9, 4, 12, 7, 5])
    successes = np.array([0.0] * 18 + [3, 8, 1, 9, 2, 4])
    c = small_cell(successes, executed, seed=3)
    got = cell_intervals(c, 999, np.random.default_rng(12))
    rng = np.random.default_rng(12)
    shared = resample_counts(rng, 24, 999)
    own = resample_counts(rng, 6, 999)
    keep = np.flatnonzero(executed > 0)
    assert got["success_rate"] == pytest.approx(ratio_interval(successes[keep], executed[keep], own), rel=1e-12)
    assert got["percent_cleared"] == pytest.approx(
        ratio_interval(*METRIC["percent_cleared"].parts(c), shared), rel=1e-12
    )
    lo, hi = got["success_rate"]
    assert 0.2 < lo < successes.sum() / executed.sum() < hi < 0.95
