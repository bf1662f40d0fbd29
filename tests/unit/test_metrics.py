import pytest

from benchbin.report.metrics import average_precision, picks_per_hour_of, summarise
from benchbin.results.store import RunData
from builders import REPO_ROOT


def test_average_precision_known_values():
    # scikit-learn: average_precision_score([0, 0, 1, 1], [0.1, 0.4, 0.35, 0.8]) == 0.8333...
    assert average_precision([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]) == pytest.approx(0.8333333333)
    assert average_precision([0.9, 0.8, 0.1], [1, 1, 0]) == pytest.approx(1.0)
    assert average_precision([0.5, 0.5, 0.5, 0.5], [1, 0, 0, 0]) == pytest.approx(0.25)  # ties: one threshold
    assert average_precision([0.3, 0.2], [0, 0]) is None
    assert average_precision([], []) is None


def test_picks_per_hour_matches_the_paper_arithmetic():
    # Table 2: force closure 54 % at ~7.2 s per attempt -> 271 PPH
    assert picks_per_hour_of(54, 100, 0.0, 7.17) == pytest.approx(271, abs=1)
    assert picks_per_hour_of(92, 100, 100 * 0.9, 7.2) == pytest.approx(3600 / 8.1 * 0.92)


def _att(cond, pol, q, ok, plan=0.1, key="c/0/p", uid="u"):
    return {
        "condition": cond,
        "policy": pol,
        "q": q,
        "success": ok,
        "plan_time_s": plan,
        "reason": "success" if ok else "missed",
        "trial_uid": uid,
        "run_key": key,
    }


def test_summarise_rows():
    meta = {
        "protocol": {
            "timing": {"robot_cycle_s": 7.0},
            "conditions": [{"name": "c"}],
            "policies": [{"name": "p", "label": None}],
        }
    }
    trials = [
        {
            "condition": "c",
            "policy": "p",
            "n_objects_initial": 5,
            "n_objects_remaining": 1,
            "stop_reason": "max_attempts",
            "run_key": "c/0/p",
            "trial_uid": "u",
        },
        {
            "condition": "c",
            "policy": "p",
            "n_objects_initial": 5,
            "n_objects_remaining": 0,
            "stop_reason": "cleared",
            "run_key": "c/1/p",
            "trial_uid": "v",
        },
    ]
    attempts = [
        _att("c", "p", 0.9, True),
        _att("c", "p", 0.2, False),
        _att("c", "p", None, False, 0.3),
        _att("c", "p", 0.8, True),
    ]
    (row,) = summarise(RunData(None, meta, trials, attempts))
    assert row["trials"] == 2 and row["attempts"] == 4 and row["successes"] == 2 and row["no_grasp"] == 0
    assert row["success_rate"] == 0.5 and row["percent_cleared"] == pytest.approx(90.0)
    assert row["ap"] == pytest.approx(1.0)
    assert row["pph"] == pytest.approx(3600 * 2 / (4 * 7.0 + 0.6))
    # a call that found no grasp is no attempt: it costs its planning time only
    nog = dict(_att("c", "p", None, False, 0.5), reason="no_grasp")
    (row,) = summarise(RunData(None, meta, trials, attempts + [nog]))
    assert row["attempts"] == 4 and row["no_grasp"] == 1 and row["success_rate"] == 0.5
    assert row["pph"] == pytest.approx(3600 * 2 / (4 * 7.0 + 1.1))


def test_the_registry_names_each_metric_once_and_the_docs_list_it():

    from benchbin.report.metric_registry import METRIC, REGISTRY, metric, registry_markdown

    assert [m.name for m in REGISTRY] == ["success_rate", "ap", "percent_cleared", "pph"]  # report.json's keys
    assert [m.label for m in REGISTRY] == ["Success %", "AP %", "% Cleared", "PPH"]  # the column titles
    assert len(METRIC) == len(REGISTRY) and metric("pph") is METRIC["pph"]
    with pytest.raises(ValueError, match="unknown metric 'gsr'.*success_rate, ap, percent_cleared, pph"):
        metric("gsr")
    docs = (REPO_ROOT / "docs" / "reports.md").read_text()
    assert registry_markdown() in docs  # docs/reports.md shows the registry as it is


def test_a_metric_prints_and_reads_the_papers_numbers_on_its_scale():
    from benchbin.report.metric_registry import AP, PERCENT_CLEARED, PPH, SUCCESS_RATE

    assert SUCCESS_RATE.text(0.54321) == "54.3" and SUCCESS_RATE.text(0.54321, whole=True) == "54"
    assert PERCENT_CLEARED.text(97.04) == "97.0" and PPH.text(271.4) == "271" and AP.text(None) == "-"
    assert SUCCESS_RATE.difference_text(-0.0512) == "-5.1" and PPH.difference_text(12.6) == "+13"
    assert SUCCESS_RATE.from_paper(54) == 0.54 and PPH.from_paper(271) == 271.0 and AP.from_paper(None) is None
    assert SUCCESS_RATE.ci_key == "success_rate_ci" and SUCCESS_RATE.wilson_key == "success_rate_wilson"


def test_one_definition_gives_a_cells_values_and_its_summary_rows(tmp_path):
    """Cell (per-trial arrays) and summarise (sums of records) read the same registry entries."""
    from synthetic_run import make_run

    import benchbin
    from benchbin.report.bootstrap import point_values
    from benchbin.report.cells import build_cells
    from benchbin.report.metric_registry import REGISTRY

    run = benchbin.load_run(
        make_run(tmp_path / "r", {"a": 0.5, "b": 0.7}, q={"b": "constant"}, conditions=(("heap5", 5, 3),))
    )
    rows = {r["policy"]: r for r in summarise(run.records)}
    cells = build_cells(run, "r", lambda p: p)
    for (_, pol), c in cells.items():
        pv = point_values(c)
        for m in REGISTRY:
            want = rows[pol][m.name]
            assert pv[m.name] is None if want is None else pv[m.name] == pytest.approx(want, rel=1e-12, abs=0)
            if m.undefined_key:
                assert (rows[pol][m.undefined_key] is None) == (pv[m.name] is not None)
    assert rows["b"]["ap"] is None and "constant" in rows["b"]["ap_reason"]
