"""benchbin reproduce's loop (benchbin/reproduce/run.py) on a chain of quick test stages that write
files: caching by key, skipping, resuming a killed stage, restarting a changed one and everything
downstream, --only and its missing inputs, the folder's scale, the state files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchbin.errors import InputError
from benchbin.reproduce import Chain, Scale, Stage, reproduce
from benchbin.reproduce.cache import fingerprint, read_state, stage_key, state_path
from benchbin.reproduce.stages import DatasetStage, ProtocolStage, TrainStage, shipped_stages
from benchbin.reproduce.scales import SCALES


class Killed(Exception):
    """What a test stage raises to play a kill mid-stage."""


class FileStage(Stage):
    """A test stage: writes OUT/<name>/out.txt from its inputs' files and its setting; ``kill_after``
    makes it write a part file and raise once; ``runs`` counts its runs (and how: fresh or resumed)."""

    def __init__(self, name, inputs=(), setting="a", resumable=True):
        self.name, self.inputs, self.setting, self.resumable = name, tuple(inputs), setting, resumable
        self.family, self.unit = f"family-{name}", "units"
        self.runs: list[str] = []
        self.kill_once = False
        self.salt = ""  # appended to the output, not part of the key

    def key_material(self, chain):
        return {"setting": self.setting}

    def outputs(self, chain):
        return [self.work(chain) / "out.txt"]

    def units(self, chain):
        return 3.0

    def run(self, chain, resume):
        work = self.work(chain)
        self.runs.append("resumed" if resume else "fresh")
        part = work / "part.txt"
        if not resume:
            assert not work.exists(), "a fresh run starts from an empty folder"
        work.mkdir(parents=True, exist_ok=True)
        if self.kill_once:
            self.kill_once = False
            part.write_text("half")
            raise Killed(self.name)
        if resume:
            assert part.read_text() == "half", "a resumed run finds what the killed one left"
        upstream = [(chain.out / n / "out.txt").read_text() for n in self.inputs]
        (work / "out.txt").write_text("|".join([self.name, self.setting, *upstream]) + self.salt)
        return [f"wrote {work / 'out.txt'}"]


TEST_SCALE = Scale("test", "test stages")


def _chain(tmp_path, stages, scale=TEST_SCALE):
    return Chain(out=tmp_path / "chain", scale=scale, stages=stages)


def _diamond():
    """a -> b, a -> c, (b, c) -> d; e on its own."""
    return [
        FileStage("a"),
        FileStage("b", ["a"]),
        FileStage("c", ["a"]),
        FileStage("d", ["b", "c"]),
        FileStage("e"),
    ]


def _statuses(outcomes):
    return {o.stage: o.status for o in outcomes}


def test_a_second_run_skips_every_stage(tmp_path):
    stages = _diamond()
    chain = _chain(tmp_path, stages)
    lines: list[str] = []
    first = reproduce(chain, say=lines.append)
    assert _statuses(first) == dict.fromkeys("abcde", "ran")
    assert (chain.out / "d" / "out.txt").read_text() == "d|a|b|a|a|a|c|a|a|a"
    assert any("[1/5] a: starting (not run before)" in line for line in lines)
    assert any(line.startswith("[5/5] e: done in") for line in lines)
    lines.clear()
    second = reproduce(_chain(tmp_path, stages), say=lines.append)
    assert _statuses(second) == dict.fromkeys("abcde", "cached")
    assert all(len(s.runs) == 1 for s in stages)
    assert sum("cached" in line and "skipped" in line for line in lines) == 5


def test_the_state_files_say_key_status_times_and_outputs(tmp_path):
    chain = _chain(tmp_path, _diamond())
    reproduce(chain)
    state = read_state(chain.out, "d")
    assert state["status"] == "done" and state["started"] and state["ended"] and state["elapsed_s"] >= 0
    assert state["outputs"] == {"d/out.txt": fingerprint(chain.out / "d" / "out.txt")}
    a, b, c = (read_state(chain.out, n) for n in "abc")
    key, _ = stage_key("d", {"setting": "a"}, {"b": b, "c": c})
    assert state["key"] == key and state["key"] != a["key"]
    assert json.loads((chain.out / "chain.json").read_text())["scale"] == "test"
    assert not list((chain.out / "state").glob(".*.tmp"))  # written atomically: no temporary left


def test_a_changed_stage_runs_again_with_everything_downstream(tmp_path):
    stages = _diamond()
    reproduce(_chain(tmp_path, stages))
    stages[1].setting = "changed"  # b
    lines: list[str] = []
    outcomes = reproduce(_chain(tmp_path, stages), say=lines.append)
    assert _statuses(outcomes) == {"a": "cached", "b": "ran", "c": "cached", "d": "ran", "e": "cached"}
    assert (tmp_path / "chain" / "d" / "out.txt").read_text() == "d|a|b|changed|a|a|c|a|a|a"
    assert any("b: starting (its key changed at setting (was 'a', now 'changed'))" in line for line in lines)
    assert any("d: starting (its key changed at inputs.b" in line for line in lines)


def test_a_changed_output_runs_its_stage_again_and_downstream_when_it_comes_out_different(tmp_path):
    """An output edited by hand fails its fingerprint: its stage runs again. Its consumers run again
    only when the new output differs from the one they were made from (their keys hold its
    fingerprint)."""
    stages = _diamond()
    chain = _chain(tmp_path, stages)
    reproduce(chain)
    (chain.out / "c" / "out.txt").write_text("edited by hand")
    outcomes = reproduce(_chain(tmp_path, stages))
    assert _statuses(outcomes) == {"a": "cached", "b": "cached", "c": "ran", "d": "cached", "e": "cached"}
    assert (chain.out / "c" / "out.txt").read_text() == "c|a|a|a"  # made again, the same bytes
    (chain.out / "c" / "out.txt").write_text("edited by hand")
    stages[2].salt = "x"  # c now makes other bytes under the same key (a nondeterministic stage)
    outcomes = reproduce(_chain(tmp_path, stages))
    assert _statuses(outcomes) == {"a": "cached", "b": "cached", "c": "ran", "d": "ran", "e": "cached"}
    assert (chain.out / "d" / "out.txt").read_text() == "d|a|b|a|a|a|c|a|a|ax"


def test_a_deleted_output_is_made_again(tmp_path):
    stages = _diamond()
    chain = _chain(tmp_path, stages)
    reproduce(chain)
    (chain.out / "e" / "out.txt").unlink()
    outcomes = reproduce(_chain(tmp_path, stages))
    assert _statuses(outcomes)["e"] == "ran" and _statuses(outcomes)["a"] == "cached"


def test_a_killed_stage_resumes_and_the_chain_goes_on(tmp_path):
    stages = _diamond()
    stages[2].kill_once = True  # c
    chain = _chain(tmp_path, stages)
    with pytest.raises(Killed):
        reproduce(chain)
    assert read_state(chain.out, "c")["status"] == "failed"
    assert read_state(chain.out, "d") is None  # it never started
    lines: list[str] = []
    outcomes = reproduce(_chain(tmp_path, stages), say=lines.append)
    assert any(line.startswith("[3/5] c: resuming (its last run failed)") for line in lines)
    assert _statuses(outcomes) == {"a": "cached", "b": "cached", "c": "resumed", "d": "ran", "e": "ran"}
    assert stages[2].runs == ["fresh", "resumed"]
    state = read_state(chain.out, "c")
    assert state["status"] == "done" and state["attempts"] == 2 and state["resumed"] is True


def test_a_stage_killed_without_a_word_resumes_from_its_running_state(tmp_path):
    """A SIGKILL leaves the state at 'running': the next run resumes it under the same key."""
    stages = _diamond()
    chain = _chain(tmp_path, stages)
    reproduce(chain)
    state = json.loads(state_path(chain.out, "d").read_text())
    state.update(status="running", ended=None, outputs={})
    state_path(chain.out, "d").write_text(json.dumps(state))
    (chain.out / "d" / "part.txt").write_text("half")
    outcomes = reproduce(_chain(tmp_path, stages))
    assert _statuses(outcomes)["d"] == "resumed" and stages[3].runs == ["fresh", "resumed"]


def test_a_killed_stage_that_cannot_resume_starts_again_from_an_empty_folder(tmp_path):
    stages = [FileStage("a", resumable=False)]
    stages[0].kill_once = True
    chain = _chain(tmp_path, stages)
    with pytest.raises(Killed):
        reproduce(chain)
    assert (chain.out / "a" / "part.txt").exists()
    lines: list[str] = []
    outcomes = reproduce(_chain(tmp_path, stages), say=lines.append)
    assert _statuses(outcomes) == {"a": "ran"} and stages[0].runs == ["fresh", "fresh"]
    assert not (chain.out / "a" / "part.txt").exists()
    assert any("a: starting (its last run failed; it cannot resume)" in line for line in lines)


def test_a_killed_stage_whose_key_changed_starts_again(tmp_path):
    stages = [FileStage("a")]
    stages[0].kill_once = True
    with pytest.raises(Killed):
        reproduce(_chain(tmp_path, stages))
    stages[0].setting = "b"
    outcomes = reproduce(_chain(tmp_path, stages))
    assert _statuses(outcomes) == {"a": "ran"} and stages[0].runs == ["fresh", "fresh"]


def test_only_runs_the_stages_named(tmp_path):
    stages = _diamond()
    chain = _chain(tmp_path, stages)
    outcomes = reproduce(chain, only=["a", "e"])
    assert _statuses(outcomes) == {"a": "ran", "e": "ran"}
    assert not (chain.out / "b").exists()
    outcomes = reproduce(_chain(tmp_path, stages), only=["c", "b"])
    assert [o.stage for o in outcomes] == ["b", "c"]  # in chain order


def test_only_with_a_missing_input_names_it(tmp_path):
    chain = _chain(tmp_path, _diamond())
    with pytest.raises(InputError, match="stage 'd' needs the outputs of stage 'b'.*--only b"):
        reproduce(chain, only=["d"])
    assert not (chain.out / "d").exists()


def test_an_unknown_stage_is_an_error_naming_the_stages(tmp_path):
    with pytest.raises(InputError, match="unknown stage 'z'; the stages are a, b, c, d, e"):
        reproduce(_chain(tmp_path, _diamond()), only=["z"])


def test_a_folder_of_another_scale_is_refused(tmp_path):
    stages = _diamond()
    reproduce(_chain(tmp_path, stages), only=["a"])
    with pytest.raises(InputError, match="holds the 'test' chain, not 'other'"):
        reproduce(_chain(tmp_path, stages, Scale("other", "")), only=["a"])


def test_a_folder_that_holds_something_else_is_refused(tmp_path):
    (tmp_path / "chain").mkdir()
    (tmp_path / "chain" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="holds no reproduce chain"):
        reproduce(_chain(tmp_path, _diamond()))


def test_a_damaged_state_file_is_an_input_error(tmp_path):
    chain = _chain(tmp_path, _diamond())
    reproduce(chain, only=["a"])
    state_path(chain.out, "a").write_text("{not json")
    with pytest.raises(InputError, match="not a readable state file"):
        reproduce(_chain(tmp_path, _diamond()))


def test_a_dry_run_runs_nothing_and_says_what_would_run(tmp_path):
    stages = _diamond()
    reproduce(_chain(tmp_path, stages), only=["a", "b"])
    stages[0].setting = "new"
    lines: list[str] = []
    outcomes = reproduce(_chain(tmp_path, stages), dry_run=True, say=lines.append)
    assert _statuses(outcomes) == dict.fromkeys("abcde", "would run")
    assert all(len(s.runs) == (1 if s.name in "ab" else 0) for s in stages)
    stages[0].setting = "a"
    outcomes = reproduce(_chain(tmp_path, stages), dry_run=True, say=lines.append)
    assert _statuses(outcomes) == {
        "a": "would skip",
        "b": "would skip",
        "c": "would run",
        "d": "would run",
        "e": "would run",
    }


def test_estimates_use_the_rate_this_chain_measured(tmp_path):
    """Once a stage of a family has finished, a later stage of the family is estimated from its
    measured seconds per unit; before, from the reference rates (none for the test families)."""
    stages = [FileStage("a"), FileStage("b")]
    stages[1].family = stages[0].family
    lines: list[str] = []
    reproduce(_chain(tmp_path, stages), say=lines.append)
    first = next(line for line in lines if line.startswith("[1/2] a: starting"))
    second = next(line for line in lines if line.startswith("[2/2] b: starting"))
    assert "no estimate (no rate for family-a yet)" in first
    assert "measured here:" in second and "s per unit" in second


def test_a_stage_that_ends_without_its_outputs_fails(tmp_path):
    class Forgetful(FileStage):
        def run(self, chain, resume):
            self.work(chain).mkdir(parents=True, exist_ok=True)
            return []

    chain = _chain(tmp_path, [Forgetful("a")])
    with pytest.raises(Exception, match="ended without its outputs: a/out.txt"):
        reproduce(chain)
    assert read_state(chain.out, "a")["status"] == "failed"


# --- the shipped chain's definition (no stage runs) ------------------------------------------


@pytest.mark.parametrize("scale", sorted(SCALES))
def test_every_shipped_stage_loads_with_its_scale_and_writes_into_the_chain(tmp_path, scale):
    """Every stage's protocol validates with the chain's and the scale's overrides; training
    stages write their cards into OUT/models and read the chain's own data and models."""
    chain = Chain(out=tmp_path / "out", scale=SCALES[scale], stages=shipped_stages())
    models = chain.out / "models"
    names = [s.name for s in chain.stages]
    assert len(names) == len(set(names)) == 20
    assert names[-1] == "claims" and set(chain.stage("claims").inputs) == {"table1", "table2", "table2-qs", "table3"}
    protocol_stages = [s for s in chain.stages if isinstance(s, ProtocolStage)]
    assert len(protocol_stages) == 19
    # table2-qs is table2 (its seed, so its heaps; its objects, policies and trials) under the quasi-static judge
    t2, qs = chain.stage("table2").load(chain), chain.stage("table2-qs").load(chain)
    assert (t2.backend.execution, qs.backend.execution) == ("dynamic", "quasi_static")
    assert qs.seed == t2.seed and qs.objects == t2.objects and qs.conditions == t2.conditions
    assert qs.policy_entries() == t2.policy_entries()
    # and its other variants: friction fixed at the prior's mean, uncalibrated depth, the supervisor alone
    mu, uncal, sup = (chain.stage(f"table2-{v}").load(chain) for v in ("mu0.5", "uncalibrated", "supervisor"))
    assert mu.sim.friction.variance == 0 and mu.sim.friction.mean == 0.5 and t2.sim.friction.variance > 0
    assert (t2.noise.table_calibration, uncal.noise.table_calibration) == (True, False)
    for variant in (mu, uncal, sup):
        assert variant.seed == t2.seed and variant.objects == t2.objects and variant.conditions == t2.conditions
    assert mu.policy_entries() == uncal.policy_entries() == t2.policy_entries()
    assert [e.name for e in sup.policy_entries()] == ["supervisor"] and sup.report.reference == "Supervisor"
    for stage in protocol_stages:
        protocol = stage.load(chain)
        assert all(d in names[: names.index(stage.name)] for d in stage.inputs), stage.name
        if isinstance(stage, TrainStage):
            t = protocol.train
            assert Path(t.out_dir) == models and Path(t.dataset.path) == chain.out / stage.dataset
            assert t.dataset.protocol is None
            assert t.init is None or Path(t.init) == models / "dexnet-2.0.json"
            assert stage.card(chain).parent == models
        if isinstance(stage, DatasetStage):
            assert protocol.objects.set == "random_urdfs" and protocol.objects.split == "train"
    by = {s.name: s.load(chain) for s in protocol_stages}
    assert by["table2"].objects.set == "household" and by["table2"].objects.split == "test"
    assert by["table2-random_urdfs"].objects.set == "random_urdfs"
    assert by["table3"].objects.set == "typical"
    for table in ("table2", "table2-random_urdfs", "table3"):
        for entry in by[table].policy_entries():
            assert entry.name in ("force-closure", "gqcnn"), (table, entry.name)
            if entry.name == "gqcnn":
                assert Path(entry.params["model"]).parent == models
    assert by["train-dexnet21-eps0.9"].train.init is not None
    assert by["train-dexnet21-supervised"].train.init is None  # from scratch
    assert by["train-dexnet21-eps0.9"].train.config["frozen_conv"] is True
    assert [Path(c.model).name for c in by["table1"].classification.classifiers] == [
        "dexnet-2.0.json",
        "dexnet-2.0.json",
        "dexnet-2.1-supervised.json",
        "dexnet-2.1-eps0.9.json",
    ]


