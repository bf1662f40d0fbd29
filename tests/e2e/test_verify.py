"""benchbin verify: a run (or the report of one) re-runs a seeded sample of its trials from the record
and matches it; an attempt whose stored success was flipped is named (trial, attempt, field,
recorded vs now) and the check exits 3; a changed heap manifest or model card, a folder that is no
run, a record without its resolved protocol are typed errors (exit 2); a learned policy off the
run's CPU kind or dtype is judged by its share of matching outcomes against --threshold."""

import json
import shutil

import pytest

from benchbin.run.verify import locate, sample_heaps
from builders import make_protocol, protocol_file

VERIFIED = {
    "name": "verified",
    "seed": 2,
    "backend": {"name": "pybullet", "execution": "quasi_static"},
    "conditions": [{"name": "h3", "heap": {"count": 3}, "trials": 2}],
    "stop": {"consecutive_failures": 2, "max_attempts": 3},
    "policies": ["random", "force-closure"],
}
KEYS = ["h3/0/random", "h3/0/force-closure", "h3/1/random", "h3/1/force-closure"]


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    from benchbin.protocol import load_protocol
    from benchbin.run.runner import run_protocol

    d = tmp_path_factory.mktemp("verified")
    proto = protocol_file(d / "p.yaml", VERIFIED)
    run_protocol(load_protocol(proto), str(proto), d / "run", workers=1, progress=False)
    return proto, d / "run"


@pytest.fixture
def run_dir(base_run, tmp_path):
    """A fresh copy of the module's run folder (heap manifests included)."""
    shutil.copytree(base_run[1], tmp_path / "run")
    return tmp_path / "run"


def _records(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _write(path, records: list[dict]) -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in records))


def _edit_meta(run_dir, edit) -> None:
    meta = json.loads((run_dir / "run.json").read_text())
    edit(meta)
    (run_dir / "run.json").write_text(json.dumps(meta, indent=2))


def _verify(cli, *args):
    code, out, err = cli("verify", *args, "--json")
    return code, (json.loads(out) if out.strip().startswith("{") else None), err


def test_a_run_matches_its_re_run(cli, run_dir):
    code, res, err = _verify(cli, run_dir)
    assert code == 0, err
    assert res["ok"] and res["found"] == f"{run_dir}: a run folder"
    (run,) = res["runs"]
    assert run["heaps"] == ["h3/0", "h3/1"] and run["trials"] == KEYS  # default 2 heaps: all of them
    assert run["cpu"]["same"] is True and run["first_mismatch"] is None
    rows = {r["label"]: r for r in run["policies"]}
    assert set(rows) == {"random", "force-closure"}
    recorded = _records(run_dir / "attempts.jsonl")
    for label, r in rows.items():
        assert r["rule"] == "exact" and r["why"] == "no network" and r["recorded_dtype"] is None
        n = sum(1 for a in recorded if a["policy"] == label)
        assert r["trials"] == 2 and r["attempts_recorded"] == r["attempts_now"] == r["identical"] == n > 0
        assert r["share"] == 1.0 and r["heaps_differing"] == 0
    # the text form says what it found and the verdict
    code, out, err = cli("verify", run_dir, "--trials", "1")
    assert code == 0, err
    assert out.startswith(f"found {run_dir}: a run folder") and "verified: the re-run matches the record" in out
    assert "| random | - | exact: no network | 1 |" in out


def test_a_flipped_success_is_named_with_its_trial_and_attempt(cli, run_dir):
    attempts = _records(run_dir / "attempts.jsonl")
    target = next(a for a in attempts if a["run_key"] == "h3/1/force-closure" and a["attempt"] == 1)
    was = target["success"]
    target["success"] = not was
    _write(run_dir / "attempts.jsonl", attempts)
    code, res, err = _verify(cli, run_dir)
    assert code == 3, err
    (run,) = res["runs"]
    assert not res["ok"] and not run["ok"]
    assert run["first_mismatch"] == {
        "trial": "h3/1/force-closure",
        "attempt": 1,
        "field": "success",
        "recorded": not was,
        "now": was,
        "note": "",
    }
    rows = {r["label"]: r for r in run["policies"]}
    assert rows["random"]["ok"] and not rows["force-closure"]["ok"]
    code, out, err = cli("verify", run_dir)
    assert code == 3
    assert (
        f"first mismatch: trial h3/1/force-closure, attempt 1, success: recorded {json.dumps(not was)}, "
        f"now {json.dumps(was)}" in out
    )
    assert "NOT verified" in out


