"""The report's paired comparison and the sequential design use one definition of a paired trial
(``metric_registry.paired_trial_values``): on every paired trial of a synthetic run, with trials
that executed nothing, they hold the same pairs with the same values."""

from __future__ import annotations

import numpy as np
import pytest

from benchbin.report.cells import build_cells
from benchbin.report.compare import compare_cells, pair_indices
from benchbin.report.metric_registry import METRIC, paired_trial_values
from benchbin.results.frames import load_run as load_frames
from benchbin.results.store import load_run as load_records
from benchbin.run.rounds import SequentialPlan, trial_value
from benchbin.testing.synthetic_run import make_run

METRICS = ("success_rate", "percent_cleared")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    # many no-grasp calls and short horizons: several trials execute nothing
    return make_run(
        tmp_path_factory.mktemp("paired") / "run",
        {"a": 0.6, "b": 0.4},
        no_grasp_p=0.6,
        max_attempts=2,
        consecutive_failures=2,
        conditions=(("heap3", 3, 30),),
        gen_seed=5,
    )


def _values(run_dir, metric):
    records = load_records(run_dir)
    by_uid: dict[str, list] = {}
    for a in records.attempts:
        by_uid.setdefault(a["trial_uid"], []).append(a)
    return {
        (t["condition"], t["trial"], t["policy"]): trial_value(t, by_uid.get(t["trial_uid"], []), metric)
        for t in records.trials
    }


@pytest.mark.parametrize("metric", METRICS)
def test_report_and_sequential_agree_on_every_paired_trial(run_dir, metric):
    values = _values(run_dir, metric)
    cells = build_cells(load_frames(run_dir), "run", lambda p: p)
    a, r = cells[("heap3", "b")], cells[("heap3", "a")]
    ia, ir = pair_indices(a, r)
    m = METRIC[metric]
    va, vr = paired_trial_values(m, a.subset(ia)), paired_trial_values(m, r.subset(ir))
    trial_of = {int(s): t for t, s in enumerate(a.seeds)}  # trials are in trial order
    for k in range(len(ia)):
        t = trial_of[int(a.seeds[ia[k]])]
        for got, want in ((va[k], values[("heap3", t, "b")]), (vr[k], values[("heap3", t, "a")])):
            assert (want is None) == bool(np.isnan(got))
            if want is not None:
                assert got == pytest.approx(want, abs=1e-12)
    empty = int(np.sum(np.isnan(va) | np.isnan(vr)))
    if metric == "success_rate":
        assert empty >= 3, "the fixture must hold trials that executed nothing"

    class _Spec:
        reference, round_size, alpha, margin = "a", 5, 0.05, None

    class _Proto:
        sequential, seed = _Spec(), 3

        @staticmethod
        def policy_entries():
            return [type("P", (), {"key": k})() for k in ("a", "b")]

        conditions = [type("C", (), {"name": "heap3", "trials": 30})()]

    _Spec.metric = metric
    diffs, excluded = SequentialPlan(_Proto()).paired(values, "heap3", "b")
    row = next(c for c in compare_cells(a, r, 200, 200, np.random.default_rng(0)) if c["metric"] == metric)
    # the same pairs: the report's left-out pairs are the sequential design's excluded trials
    assert row["n_pairs"] == len(diffs) == len(ia) - empty
    assert row["pairs_left_out"] == excluded == empty
    kept = ~(np.isnan(va) | np.isnan(vr))
    assert np.allclose(sorted(np.asarray(diffs)), sorted((va - vr)[kept]))
    # the report's difference is the ratio of sums over exactly those pairs
    sa, sr = a.subset(ia[kept]), r.subset(ir[kept])
    want = m.value(sa) - m.value(sr)
    assert row["difference"] == pytest.approx(want)