def test_the_scales_differ_where_they_say():
    chains = {s: Chain(out=Path("/nonexistent/out"), scale=SCALES[s], stages=shipped_stages()) for s in SCALES}
    d21 = {s: c.stage("dataset-dexnet21-eps0.9").load(c).dataset for s, c in chains.items()}
    assert (d21["smoke"].rollouts, d21["reduced"].rollouts, d21["paper"].rollouts) == (16, 4000, 10000)
    assert d21["reduced"].image_grasps == 5 and d21["paper"].image_grasps is None
    d20 = {s: c.stage("dataset-dexnet20").load(c).dataset for s, c in chains.items()}
    assert {s: d.max_datapoints for s, d in d20.items()} == {"smoke": 400, "reduced": None, "paper": 6700000}
    assert {s: d.cameras_per_pose for s, d in d20.items()} == {"smoke": 3, "reduced": 5, "paper": 50}
    epochs = {s: c.stage("train-dexnet20").load(c).train.config["epochs"] for s, c in chains.items()}
    assert epochs == {"smoke": 1, "reduced": 10, "paper": 5}
    assert chains["smoke"].stage("dataset-dexnet20").load(chains["smoke"]).objects.names


def test_an_unknown_scale_is_an_error():
    from benchbin.reproduce import scale_named

    with pytest.raises(InputError, match="unknown scale 'huge'; the scales are smoke, reduced, paper"):
        scale_named("huge")