def test_a_changed_attempt_count_is_named(cli, run_dir):
    """A trial record that counts one attempt less (its last attempt dropped) is an n_attempts mismatch."""
    trials = _records(run_dir / "trials.jsonl")
    t = next(t for t in trials if t["run_key"] == "h3/0/random")
    t["n_attempts"] -= 1
    _write(run_dir / "trials.jsonl", trials)
    attempts = [
        a
        for a in _records(run_dir / "attempts.jsonl")
        if not (a["run_key"] == t["run_key"] and a["attempt"] == t["n_attempts"])
    ]
    _write(run_dir / "attempts.jsonl", attempts)
    code, res, err = _verify(cli, run_dir)
    assert code == 3, err
    first = res["runs"][0]["first_mismatch"]
    assert (first["trial"], first["attempt"], first["field"]) == ("h3/0/random", None, "n_attempts")
    assert first["now"] == first["recorded"] + 1


def test_a_heap_that_draws_other_objects_is_named_without_re_running_it(cli, run_dir):
    """The objects a sampled heap draws from its seed are checked before anything runs: a record
    whose heap holds other objects (an object set changed since) is a mismatch, its trials not re-run."""
    trials = _records(run_dir / "trials.jsonl")
    for t in trials:
        if t["run_key"].startswith("h3/0/"):
            t["objects"] = ["primitives/some_other_object", *t["objects"][1:]]
    _write(run_dir / "trials.jsonl", trials)
    code, res, err = _verify(cli, run_dir)
    assert code == 3, err
    run = res["runs"][0]
    first = run["first_mismatch"]
    assert (first["trial"], first["attempt"], first["field"]) == ("h3/0/random", None, "objects")
    assert first["recorded"][0] == "primitives/some_other_object" and first["now"][1:] == first["recorded"][1:]
    checks = {c["trial"]: c for c in run["checks"]}
    assert [checks[k]["attempts_now"] > 0 for k in KEYS] == [False, False, True, True]  # only h3/1 ran
    assert checks["h3/1/random"]["mismatch"] is None and checks["h3/1/force-closure"]["mismatch"] is None


def test_a_report_folder_leads_to_its_run(cli, run_dir, tmp_path, monkeypatch):
    # the layout of benchbin reproduce: <stage>/run and <stage>/report
    stage = tmp_path / "stage"
    shutil.move(run_dir, stage / "run")
    assert cli("report", stage / "run", "--out", stage / "report")[0] == 0
    monkeypatch.chdir(tmp_path.parent)  # the report's relative paths do not lead there from here
    for given, found in (
        (stage / "report", f"{stage / 'report'}: a report folder of 1 run: {stage / 'run'}"),
        (stage, f"{stage}: a stage folder (run/ and report/); verifying its run {stage / 'run'}"),
    ):
        code, res, err = _verify(cli, given, "--trials", "1", "--seed", "5")
        assert code == 0, err
        assert res["found"] == found and len(res["runs"][0]["trials"]) == 2
    # a report without summary.json, beside its run
    (stage / "report" / "summary.json").unlink()
    assert locate(stage / "report").runs == [stage / "run"]


def test_a_run_of_recorded_heaps_places_the_same_manifests(cli, base_run, tmp_path):
    proto, src = base_run
    shutil.copytree(src / "heaps", tmp_path / "manifests")
    out = tmp_path / "placed"
    code, _, err = cli("run", proto, "--heaps", tmp_path / "manifests", "--out", out, "--workers", "1", "--no-progress")
    assert code == 0, err
    code, res, err = _verify(cli, out, "--trials", "1")
    assert code == 0, err
    manifest = json.loads((out / "run.json").read_text())["heaps"]["manifests"][1]["path"]
    with open(manifest, "a") as f:
        f.write("\n")
    code, _, err = cli("verify", out)
    assert code == 2
    assert f"run.json: heaps.manifests.1.path: the heap manifest {manifest} the run placed changed" in err


