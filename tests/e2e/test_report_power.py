"""``benchbin power`` and the report's under-powered flags on synthetic run folders written through the
real result store (tests/synthetic_run.py)."""

import json
import re

from benchbin.report.power import assumed_sd, trials_needed
from conftest import write
from report_cli import report_json
from synthetic_run import make_run


def test_under_powered_comparisons_are_flagged(cli, tmp_path):
    run = make_run(tmp_path / "r", {"a": 0.5, "b": 0.52}, conditions=(("heap5", 5, 10),))
    comps = report_json(cli, run)["comparisons"]
    (succ,) = [c for c in comps if c["metric"] == "success_rate"]
    assert succ["holm_family"] == sum(c["p_value"] is not None for c in comps)
    assert abs(succ["difference"]) < succ["detectable_difference"]
    code, out, err = cli("report", run, "--out", tmp_path / "rep", "--bootstrap", 100)
    md = (tmp_path / "rep" / "report.md").read_text()
    assert (
        f"under-powered: heap5, b vs a: 10 paired trials detect a success-rate difference of "
        f"{100 * succ['detectable_difference']:.1f} points" in md
    )
    assert f"would need {succ['trials_needed']} paired trials" in md


def test_comparisons_that_cannot_reach_alpha_are_flagged_whatever_their_difference(cli, tmp_path):
    run = make_run(tmp_path / "r", {"a": 0.2, "b": 0.9}, conditions=(("heap5", 5, 4),))
    comps = report_json(cli, run)["comparisons"]
    (succ,) = [c for c in comps if c["metric"] == "success_rate"]
    assert succ["min_p"] >= 0.125 and succ["detectable_difference"] is None
    code, out, err = cli("report", run, "--out", tmp_path / "rep", "--bootstrap", 100)
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "cannot reach p <= 0.05: heap5, b vs a, success rate: with 4 pairs the smallest p is 0.125" in md
    assert "under-powered: heap5, b vs a" not in md  # no power is promised


def test_power_without_and_with_a_pilot(cli, tmp_path):
    proto = write(
        tmp_path / "p.yaml",
        "benchbin: 2\nname: pw\nseed: 3\nobjects: {set: primitives}\n"
        "conditions: [{name: heap5, heap: {count: 5}, trials: 20}]\nstop: {max_attempts: 20}\n"
        "policies: [a, b]\n",
    )
    code, out, err = cli("power", proto, "--delta", 0.05, "--json")
    assert code == 0, err
    plan = json.loads(out)
    (row,) = plan["rows"]
    assert row["source"] == "assumption" and "no pilot" in plan["assumption"] and row["attempts_per_trial"] == 10
    assert plan["family"] == 4 and plan["min_pairs"] == 8  # Holm over 1 condition x 1 policy x 4 metrics
    assert row["trials_needed"] == trials_needed(assumed_sd(0.5, 10), 0.05, family=4) and row["protocol_trials"] == 20
    assert row["flags"] == []
    pilot = make_run(tmp_path / "pilot", {"a": 0.4, "b": 0.6}, conditions=(("heap5", 5, 6),), max_attempts=20)
    code, out, err = cli("power", proto, "--delta", 0.1, "--pilot", pilot)
    assert code == 0, err
    assert "from the pilot run" in out and re.search(r"heap5: b vs a: \d+ trials \(sd per pair", out)
    code, out, err = cli("power", proto, "--delta", 0.1, "--pilot", pilot, "--json")
    (row,) = json.loads(out)["rows"]
    assert row["source"] == "pilot" and row["pilot_pairs"] == 6
    code, out, err = cli("power", proto, "--delta", 0)
    assert code == 2 and "--delta" in err and "(got 0.0)" in err
    few = write(tmp_path / "few.yaml", (tmp_path / "p.yaml").read_text().replace("trials: 20", "trials: 4"))
    code, out, err = cli("power", few, "--delta", 0.3)
    assert code == 0, err
    assert "cannot reach p <= 0.05 with 4 pairs: the smallest p is 0.125" in out and "too few" in out
    other = make_run(tmp_path / "other", {"a": 0.4, "b": 0.6}, conditions=(("heap9", 9, 2),))
    code, out, err = cli("power", proto, "--delta", 0.1, "--pilot", other)
    assert code == 2 and "heap5" in err and str(other) in err
