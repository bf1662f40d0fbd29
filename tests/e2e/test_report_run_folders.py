"""What ``benchbin report`` makes of the run folders it reads: incomplete runs, runs of other versions
or without fields, damaged attempt records, the machine a run ran on (synthetic run folders written
through the real result store, tests/synthetic_run.py)."""

import json

import pytest

from report_cli import report_json
from synthetic_run import make_run


def test_incomplete_run_reports_what_is_there_and_what_is_missing(cli, tmp_path):
    run = make_run(tmp_path / "r", {"a": 0.5, "b": 0.6}, conditions=(("heap5", 5, 4),), skip={"heap5/2/b", "heap5/3/b"})
    code, out, err = cli("report", run, "--out", tmp_path / "rep", "--bootstrap", 200)
    assert code == 0, err
    assert "2 of 8 trials missing (heap5/2/b, heap5/3/b)" in err and "--resume" in err
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "> incomplete run synthetic: 2 of 8 trials missing" in md
    payload = report_json(cli, run)
    assert {r["policy"]: r["trials"] for r in payload["rows"]} == {"a": 4, "b": 2}
    assert payload["comparisons"][0]["n_pairs"] == 2  # only the heaps both met
    (run / "attempts.jsonl").unlink()
    payload = report_json(cli, run)
    assert "attempts.jsonl is missing" in payload["runs"][0]["problems"]
    (run / "run.json").unlink()
    code, out, err = cli("report", run, "--json")
    assert code == 2 and "no run.json" in err and str(run) in err


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda m: m["protocol"].update(benchbin=99), ["run.json", "protocol.benchbin", "(got 99)"]),
        (lambda m: m.update(format=7), ["run.json", "format", "(got 7)"]),
        (lambda m: m["protocol"]["timing"].pop("robot_cycle_s"), ["run.json", "protocol.timing.robot_cycle_s"]),
    ],
)
def test_runs_of_other_versions_or_without_fields_are_named(cli, tmp_path, edit, words):
    run = make_run(tmp_path / "r", {"a": 0.5}, conditions=(("heap5", 5, 2),))
    meta = json.loads((run / "run.json").read_text())
    edit(meta)
    (run / "run.json").write_text(json.dumps(meta))
    code, out, err = cli("report", run, "--json")
    assert code == 2 and all(w in err for w in words), err


def test_bad_attempt_records_name_file_field_and_value(cli, tmp_path):
    run = make_run(tmp_path / "r", {"a": 0.5}, conditions=(("heap5", 5, 2),))
    lines = (run / "attempts.jsonl").read_text().splitlines()
    rec = json.loads(lines[0])
    rec["info"]["model_verdict"] = "yes"
    (run / "attempts.jsonl").write_text("\n".join([json.dumps(rec), *lines[1:]]) + "\n")
    code, out, err = cli("report", run, "--json")
    assert code == 2 and "attempts.jsonl" in err and "info.model_verdict" in err and "'yes'" in err
    del rec["success"]
    rec["info"] = {}
    (run / "attempts.jsonl").write_text("\n".join([json.dumps(rec), *lines[1:]]) + "\n")
    code, out, err = cli("report", run, "--json")
    assert code == 2 and "attempts.jsonl" in err and "'success'" in err


def test_report_names_the_machine_a_run_ran_on(cli, tmp_path):
    run = make_run(tmp_path / "r", {"a": 0.5, "b": 0.6}, conditions=(("heap5", 5, 4),))
    meta = json.loads((run / "run.json").read_text())
    assert "machine" not in meta  # a run from before run.json recorded it reports without the line
    code, out, err = cli("report", run, "--out", tmp_path / "rep0", "--bootstrap", 100)
    assert code == 0, err
    assert "- machine:" not in (tmp_path / "rep0" / "report.md").read_text()
    meta["machine"] = {"cpu": "AMD EPYC 9B14", "arch": "x86_64", "cores": 2, "isa": ["avx2", "fma"]}
    (run / "run.json").write_text(json.dumps(meta))
    code, out, err = cli("report", run, "--out", tmp_path / "rep", "--bootstrap", 100)
    assert code == 0, err
    assert "- machine: AMD EPYC 9B14 (x86_64, 2 cores; avx2, fma)" in (tmp_path / "rep" / "report.md").read_text()
    # and what a GQ-CNN policy's network ran in, where run.json says (dtype auto's choice and why)
    meta["plugins"] = {
        "a": {
            "policy": "dexnet-2.1",
            "inference": {"dtype": "int8", "compile": True, "reason": "auto: no native bf16"},
        },
        "b": {"policy": "random"},
    }
    (run / "run.json").write_text(json.dumps(meta))
    code, out, err = cli("report", run, "--out", tmp_path / "rep2", "--bootstrap", 100)
    assert code == 0, err
    assert "- inference: a int8 + compile (auto: no native bf16)\n" in (tmp_path / "rep2" / "report.md").read_text()
