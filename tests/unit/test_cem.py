"""The cross-entropy method of the GQ-CNN policies (benchbin.planning.cem) on an analytic score: it
concentrates on the peak, keeps only accepted samples, is deterministic under a seed, its elite."""

import numpy as np
import pytest

from benchbin.planning.cem import CEMConfig, CEMError, cross_entropy_method, elite_indices

PEAK = np.array([70.0, 30.0])


def peak_score(x):
    return np.exp(-0.5 * (((x - PEAK) / 8.0) ** 2).sum(axis=1))


def everything(x):
    return np.ones(len(x), dtype=bool)


@pytest.mark.parametrize("seed", range(4))
def test_cem_concentrates_on_the_peak(seed):
    rng = np.random.default_rng(seed)
    cand = rng.uniform(0, 100, (1000, 2))
    calls = []

    def score(x):
        calls.append(len(x))
        return peak_score(x)

    res = cross_entropy_method(cand, score, everything, CEMConfig(), rng)
    assert calls == [250, 50, 50, 50] and res.evaluated == 400
    elite_q = [r.elite_mean_q for r in res.rounds[:-1]]
    assert elite_q == sorted(elite_q) and elite_q[-1] > 2 * elite_q[0]
    seed_spread = np.linalg.norm(cand - PEAK, axis=1).mean()  # about 45
    assert np.linalg.norm(res.last_round - PEAK, axis=1).mean() < 0.25 * seed_spread
    assert np.linalg.norm(res.features - PEAK) < 8.0
    assert res.q == pytest.approx(peak_score(res.features[None])[0])
    assert res.q == pytest.approx(peak_score(res.last_round).max())  # the final round's argmax


def test_cem_select_all_keeps_the_best_scored_sample():
    rng = np.random.default_rng(1)
    cand = rng.uniform(0, 100, (1000, 2))
    seen = []

    def score(x):
        seen.append(x.copy())
        return peak_score(x)

    res = cross_entropy_method(cand, score, everything, CEMConfig(select="all"), rng)
    allx = np.concatenate(seen)
    assert res.q == pytest.approx(peak_score(allx).max())


def test_cem_keeps_only_accepted_samples():
    rng = np.random.default_rng(2)
    cand = rng.uniform(0, 100, (1000, 2))
    seen = []

    def score(x):
        seen.append(x.copy())
        return peak_score(x)

    left = lambda x: x[:, 0] < 60.0  # the peak (x = 70) is outside
    res = cross_entropy_method(cand, score, left, CEMConfig(), rng)
    assert all((s[:, 0] < 60.0).all() for s in seen)
    assert 50.0 < res.features[0] < 60.0 and abs(res.features[1] - PEAK[1]) < 12.0


def test_cem_is_deterministic_under_a_seed():
    cand = np.random.default_rng(0).uniform(0, 100, (500, 2))
    a = cross_entropy_method(cand, peak_score, everything, CEMConfig(), np.random.default_rng(5))
    b = cross_entropy_method(cand, peak_score, everything, CEMConfig(), np.random.default_rng(5))
    c = cross_entropy_method(cand, peak_score, everything, CEMConfig(), np.random.default_rng(6))
    assert np.array_equal(a.features, b.features) and a.q == b.q
    assert not np.array_equal(a.features, c.features)


def test_cem_fails_when_nothing_is_accepted():
    cand = np.random.default_rng(0).uniform(0, 100, (100, 2))
    with pytest.raises(CEMError, match="none of the 100 candidates"):
        cross_entropy_method(cand, peak_score, lambda x: np.zeros(len(x), bool), CEMConfig(), np.random.default_rng(0))
    only_seeds = lambda x: np.isin(x[:, 0], cand[:, 0])  # accepts the candidates, never a mixture sample
    with pytest.raises(CEMError, match="no mixture sample was accepted in 10 draws of 50"):
        cross_entropy_method(cand, peak_score, only_seeds, CEMConfig(), np.random.default_rng(0))


def test_elite_is_the_top_quarter_rounded_up():
    q = np.array([0.1, 0.9, 0.5, 0.9, 0.3])
    assert elite_indices(q, 0.25).tolist() == [1, 3]  # ceil(1.25) = 2, ties by index
    assert len(elite_indices(np.zeros(250), 0.25)) == 63
    assert elite_indices(np.array([0.5, 0.2, 0.7]), 0.25).tolist() == [2, 0]  # a mixture needs two


def test_cem_with_a_single_candidate_scores_it_and_stops():
    res = cross_entropy_method(np.array([[70.0, 31.0]]), peak_score, everything, CEMConfig(), np.random.default_rng(0))
    assert res.evaluated == 1 and res.features.tolist() == [70.0, 31.0] and len(res.rounds) == 1
