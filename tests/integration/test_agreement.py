"""`benchbin agreement`: the model's verdicts against dynamic outcomes, precision, recall, reasons."""

import json

import pandas as pd
import pytest

from benchbin.report.agreement import agreement_rows, friction_bin
from benchbin.report.stats import wilson

from synthetic_run import make_run


def _attempts(rows):
    """rows: (policy, trial_uid, success, verdict, reason, info)"""
    return pd.DataFrame(
        [
            {
                "run": "r",
                "policy": p,
                "condition": "heap5",
                "trial_uid": u,
                "success": s,
                "model_verdict": v,
                "reason": reason,
                "info": info,
            }
            for p, u, s, v, reason, info in rows
        ]
    )


def _qs(reason, hits=None):
    out = {"success": reason == "success", "reason": reason, "robust_epsilon": None}
    if hits is not None:
        out["collides_with"] = hits
    return {"quasi_static": out}


ROWS = [
    ("a", "t1", True, True, "success", _qs("success")),
    ("a", "t1", True, True, "success", _qs("success")),
    ("a", "t1", True, True, "success", _qs("success")),
    ("a", "t2", False, True, "slipped", {**_qs("success"), "gap_m": 0.0}),
    ("a", "t2", True, False, "success", _qs("collision", ["table"])),
    ("a", "t2", True, False, "success", _qs("collision", ["box_3", "table"])),
    ("a", "t2", True, False, "success", _qs("epsilon_below_threshold")),
    ("a", "t2", False, False, "slipped", {**_qs("epsilon_below_threshold"), "gap_m": 0.02}),
    ("a", "t2", False, None, "no_grasp", {}),  # not judged: left out
    ("b", "t1", False, False, "missed", _qs("missed")),
]


def test_confusion_precision_recall_and_reasons():
    rows = agreement_rows(_attempts(ROWS), lambda run, p: p)
    a, b = rows
    assert a["policy"] == "a" and a["n"] == 8
    assert (a["success_accept"], a["success_reject"], a["failure_accept"], a["failure_reject"]) == (3, 3, 1, 1)
    assert a["agreement"] == pytest.approx(4 / 8)
    assert a["precision"] == pytest.approx(3 / 4) and a["precision_wilson"] == wilson(3, 4)
    assert a["recall"] == pytest.approx(3 / 6) and a["recall_wilson"] == wilson(3, 6)
    assert a["lifted_but_rejected"] == {
        "collision (table)": 1,
        "collision (object, table)": 1,
        "epsilon_below_threshold": 1,
    }
    assert a["accepted_but_failed"] == {"slipped (jaws closed fully)": 1}
    # b: the model accepts nothing and nothing lifts: precision and recall are undefined, not 0
    assert b["n"] == 1 and b["agreement"] == 1.0 and b["precision"] is None and b["recall"] is None


def test_by_friction_uses_each_trials_friction():
    trials = pd.DataFrame(
        [
            {"run": "r", "trial_uid": "t1", "info": {"friction": 0.8}},
            {"run": "r", "trial_uid": "t2", "info": {"friction": 0.1}},
        ]
    )
    rows = agreement_rows(_attempts(ROWS), lambda run, p: p, by="friction", trials=trials)
    assert [(r["policy"], r["friction"], r["n"]) for r in rows] == [
        ("a", "[0, 0.2)", 5),
        ("a", "[0.7, 1]", 3),
        ("b", "[0.7, 1]", 1),
    ]
    assert friction_bin(0.35) == "[0.35, 0.5)" and friction_bin(1.0) == "[0.7, 1]" and friction_bin(None) == "unknown"
    with pytest.raises(ValueError, match="trials"):
        agreement_rows(_attempts(ROWS), lambda run, p: p, by="friction")


def test_cli_agreement_matches_the_records(cli, tmp_path):
    run = make_run(tmp_path / "run", {"a": 0.6, "b": 0.4}, verdict=True)
    code, out, err = cli("agreement", run, "--json")
    assert code == 0, err
    rows = json.loads(out)["rows"]
    att = [json.loads(line) for line in (run / "attempts.jsonl").read_text().splitlines()]
    for r in rows:
        mine = [
            x
            for x in att
            if x["policy"] == r["policy"] and x["reason"] != "no_grasp" and x["info"].get("model_verdict") is not None
        ]
        assert r["n"] == len(mine)
        assert r["success_accept"] == sum(x["success"] and x["info"]["model_verdict"] for x in mine)
        assert r["failure_reject"] == sum(not x["success"] and not x["info"]["model_verdict"] for x in mine)
    code, out, _ = cli("agreement", run)
    assert code == 0 and "Precision %" in out and "| a |" in out
    code, out, err = cli("agreement", tmp_path / "nothing-here")
    assert code == 2 and "nothing-here" in err


def test_condition_rows_follow_the_protocol_order():
    rows = [(p, u, s, v, r, {**i}) for p, u, s, v, r, i in ROWS]
    df = _attempts(rows)
    df.loc[df.index[:3], "condition"] = "heap10"
    out = agreement_rows(df, lambda run, p: p, by="condition", conditions=["heap5", "heap10"])
    assert [(r["policy"], r["condition"]) for r in out] == [("a", "heap5"), ("b", "heap5"), ("a", "heap10")]
