"""The report's cluster bootstrap (benchbin/report/bootstrap.py) against a brute-force one.

The reference resamples trials with ``rng.integers`` exactly as the project documents it (a
replicate draws T trials with replacement), expands every drawn trial into its attempts with
``np.repeat`` and recomputes each metric from the resampled attempts and trials: a ratio of sums
(successes / executed attempts, not the mean of the trials' success rates). The trials have very
different attempt counts, so a mean of per-trial ratios differs from the ratio of sums.
"""

import numpy as np
import pytest

from benchbin.report.bootstrap import cell_intervals, point_values, ratio_replicates, resample_counts
from benchbin.report.cells import RATIO_METRICS, Cell
from benchbin.report.metrics import average_precision
from benchbin.report.stats import studentized_interval

CYCLE = 7.0


EXECUTED = ([1, 20, 2, 15, 3, 18, 1, 12, 4], [2, 19, 1, 1, 14, 3, 20, 5, 1, 9, 2, 16])
SUCCESSES = ([0, 17, 0, 12, 1, 15, 0, 9, 1], [0, 16, 1, 0, 11, 0, 18, 2, 1, 7, 0, 13])


def unequal_cell(variant=0) -> Cell:
    """Trials with 1..20 executed attempts: the long ones mostly succeed, the short ones mostly
    fail, so the mean of the trials' rates is far below the ratio of sums."""
    executed = np.array(EXECUTED[variant], float)
    successes = np.array(SUCCESSES[variant], float)
    trials = len(executed)
    rng = np.random.default_rng(variant)
    n0 = rng.integers(3, 11, trials).astype(float)
    removed = np.minimum(successes, n0)
    plan_s = rng.uniform(0.5, 30.0, trials)
    # scored attempts: every executed attempt, q random, y = its trial's successes first
    a_trial = np.repeat(np.arange(trials), executed.astype(int))
    y = np.concatenate([np.arange(int(n)) < s for n, s in zip(executed, successes)])
    q = rng.random(len(a_trial))
    return Cell("run", "c", "p", "p", np.arange(trials), executed, successes, plan_s, n0, removed, CYCLE, q, y, a_trial)


def brute_force(cell: Cell, draws: np.ndarray) -> dict[str, np.ndarray]:
    """Every metric of every replicate; row r of ``draws`` holds the trial indices drawn."""
    att_trial = np.repeat(np.arange(cell.n_trials), cell.executed.astype(int))  # attempt -> its trial
    att_success = np.concatenate([np.arange(int(n)) < s for n, s in zip(cell.executed, cell.successes)])
    out = {m: [] for m in (*RATIO_METRICS, "ap")}
    for idx in draws:
        # the resampled attempts: each drawn trial's attempts, as often as it was drawn
        attempts = np.concatenate([np.flatnonzero(att_trial == t) for t in idx])
        succ, n_exec = att_success[attempts].sum(), len(attempts)
        out["success_rate"].append(succ / n_exec)
        out["percent_cleared"].append(100.0 * cell.removed[idx].sum() / cell.n0[idx].sum())
        out["pph"].append(3600.0 * succ / (n_exec * CYCLE + cell.plan_s[idx].sum()))
        scored = np.concatenate([np.flatnonzero(cell.a_trial == t) for t in idx])
        ap = average_precision(cell.q[scored], cell.y[scored])
        out["ap"].append(np.nan if ap is None else ap)
    return {m: np.asarray(v, float) for m, v in out.items()}


RANGE = {"success_rate": (0.0, 1.0), "percent_cleared": (0.0, 100.0), "pph": (0.0, np.inf)}


def studentized_reference(cell: Cell, metric: str, draws: np.ndarray):
    """The report's interval of a ratio metric (bootstrap-t, tests/unit/test_studentized_interval.py
    checks its quantiles by hand) from each replicate's drawn trials, ratio and delta-method
    standard error recomputed in a loop over the drawn trials."""
    num, den = cell.parts(metric)

    def value_se(idx):
        r = sum(num[i] for i in idx) / sum(den[i] for i in idx)
        mean_den = sum(den[i] for i in idx) / len(idx)
        u = [(num[i] - r * den[i]) / mean_den for i in idx]
        return r, np.sqrt(sum(x * x for x in u) / (len(idx) * (len(idx) - 1)))

    theta, se = value_se(list(range(cell.n_trials)))
    star, se_star = np.array([value_se(list(row)) for row in draws]).T
    return studentized_interval(theta, se, star, se_star, cell.n_trials, RANGE[metric])


