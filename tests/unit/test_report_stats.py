"""The report's statistics against textbook values, exact enumeration and simulation."""

import itertools
import math

import numpy as np
import pytest

from benchbin.report.bootstrap import (
    cell_intervals,
    point_values,
    ratio_replicates,
    resample_counts,
    weighted_average_precision,
)
from benchbin.report.cells import Cell
from benchbin.report.compare import compare_cells, pair_indices, swap_matrix
from benchbin.report.metrics import average_precision
from benchbin.report.power import assumed_sd, detectable_difference, normal_trials_needed, paired_sd, trials_needed
from benchbin.report.stats import holm, percentile_interval, permutation_p_value, seeded_rng, wilson


def cell(
    successes,
    executed,
    seeds=None,
    q=None,
    y=None,
    a_trial=None,
    label="a",
    n0=None,
    removed=None,
    plan_s=None,
    cycle=7.0,
):
    s = np.asarray(successes, float)
    n = np.asarray(executed, float)
    t = len(s)
    return Cell(
        "run",
        "c",
        label,
        label,
        np.arange(t) if seeds is None else np.asarray(seeds),
        n,
        s,
        np.zeros(t) if plan_s is None else np.asarray(plan_s, float),
        np.full(t, 5.0) if n0 is None else np.asarray(n0, float),
        s.copy() if removed is None else np.asarray(removed, float),
        cycle,
        np.zeros(0) if q is None else np.asarray(q, float),
        np.zeros(0, bool) if y is None else np.asarray(y),
        np.zeros(0, int) if a_trial is None else np.asarray(a_trial, int),
    )