def test_missing_folders_and_old_records_are_clear_errors(cli, run_dir, tmp_path, capsys):
    code, _, err = cli("verify", tmp_path / "gone")
    assert code == 2 and f"benchbin: error: {tmp_path / 'gone'}: no such folder" in err
    (tmp_path / "empty").mkdir()
    code, _, err = cli("verify", tmp_path / "empty")
    assert code == 2 and "neither a run folder (no run.json) nor a report folder" in err
    with pytest.raises(SystemExit) as exited:  # argparse's own usage error
        cli("verify", run_dir, "--threshold", "1.5")
    assert exited.value.code == 2 and "expected a number between 0 and 1, got '1.5'" in capsys.readouterr().err
    _edit_meta(run_dir, lambda m: m.update(protocol_resolved=False))
    code, _, err = cli("verify", run_dir)
    assert code == 2 and f"{run_dir / 'run.json'}: protocol_resolved: the record holds the protocol as written" in err


def test_a_run_that_recorded_no_machine_is_of_an_unknown_kind(cli, run_dir):
    """Without ``machine`` the kind is unknown: said so; the policies without a network still match exactly."""
    _edit_meta(run_dir, lambda m: m.pop("machine"))
    code, res, err = _verify(cli, run_dir, "--trials", "1")
    assert code == 0, err
    run = res["runs"][0]
    assert run["cpu"]["recorded"] is None and run["cpu"]["same"] is None
    assert any("recorded no CPU kind" in n for n in run["notes"])
    assert {r["rule"] for r in run["policies"]} == {"exact"}


def test_the_sample_is_seeded():
    protocol = make_protocol(
        conditions=[{"name": "a", "heap": {"count": 3}, "trials": 5}, {"name": "b", "heap": {"count": 3}, "trials": 5}]
    )
    trials = [{"condition": c, "trial": t} for c in ("b", "a") for t in range(5)]
    first = sample_heaps(protocol, trials, 3, seed=0)
    assert first == sample_heaps(protocol, trials, 3, seed=0) and len(set(first)) == 3
    assert first == sorted(first, key=lambda p: ("ab".index(p[0]), p[1]))  # in the protocol's order
    assert any(sample_heaps(protocol, trials, 3, seed=s) != first for s in range(1, 6))
    assert len(sample_heaps(protocol, trials, 50, seed=0)) == 10  # all of them when the run has fewer


# -- a learned policy ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def card(tmp_path_factory):
    """A randomly initialised GQ-CNN saved as a model card (the gqcnn policy registered meanwhile)."""
    import torch

    from benchbin.learn.card import save_model
    from benchbin.learn.gqcnn import GQCNN
    from conftest import registered_policies

    registering = registered_policies({"gqcnn": "benchbin_policies.gqcnn:GQCNNPolicy"})
    next(registering)
    m = GQCNN(torch.Generator().manual_seed(0))
    m.set_normalization(0.68, 0.012, 0.68, 0.011)
    yield save_model(m, tmp_path_factory.mktemp("model"), "random-gqcnn")
    next(registering, None)


def _gqcnn_entry(card) -> dict:
    """A gqcnn policy entry with a small search, in fp32 (so that it runs on any CPU)."""
    return {
        "name": "gqcnn",
        "params": {"model": str(card), "seed_samples": 40, "samples_per_round": 16, "dtype": "fp32"},
    }


def test_a_changed_model_card_is_refused_naming_it(cli, run_dir, card, tmp_path):
    """A record naming a model card with its sha256 (as the runner writes it) is refused once the
    card changed, before anything is re-run."""
    from benchbin import registry
    from benchbin.run.runner import model_card

    shutil.copytree(card.parent, tmp_path / "model")
    mine = tmp_path / "model" / card.name
    entry = _gqcnn_entry(mine)
    config = registry.policies.load("gqcnn").Config.model_validate(entry["params"])

    def add_gqcnn(m):
        m["protocol"]["policies"].append({**entry, "label": None, "params": config.model_dump(mode="json")})
        m["plugins"]["gqcnn"] = {
            "policy": "gqcnn",
            "config": config.model_dump(mode="json"),
            "model": model_card(config),
        }

    _edit_meta(run_dir, add_gqcnn)
    mine.write_bytes(mine.read_bytes() + b"\n")  # still a valid card, but not the run's
    code, _, err = cli("verify", run_dir)
    assert code == 2
    assert f"benchbin: error: {mine.resolve()}: sha256 " in err and "run.json plugins.gqcnn.model.sha256" in err