def test_the_point_values_are_ratios_of_sums():
    c = unequal_cell()
    pv = point_values(c)
    assert pv["success_rate"] == pytest.approx(c.successes.sum() / c.executed.sum(), rel=1e-12)
    assert pv["percent_cleared"] == pytest.approx(100 * c.removed.sum() / c.n0.sum(), rel=1e-12)
    assert pv["pph"] == pytest.approx(3600 * c.successes.sum() / (CYCLE * c.executed.sum() + c.plan_s.sum()), rel=1e-12)
    # the data are such that a mean of per-trial ratios is far from it
    assert abs(np.mean(c.successes / c.executed) - pv["success_rate"]) > 0.2


def test_replicates_equal_the_brute_force_bootstrap_with_the_same_draws():
    c = unequal_cell()
    b = 300
    draws = np.random.default_rng(42).integers(0, c.n_trials, size=(b, c.n_trials))
    want = brute_force(c, draws)
    counts = resample_counts(np.random.default_rng(42), c.n_trials, b)
    assert counts.shape == (b, c.n_trials)
    for m in RATIO_METRICS:
        np.testing.assert_allclose(ratio_replicates(*c.parts(m), counts), want[m], rtol=1e-12, err_msg=m)
    # and the replicates really differ from a mean of ratios
    mean_of_ratios = np.array([np.mean(c.successes[idx] / c.executed[idx]) for idx in draws])
    assert np.abs(mean_of_ratios - want["success_rate"]).max() > 0.05


def ap_of_draw(cell: Cell, idx) -> float:
    """AP of the attempts of the drawn trials ``idx`` (a trial drawn twice counts twice)."""
    scored = np.concatenate([np.flatnonzero(cell.a_trial == t) for t in idx])
    ap = average_precision(cell.q[scored], cell.y[scored])
    return np.nan if ap is None else ap


def loop_jackknife_se(stat, idx) -> float:
    """The jackknife standard error of ``stat`` over the draw ``idx``, each drawn trial left out in
    turn (a trial drawn twice, once each time), in a loop: sqrt((n - 1) / n sum (v_(i) - mean)^2), the
    undefined (NaN) leave-outs left out and the sum scaled by n over those kept."""
    idx = list(idx)
    n = len(idx)
    loo = np.array([stat(idx[:i] + idx[i + 1 :]) for i in range(n)])
    loo = loo[np.isfinite(loo)]
    return float(np.sqrt((n - 1) / n * np.sum((loo - loo.mean()) ** 2) * n / len(loo)))


def jackknife_se_of_draw(cell: Cell, idx) -> float:
    return loop_jackknife_se(lambda d: ap_of_draw(cell, d), idx)


def ap_studentized_reference(cell: Cell, draws: np.ndarray):
    """The report's AP interval (bootstrap-t, each replicate's standard error its own jackknife's),
    every AP recomputed from the resampled attempts in loops."""
    trials = list(range(cell.n_trials))
    theta, se = ap_of_draw(cell, trials), jackknife_se_of_draw(cell, trials)
    star = np.array([ap_of_draw(cell, row) for row in draws])
    se_star = np.array([jackknife_se_of_draw(cell, row) for row in draws])
    return studentized_interval(theta, se, star, se_star, cell.n_trials, (0.0, 1.0))


def test_the_paired_ap_difference_interval_is_the_brute_force_one():
    """AP(a) - AP(r) over pairs resampled together: the bootstrap-t of the difference, each
    replicate's standard error the jackknife's with one pair left out of both arms, t* no narrower
    than t(n - 1)'s, clipped to [-1, 1]; every AP recomputed from the drawn attempts in loops."""
    from scipy import stats

    from benchbin.report.bootstrap import paired_difference_interval
    from benchbin.report.metric_registry import METRIC

    a, r = unequal_cell(0), unequal_cell(0)
    r.q[:] = np.random.default_rng(5).random(len(r.q))  # the same heaps, the reference ranks worse
    n, b = a.n_trials, 300
    counts = resample_counts(np.random.default_rng(11), n, b)
    draws = [list(np.repeat(np.arange(n), row.astype(int))) for row in counts]

    def diff(idx):
        return ap_of_draw(a, idx) - ap_of_draw(r, idx)

    theta, s0 = diff(list(range(n))), loop_jackknife_se(diff, list(range(n)))
    t = np.sort([(diff(d) - theta) / loop_jackknife_se(diff, d) for d in draws])
    assert np.isfinite(t).all()
    tq = stats.t.ppf(0.975, n - 1)
    lo_t, hi_t = t[int(np.ceil(0.025 * b)) - 1], t[int(np.ceil(0.975 * b)) - 1]
    want = (max(-1.0, theta - max(hi_t, tq) * s0), min(1.0, theta - min(lo_t, -tq) * s0))
    assert paired_difference_interval(METRIC["ap"], a, r, counts) == pytest.approx(want, rel=1e-9)