def test_wilson_textbook_values():
    lo, hi = wilson(8, 10)
    assert (round(lo, 3), round(hi, 3)) == (0.490, 0.943)
    lo, hi = wilson(0, 10)
    assert lo == 0 and hi == pytest.approx(1.959964**2 / (10 + 1.959964**2), abs=1e-6)  # 0.2775
    lo, hi = wilson(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(1 - 0.2775, abs=1e-4)
    assert wilson(0, 0) is None


def test_holm_on_a_known_list():
    # sorted 0.005, 0.01, 0.03, 0.04 -> x4, x3, x2, x1 = 0.02, 0.03, 0.06, 0.04 -> running max 0.06
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    out = holm([0.5, None, 0.01])  # None is no test: left out of the family (m = 2)
    assert out[1] is None and out[0] == pytest.approx(0.5) and out[2] == pytest.approx(0.02)
    assert holm([0.6, 0.7]) == pytest.approx([1.0, 1.0])  # capped at 1
    assert holm([]) == []


def test_percentile_interval_and_p_values():
    assert percentile_interval(np.arange(101.0)) == pytest.approx((2.5, 97.5))
    assert percentile_interval(np.r_[np.full(60, np.nan), np.ones(40)]) is None  # mostly undefined
    assert permutation_p_value(2.0, np.array([2.0, -2.0, 1.0, 0.0]), exact=True) == 0.5
    assert permutation_p_value(2.0, np.array([1.0, 0.0, -1.0]), exact=False) == pytest.approx(1 / 4)
    assert permutation_p_value(float("nan"), np.ones(3), exact=True) is None


def _enumerated_p(a_s, a_n, r_s, r_n):
    """The paired permutation p-value of the success-rate difference, by brute force."""
    obs = sum(a_s) / sum(a_n) - sum(r_s) / sum(r_n)
    stats = []
    for swap in itertools.product([0, 1], repeat=len(a_s)):
        xs = [r if w else a for w, a, r in zip(swap, a_s, r_s)]
        xn = [r if w else a for w, a, r in zip(swap, a_n, r_n)]
        ys = [a if w else r for w, a, r in zip(swap, a_s, r_s)]
        yn = [a if w else r for w, a, r in zip(swap, a_n, r_n)]
        stats.append(sum(xs) / sum(xn) - sum(ys) / sum(yn))
    return obs, sum(abs(t) >= abs(obs) - 1e-12 for t in stats) / len(stats)


def test_permutation_test_equals_exact_enumeration_on_a_tiny_case():
    a_s, a_n, r_s, r_n = [3, 2, 4], [4, 4, 5], [1, 2, 1], [4, 5, 4]
    obs, p = _enumerated_p(a_s, a_n, r_s, r_n)
    out = compare_cells(cell(a_s, a_n), cell(r_s, r_n, label="ref"), 200, 2000, seeded_rng(0, "t"))
    (succ,) = [c for c in out if c["metric"] == "success_rate"]
    assert succ["exact"] is True and succ["n_pairs"] == 3
    assert succ["difference"] == pytest.approx(obs) and succ["p_value"] == pytest.approx(p)
    # equal denominators: the sign-flip test; three positive pairs -> only the identity and the full
    # swap are as extreme: p = 2 / 8
    out = compare_cells(
        cell([2, 3, 4], [4, 4, 4]), cell([1, 1, 1], [4, 4, 4], label="ref"), 200, 2000, seeded_rng(0, "t")
    )
    assert out[0]["p_value"] == pytest.approx(0.25)


def test_permutation_p_value_of_ap_by_enumeration():
    # two pairs, two attempts each; AP differences under every swap computed with average_precision
    qa, ya, ta = [0.9, 0.2, 0.8, 0.1], [1, 0, 1, 0], [0, 0, 1, 1]
    qr, yr, tr = [0.3, 0.7, 0.6, 0.4], [1, 0, 1, 0], [0, 0, 1, 1]
    a = cell([1, 1], [2, 2], q=qa, y=ya, a_trial=ta)
    r = cell([1, 1], [2, 2], q=qr, y=yr, a_trial=tr, label="ref")
    stats = []
    for swap in itertools.product([0, 1], repeat=2):
        x = [(q, y) for q, y, t in zip(qa, ya, ta) if not swap[t]] + [(q, y) for q, y, t in zip(qr, yr, tr) if swap[t]]
        z = [(q, y) for q, y, t in zip(qr, yr, tr) if not swap[t]] + [(q, y) for q, y, t in zip(qa, ya, ta) if swap[t]]
        stats.append(average_precision(*zip(*x)) - average_precision(*zip(*z)))
    obs = stats[0]
    (ap,) = [c for c in compare_cells(a, r, 100, 100, seeded_rng(0)) if c["metric"] == "ap"]
    assert ap["difference"] == pytest.approx(obs) and obs > 0
    assert ap["p_value"] == pytest.approx(sum(abs(t) >= abs(obs) - 1e-12 for t in stats) / 4)


def test_weighted_ap_is_ap_of_the_resampled_multiset():
    rng = np.random.default_rng(1)
    q = np.round(rng.random(40), 1)  # many ties
    y = rng.random(40) < 0.4
    w = rng.integers(0, 3, size=(25, 40))
    got = weighted_average_precision(q, y, w)
    for row, g in zip(w, got):
        want = average_precision(np.repeat(q, row), np.repeat(y, row))
        assert (want is None and np.isnan(g)) or g == pytest.approx(want)


def test_resample_counts():
    c = resample_counts(np.random.default_rng(3), 7, 500)
    assert c.shape == (500, 7) and (c.sum(axis=1) == 7).all() and (c >= 0).all()
    assert np.array_equal(c, resample_counts(np.random.default_rng(3), 7, 500))
    assert c.mean() == pytest.approx(1.0) and abs(c[:, 0].var() - 6 / 7) < 0.15  # multinomial(7, 1/7)


def _clustered(rng, trials=25, m=10):
    p = rng.beta(2, 2, size=trials)  # heap effect: true rate 0.5, intra-heap correlation 0.2
    s = rng.binomial(m, p)
    return cell(s, np.full(trials, m))


def test_cluster_bootstrap_covers_and_wilson_does_not_on_clustered_data():
    rng = np.random.default_rng(11)
    boot_hits = wilson_hits = 0
    n = 300
    for i in range(n):
        c = _clustered(rng)
        lo, hi = cell_intervals(c, 1000, seeded_rng(0, str(i)))["success_rate"]
        boot_hits += lo <= 0.5 <= hi
        wlo, whi = wilson(int(c.successes.sum()), int(c.executed.sum()))
        wilson_hits += wlo <= 0.5 <= whi
    assert 0.89 <= boot_hits / n <= 0.99
    assert wilson_hits / n < 0.85  # attempts on one heap are not independent


def test_cell_intervals_are_seeded_and_need_two_trials():
    c = _clustered(np.random.default_rng(2))
    assert cell_intervals(c, 300, seeded_rng(5, "x")) == cell_intervals(c, 300, seeded_rng(5, "x"))
    assert cell_intervals(c, 300, seeded_rng(5, "x")) != cell_intervals(c, 300, seeded_rng(6, "x"))
    one = cell([3], [5])
    assert set(cell_intervals(one, 100, seeded_rng(0)).values()) == {None}
    pv = point_values(cell([1, 2], [4, 4], plan_s=[1.0, 1.0], cycle=7.0))
    assert pv["success_rate"] == 3 / 8 and pv["pph"] == pytest.approx(3600 * 3 / (8 * 7 + 2)) and pv["ap"] is None


def test_ratio_replicates_of_the_identity_resample():
    num, den = np.array([1.0, 2.0, 3.0]), np.array([2.0, 2.0, 4.0])
    assert ratio_replicates(num, den, np.ones((1, 3)))[0] == pytest.approx(6 / 8)
    assert np.isnan(ratio_replicates(num, np.zeros(3), np.ones((1, 3)))[0])


def test_pairing_by_seed_and_swap_matrix():
    a = cell([1, 1, 1], [2, 2, 2], seeds=[10, 11, 12])
    r = cell([0, 0, 0], [2, 2, 2], seeds=[12, 10, 99], label="ref")
    ia, ir = pair_indices(a, r)
    assert ia.tolist() == [0, 2] and ir.tolist() == [1, 0]
    s, exact = swap_matrix(np.random.default_rng(0), 3, 8)
    assert exact and s.shape == (8, 3) and len({tuple(x) for x in s}) == 8
    s, exact = swap_matrix(np.random.default_rng(0), 4, 8)
    assert not exact and s.shape == (8, 4)
    out = compare_cells(a, cell([1], [2], seeds=[77], label="ref"), 10, 10, seeded_rng(0))
    assert all(c["n_pairs"] == 0 and c["difference"] is None and "no paired trials" in c["note"] for c in out)


def test_power_formulas():
    z = 1.959964 + 0.841621
    assert normal_trials_needed(1.0, 0.5) == math.ceil((z * 1.0 / 0.5) ** 2) == 32
    assert trials_needed(1.0, 0.5) in (33, 34)  # the exact test needs slightly more than the z test
    assert detectable_difference(1.0, 32) == pytest.approx(z / math.sqrt(32), rel=0.06)
    assert assumed_sd(0.5, 10) == pytest.approx(math.sqrt(2 * 0.25 / 10))
    with pytest.raises(ValueError):
        trials_needed(1.0, 0.0)


def _paired(rng, trials, m=8, delta=0.1):
    """Paired trials: a heap effect shared by both arms, arm A's rate delta above B's on every heap."""
    pb = rng.uniform(0.3, 0.6, size=trials)
    a = cell(rng.binomial(m, pb + delta), np.full(trials, m))
    r = cell(rng.binomial(m, pb), np.full(trials, m), label="ref")
    return a, r


def test_trials_needed_from_a_pilot_gives_the_stated_power_with_the_report_test():
    rng = np.random.default_rng(5)
    sd = paired_sd(*_paired(rng, 3000))
    t = trials_needed(sd, 0.1)
    assert 30 <= t <= 70  # binomial spread only: the shared heap effect cancels in the pairs
    n, rejected = 200, 0
    for i in range(n):
        a, r = _paired(rng, t)
        (succ,) = [c for c in compare_cells(a, r, 20, 400, seeded_rng(0, str(i))) if c["metric"] == "success_rate"]
        rejected += succ["p_value"] < 0.05
    assert 0.70 <= rejected / n <= 0.90


def test_clearance_curves_and_precision_recall_points():
    import pandas as pd

    from benchbin.report.figures import clearance_curves, precision_recall_curve

    trials = pd.DataFrame(
        {
            "run": "r",
            "condition": "c",
            "policy": "p",
            "trial_uid": ["t1", "t2", "t3"],
            "n_objects_initial": [2, 2, 4],
            "n_objects_remaining": [0, 2, 4],
        }
    )
    attempts = pd.DataFrame(
        {
            "run": "r",
            "condition": "c",
            "policy": "p",
            "trial_uid": ["t1", "t1", "t2"],
            "attempt": [0, 1, 0],
            "objects_after": [1, 0, 2],
        }
    )
    ((label, (x, f)),) = clearance_curves(attempts, trials, "c", lambda run, pol: f"{pol}@{run}").items()
    # t1: 0, 1/2, 1; t2: 0, 0, 0 (one failure, then it stopped); t3: no attempt (an error): 0
    assert label == "p@r" and x.tolist() == [0, 1, 2] and f == pytest.approx([0, 0.5 / 3, 1 / 3])
    q = np.array([0.9, 0.8, 0.8, 0.3, 0.1])
    y = np.array([1, 0, 1, 1, 0], bool)
    rec, prec = precision_recall_curve(q, y)
    assert rec.tolist() == pytest.approx([1 / 3, 2 / 3, 1, 1]) and prec.tolist() == pytest.approx(
        [1, 2 / 3, 3 / 4, 3 / 5]
    )
    assert np.sum(np.diff(rec, prepend=0) * prec) == pytest.approx(average_precision(q, y))