@pytest.fixture(scope="module")
def gqcnn_run(card, tmp_path_factory):
    """A run of one quasi-static trial (2 attempts at most) of the random GQ-CNN and the random policy."""
    from benchbin.protocol import load_protocol
    from benchbin.run.runner import run_protocol

    d = tmp_path_factory.mktemp("learned")
    proto = protocol_file(
        d / "g.yaml",
        VERIFIED,
        name="learned",
        conditions=[{"name": "h2", "heap": {"count": 2}, "trials": 1}],
        stop={"consecutive_failures": 2, "max_attempts": 2},
        policies=[_gqcnn_entry(card), "random"],
    )
    run_protocol(load_protocol(proto), str(proto), d / "run", workers=1, progress=False)
    return d / "run"


@pytest.mark.slow  # a GQ-CNN run and four re-runs of it: about 30 s on 2 cores
def test_a_learned_policy_is_exact_on_its_machine_and_judged_by_share_elsewhere(
    cli, card, gqcnn_run, tmp_path, monkeypatch
):
    run_dir = tmp_path / "run"
    shutil.copytree(gqcnn_run, run_dir)
    model = json.loads((run_dir / "run.json").read_text())["plugins"]["gqcnn"]["model"]
    assert model["card"] == str(card.resolve()) and len(model["sha256"]) == 64  # the runner records the card
    code, res, err = _verify(cli, run_dir)
    assert code == 0, err
    rows = {r["label"]: r for r in res["runs"][0]["policies"]}
    assert rows["gqcnn"]["rule"] == "exact" and rows["gqcnn"]["why"] == "same CPU kind and dtype (fp32)"
    assert rows["gqcnn"]["recorded_dtype"] == rows["gqcnn"]["dtype_now"] == "fp32"
    n = rows["gqcnn"]["attempts_recorded"]
    assert n > 0 and rows["gqcnn"]["identical"] == n

    # another CPU kind, and one outcome flipped: the share of matching outcomes against --threshold
    _edit_meta(run_dir, lambda m: m["machine"].update(cpu="Some Other CPU"))
    attempts = _records(run_dir / "attempts.jsonl")
    target = next(a for a in attempts if a["policy"] == "gqcnn" and a["attempt"] == 0)
    target["success"] = not target["success"]
    _write(run_dir / "attempts.jsonl", attempts)
    for threshold, expected in ((1.0, 3), ((n - 1) / n, 0)):
        code, res, err = _verify(cli, run_dir, "--threshold", str(threshold))
        assert code == expected, err
        row = {r["label"]: r for r in res["runs"][0]["policies"]}["gqcnn"]
        assert row["rule"] == "share" and row["why"] == "another CPU kind" and row["threshold"] == threshold
        assert row["outcomes_matching"] == n - 1 and row["share"] == pytest.approx((n - 1) / n)
        assert res["runs"][0]["first_mismatch"] is None  # no policy judged exactly differs
    code, out, err = cli("verify", run_dir, "--threshold", "1")
    assert code == 3 and "gqcnn: " in out and "first difference: trial h2/0/gqcnn, attempt 0, success" in out

    # bf16 recorded where this CPU has none: re-run in fp32, said so, judged by share
    def bf16(m):
        m["plugins"]["gqcnn"]["config"]["dtype"] = "bf16"
        m["protocol"]["policies"][0]["params"]["dtype"] = "bf16"

    _edit_meta(run_dir, bf16)
    import benchbin_policies.gqcnn.config as gqcnn_config

    monkeypatch.setattr(gqcnn_config, "_bf16_supported", lambda: False)
    code, res, err = _verify(cli, run_dir, "--threshold", "0")
    assert code == 0, err
    row = {r["label"]: r for r in res["runs"][0]["policies"]}["gqcnn"]
    assert (row["recorded_dtype"], row["dtype_now"], row["why"]) == ("bf16", "fp32", "dtype bf16 recorded, fp32 now")
    assert any("no native bf16, so fp32 here" in note for note in res["runs"][0]["notes"])