def test_cell_intervals_are_the_brute_force_intervals():
    """Ratios: the studentized interval of the brute-force replicates (delta-method standard errors);
    AP: the same with each replicate's jackknife standard error."""
    c = unequal_cell(1)
    b = 400
    draws = np.random.default_rng(9).integers(0, c.n_trials, size=(b, c.n_trials))
    got = cell_intervals(c, b, np.random.default_rng(9))
    for m in (*RATIO_METRICS, "ap"):
        lo, hi = ap_studentized_reference(c, draws) if m == "ap" else studentized_reference(c, m, draws)
        assert got[m] == pytest.approx((lo, hi), rel=1e-9), m
        assert lo < point_values(c)[m] < hi, m


def test_a_two_trial_cell_by_hand():
    """Trials (1 of 1) and (2 of 10): the four equally likely resamples give 1, 3/11, 3/11, 4/20,
    never the mean-of-ratios values 1, 0.6, 0.6, 0.2."""
    c = Cell(
        "run",
        "c",
        "p",
        "p",
        np.arange(2),
        np.array([1.0, 10.0]),
        np.array([1.0, 2.0]),
        np.zeros(2),
        np.full(2, 5.0),
        np.array([1.0, 2.0]),
        CYCLE,
        np.zeros(0),
        np.zeros(0, bool),
        np.zeros(0, int),
    )
    counts = np.array([[2.0, 0.0], [1.0, 1.0], [0.0, 2.0]])
    np.testing.assert_allclose(ratio_replicates(*c.parts("success_rate"), counts), [1.0, 3 / 11, 4 / 20], rtol=1e-12)
    assert point_values(c)["success_rate"] == pytest.approx(3 / 11, rel=1e-12)


def test_ap_replicates_computed_in_small_blocks_equal_the_brute_force(monkeypatch):
    """AP replicates are computed ``BLOCK_ELEMENTS`` replicates x thresholds at a time: with a
    block of a few replicates (the last one partial) they are still the brute force's, row for row."""
    from benchbin.report import bootstrap
    from benchbin.report.bootstrap import ap_replicates

    c = unequal_cell()
    b = 37
    draws = np.random.default_rng(5).integers(0, c.n_trials, size=(b, c.n_trials))
    want = brute_force(c, draws)["ap"]
    counts = resample_counts(np.random.default_rng(5), c.n_trials, b)
    full = ap_replicates(c.q, c.y, c.a_trial, counts)
    n_thresholds = len(np.unique(c.q[c.y]))
    monkeypatch.setattr(bootstrap, "BLOCK_ELEMENTS", 4 * n_thresholds)
    blocked = ap_replicates(c.q, c.y, c.a_trial, counts)
    np.testing.assert_allclose(full, want, rtol=1e-12)
    np.testing.assert_allclose(blocked, want, rtol=1e-12)
    monkeypatch.setattr(bootstrap, "BLOCK_ELEMENTS", 1)  # fewer elements than thresholds: one replicate a block
    np.testing.assert_allclose(ap_replicates(c.q, c.y, c.a_trial, counts), want, rtol=1e-12)


