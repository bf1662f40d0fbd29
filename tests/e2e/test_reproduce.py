"""``benchbin reproduce``: the smoke chain end to end (every stage's outputs, the chain's own models,
a second invocation that skips every stage), and the command's errors."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from benchbin.reproduce import SCALES, Chain, shipped_stages
from benchbin.reproduce.cache import fingerprint, read_state
from benchbin.shipped import models_dir


def _shipped_models() -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(models_dir().glob("*.json"))}


@pytest.mark.train
def test_the_smoke_chain_makes_every_stage_and_a_second_run_skips_them_all(cli, tmp_path):
    out = tmp_path / "chain"
    shipped_before = _shipped_models()
    code, stdout, err = cli("reproduce", "--scale", "smoke", "--out", out, "--workers", 2, "--no-progress")
    assert code == 0, err
    chain = Chain(out=out, scale=SCALES["smoke"], stages=shipped_stages())
    names = [s.name for s in chain.stages]
    for i, stage in enumerate(chain.stages, 1):
        state = read_state(out, stage.name)
        assert state["status"] == "done", stage.name
        assert f"[{i}/{len(names)}] {stage.name}: starting (not run before)" in err
        assert f"[{i}/{len(names)}] {stage.name}: done in" in err
        for path in stage.outputs(chain):
            assert fingerprint(path) is not None, (stage.name, path)
        assert all(fp for fp in state["outputs"].values())
    assert {
        line.split()[0]: line.split()[1] for line in stdout.splitlines() if line.split()[0] in names
    } == dict.fromkeys(names, "ran")
    # the chain's models are in OUT/models, the shipped ones untouched
    cards = sorted(p.name for p in (out / "models").glob("*.json"))
    assert cards == [
        "dexnet-2.0.json",
        "dexnet-2.1-eps0.1.json",
        "dexnet-2.1-eps0.5.json",
        "dexnet-2.1-eps0.9.json",
        "dexnet-2.1-supervised.json",
        "rf.json",
        "svm.json",
    ]
    assert _shipped_models() == shipped_before
    # the fine-tunes start from the chain's 2.0 model; the tables plan with the chain's cards
    eps09 = json.loads((out / "train-dexnet21-eps0.9" / "train.json").read_text())
    assert Path(eps09["dataset"]) == out / "dataset-dexnet21-eps0.9"
    table2 = json.loads((out / "table2" / "run" / "run.json").read_text())["protocol"]
    models = {p["label"]: p["params"].get("model") for p in table2["policies"]}
    assert models["Dex-Net 2.1 eps=0.5"] == str(out / "models" / "dexnet-2.1-eps0.5.json")
    assert table2["objects"]["set"] == "household" and table2["objects"]["split"] == "test"
    rows = json.loads((out / "table1" / "classification.json").read_text())["rows"]
    assert [r["label"] for r in rows] == ["SVM", "RF", "GQ-CNN supervised", "GQ-CNN transfer"]
    qs = json.loads((out / "table2-qs" / "run" / "run.json").read_text())["protocol"]
    assert qs["backend"]["execution"] == "quasi_static" and qs["seed"] == table2["seed"]
    assert "Supervisor" in (out / "table2-supervisor" / "report" / "report.md").read_text()
    for table in ("table2", "table2-qs", "table2-mu0.5", "table2-uncalibrated", "table2-random_urdfs", "table3"):
        report = (out / table / "report" / "report.md").read_text()
        assert "Force Closure" in report and "Dex-Net 2.1 eps=0.9" in report, table
    # the claims' verdicts (smoke's few trials decide nothing, but every claim gets one)
    claims = json.loads((out / "claims" / "claims.json").read_text())["claims"]
    assert [c["claim"] for c in claims] == ["C1", "C2", "C3", "C4", "C5", "C6"]
    assert all(c["verdict"] in ("reproduced", "refuted", "unresolved") for c in claims)
    assert "## C6" in (out / "claims" / "CLAIMS.md").read_text()
    c5 = next(c for c in claims if c["claim"] == "C5")  # its ranking part reads table2-qs, per condition
    assert [t["name"] for t in c5["tests"] if "Kendall" in t["name"]] == [
        "heap5: per policy: Kendall tau_b, quasi-static against dynamic",
        "heap10: per policy: Kendall tau_b, quasi-static against dynamic",
    ]

    keys = {n: read_state(out, n)["key"] for n in names}
    code, stdout, err = cli("reproduce", "--scale", "smoke", "--out", out, "--workers", 2, "--no-progress")
    assert code == 0, err
    assert err.count("cached (key") == len(names) and "starting" not in err
    assert {
        line.split()[0]: line.split()[1] for line in stdout.splitlines() if line.split()[0] in names
    } == dict.fromkeys(names, "cached")
    assert {n: read_state(out, n)["key"] for n in names} == keys


def test_only_a_stage_whose_input_is_missing_names_it(cli, tmp_path):
    code, _, err = cli("reproduce", "--out", tmp_path / "c", "--only", "train-dexnet20")
    assert code == 2
    assert "stage 'train-dexnet20' needs the outputs of stage 'dataset-dexnet20'" in err
    assert not (tmp_path / "c" / "train-dexnet20").exists()


def test_an_unknown_stage_is_refused(cli, tmp_path):
    code, _, err = cli("reproduce", "--out", tmp_path / "c", "--only", "table4")
    assert code == 2 and "unknown stage 'table4'" in err and "table3" in err


def test_an_unknown_scale_is_refused(cli, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:  # argparse's own usage error
        cli("reproduce", "--out", tmp_path / "c", "--scale", "huge")
    assert e.value.code == 2 and "invalid choice: 'huge'" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_a_folder_of_another_scale_is_refused(cli, tmp_path):
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "chain.json").write_text(json.dumps({"format": 1, "scale": "paper", "stages": []}))
    code, _, err = cli("reproduce", "--out", tmp_path / "c", "--scale", "smoke")
    assert code == 2 and "holds the 'paper' chain, not 'smoke'" in err


def test_a_dry_run_of_the_paper_scale_estimates_every_stage_and_makes_nothing(cli, tmp_path):
    code, out, err = cli("reproduce", "--scale", "paper", "--out", tmp_path / "p", "--dry-run")
    assert code == 0, err
    assert not (tmp_path / "p").exists()
    assert "[1/20] dataset-dexnet20: would run (not run before); datapoints: 6,700,000" in err
    lines = [line for line in out.splitlines() if "would run" in line]
    assert len(lines) == 20 and all("no estimate" not in line for line in lines)
    assert out.splitlines()[-1].startswith("chain: ~")