def test_one_trial_gives_no_intervals_and_an_undefined_ap_gives_none():
    """One trial says nothing about the spread between heaps: every interval is None. With no
    successful scored attempt AP is undefined: its interval is None, the ratios' are the brute
    force's studentized intervals."""
    c = unequal_cell()
    one = Cell(
        "run", "c", "p", "p", np.arange(1), c.executed[:1], c.successes[:1], c.plan_s[:1], c.n0[:1], c.removed[:1],
        CYCLE, c.q[: int(c.executed[0])], c.y[: int(c.executed[0])], c.a_trial[: int(c.executed[0])],
    )  # fmt: skip
    assert cell_intervals(one, 200, np.random.default_rng(0)) == {m: None for m in (*RATIO_METRICS, "ap")}
    no_pos = Cell(
        "run", "c", "p", "p", c.seeds, c.executed, c.successes, c.plan_s, c.n0, c.removed, CYCLE, c.q,
        np.zeros_like(c.y), c.a_trial,
    )  # fmt: skip
    b = 300
    draws = np.random.default_rng(2).integers(0, c.n_trials, size=(b, c.n_trials))
    got = cell_intervals(no_pos, b, np.random.default_rng(2))
    assert got["ap"] is None and point_values(no_pos)["ap"] is None
    for m in RATIO_METRICS:
        assert got[m] == pytest.approx(studentized_reference(c, m, draws), rel=1e-9), m


def test_weighted_ap_by_hand_and_rows_without_a_weighted_positive():
    """Scores 0.9, 0.8, 0.7 with outcomes 1, 0, 1 (one attempt per unit): AP = (1 + 2/3) / 2. A
    row weighting no positive is NaN, a row weighting one positive once is that positive's
    precision (1/2 when the negative above it counts), and with no positive at all every row is NaN."""
    from benchbin.report.bootstrap import unit_weighted_ap

    q, y = np.array([0.9, 0.8, 0.7]), np.array([True, False, True])
    u = np.array([[1, 1, 1], [0, 1, 0], [0, 0, 0], [0, 1, 1], [2, 1, 1]], float)
    got = unit_weighted_ap(q, y, np.arange(3), u)
    want = [(1 + 2 / 3) / 2, np.nan, np.nan, 1 / 2, 2 / 3 * 1 + 1 / 3 * 3 / 4]  # last: a tie of two at the top
    np.testing.assert_allclose(got, want, rtol=1e-12)
    for row, g in zip(u, got):  # the reference: AP of the repeated attempts
        ap = average_precision(np.repeat(q, row.astype(int)), np.repeat(y, row.astype(int)))
        assert (ap is None and np.isnan(g)) or g == pytest.approx(ap, rel=1e-12)
    none = unit_weighted_ap(q, np.zeros(3, bool), np.arange(3), u)
    assert none.shape == (5,) and np.isnan(none).all()


def test_two_trials_are_enough_for_intervals():
    c = unequal_cell()
    two = Cell(
        "run", "c", "p", "p", np.arange(2), c.executed[1:3], c.successes[1:3], c.plan_s[1:3], c.n0[1:3],
        c.removed[1:3], CYCLE, np.zeros(0), np.zeros(0, bool), np.zeros(0, int),
    )  # fmt: skip
    b = 200
    draws = np.random.default_rng(6).integers(0, 2, size=(b, 2))
    got = cell_intervals(two, b, np.random.default_rng(6))
    assert got["ap"] is None
    for m in RATIO_METRICS:
        want = studentized_reference(two, m, draws)
        assert (got[m] is None and want is None) or got[m] == pytest.approx(want, rel=1e-9), m
    # half the resamples draw one trial twice (t* infinite): the rate's interval is its whole range,
    # PPH (no upper bound) has none
    assert got["success_rate"] == (0.0, 1.0) and got["pph"] is None


def test_a_replicate_with_a_single_executed_attempt_has_a_rate():
    """Trials (1 of 1) and (0 of 0): drawn once each the replicate has one executed attempt, so its
    success rate is 1; drawing only the empty trial leaves it undefined (NaN)."""
    counts = np.array([[1.0, 1.0], [2.0, 0.0], [0.0, 2.0]])
    got = ratio_replicates(np.array([1.0, 0.0]), np.array([1.0, 0.0]), counts)
    np.testing.assert_allclose(got, [1.0, 1.0, np.nan], rtol=1e-12)


def test_a_constant_confidence_gives_no_ap_and_no_ap_interval():
    """q the same for every attempt ranks nothing (the paper prints N/A): no AP and no interval,
    though the attempts have successes."""
    c = unequal_cell()
    flat = Cell(
        "run", "c", "p", "p", c.seeds, c.executed, c.successes, c.plan_s, c.n0, c.removed, CYCLE,
        np.full_like(c.q, 0.5), c.y, c.a_trial,
    )  # fmt: skip
    assert c.y.any() and point_values(flat)["ap"] is None
    got = cell_intervals(flat, 100, np.random.default_rng(1))
    assert got["ap"] is None and got["success_rate"] is not None
