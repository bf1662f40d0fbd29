"""Protocol versions: one set of defaults per version, the resolved protocol that run hashes cover,
and --resume naming the first key that differs."""

import json

import numpy as np
import pytest
import yaml

from benchbin.dataset.reader import Dataset
from benchbin.dotted import first_difference, flatten
from benchbin.errors import DatasetError, ProtocolError, ResultsError
from benchbin.protocol import load_protocol, validate_protocol
from benchbin.protocol.defaults import overlay
from benchbin.protocol.resolve import protocol_hash, resolve
from benchbin.versions import CURRENT_PROTOCOL, PROTOCOL_VERSIONS
from builders import DATA, NO_TRIALS, REPO_ROOT, merged, protocol_dict, protocol_file

ROOT = REPO_ROOT
PROTOCOLS = ROOT / "protocols"
SNAPSHOT = DATA / f"protocol-v{CURRENT_PROTOCOL}-defaults.json"

# The pins the shipped models' protocols carried before version 1 had its overlay (git 5ecebfb).
PINS = {
    "gripper": {"finger_tip_beyond_m": 0.005},
    "quality": {"uncertainty": {"friction_sigma": 0.1, "friction_draw": "truncate"}},
    "stop": {"failures_on": "any"},
}
TABLE_PIN = {"static_maximal_coordinates": False}  # the two heap datasets pinned it too
# protocols/dataset-dexnet21.yaml as version 1 shipped it (before the household objects and version 4)
V1_DATASET = {
    "benchbin": 1,
    "name": "dataset-dexnet21",
    "seed": 21,
    "backend": {"name": "pybullet", "execution": "quasi_static"},
    "objects": {"set": "random_urdfs", "split": "train"},
    "stop": {"consecutive_failures": 5, "max_attempts": 50},
    "dataset": {"kind": "dexnet-2.1", "eps": 0.9, "rollouts": 10000, "heap_poisson": 5, "shard_size": 10000},
}


def _minimal(version, **extra):
    """The builder's protocol (unvalidated) of that version, named ``v``, of heaps of two objects."""
    return protocol_dict(benchbin=version, name="v", count=2, **extra)


def test_versions_known_and_current():
    assert PROTOCOL_VERSIONS == (1, 2, 3, 4, 5) and CURRENT_PROTOCOL == 5
    assert overlay(5) == {} and overlay(2) == {"sim": {"bin_floor_workspace": None}}
    assert set(overlay(4)) == {"policy_params"}
    assert set(overlay(3)) == {"train_config", "baseline_config", "policy_params"}
    with pytest.raises(KeyError):
        overlay(6)


def test_version_1_reads_with_the_defaults_before_24_december_2026():
    v1 = validate_protocol(_minimal(1))
    v2 = validate_protocol(_minimal(2))
    assert (v1.gripper.finger_tip_beyond_m, v2.gripper.finger_tip_beyond_m) == (0.005, 0.01)
    assert (v1.quality.uncertainty.friction_sigma, v1.quality.uncertainty.friction_draw) == (0.1, "truncate")
    assert v2.quality.uncertainty.friction_sigma == pytest.approx(np.sqrt(0.1))
    assert v2.quality.uncertainty.friction_draw == "clip"
    assert (v1.stop.failures_on, v2.stop.failures_on) == ("any", "same_object")
    r1, r2 = resolve(v1)["backend"]["params"], resolve(v2)["backend"]["params"]
    assert (r1["static_maximal_coordinates"], r2["static_maximal_coordinates"]) == (False, True)
    assert (r1["close_stop"], r2["close_stop"]) == ("joint_velocity", "gap")
    # what the protocol sets wins over its version's defaults, nested keys one by one
    mine = validate_protocol(
        _minimal(
            1,
            quality={"uncertainty": {"friction_draw": "clip"}},
            backend={"name": "pybullet", "params": {"close_stop": "gap"}},
        )
    )
    assert (mine.quality.uncertainty.friction_draw, mine.quality.uncertainty.friction_sigma) == ("clip", 0.1)
    assert resolve(mine)["backend"]["params"]["close_stop"] == "gap"
    assert resolve(mine)["backend"]["params"]["static_maximal_coordinates"] is False
    # the backend params of the overlay go to the backend the protocol names
    sapien = resolve(validate_protocol(_minimal(1, backend={"name": "sapien"})))["backend"]["params"]
    assert sapien["close_stop"] == "joint_velocity" and "static_maximal_coordinates" not in sapien


def test_an_unknown_version_is_refused_naming_the_field():
    with pytest.raises(ProtocolError, match=r"benchbin: Input should be 1, 2, 3, 4 or 5 \(got 6\)"):
        validate_protocol(_minimal(6))


def test_no_shipped_protocol_pins_an_older_version():
    """Every shipped protocol is read with today's defaults (the models' dataset and training
    protocols moved from version 1 to 4 for the reproduction's era of models)."""
    for path in sorted(PROTOCOLS.glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        if "benchbin" in data:
            assert data["benchbin"] == CURRENT_PROTOCOL, path.name


@pytest.mark.slow  # a few seconds: CI runs it with the slow set
def test_a_version_1_dataset_protocol_is_its_old_pins(tmp_path):
    """The quasi-static Dex-Net 2.1 dataset of a version-1 protocol equals the one of today's
    defaults with the pins version 1 stands for (close_stop, where they differ, is a setting of
    dynamic execution)."""
    from benchbin.dataset.generate import generate_dataset

    small = {
        "objects": {"set": "primitives"},
        "stop": {"consecutive_failures": 3, "max_attempts": 6},
        "dataset": {"rollouts": 2, "heap_poisson": 3, "shard_size": 4, "eps": 0.5},
    }
    v1 = merged(V1_DATASET, small)
    pinned = merged(merged(V1_DATASET, {**PINS, "benchbin": CURRENT_PROTOCOL, "backend": {"params": TABLE_PIN}}), small)
    out = []
    for tag, data in (("v1", v1), ("pinned", pinned)):
        path = tmp_path / f"{tag}.yaml"
        path.write_text(yaml.safe_dump(data))
        protocol = load_protocol(path)
        out.append(Dataset.open(generate_dataset(protocol, str(path), tmp_path / tag, progress=False)))
    one, two = out
    assert len(one) == len(two) > 0
    a1, a2 = one.arrays(np.arange(len(one))), two.arrays(np.arange(len(two)))
    for k in a1:
        assert np.array_equal(a1[k], a2[k]), k
    cols = ["object", "image_id", "rollout", "step", "random_action", "label"]
    assert one.index[cols].equals(two.index[cols])


def test_version_3_trains_and_plans_as_before_version_4():
    """Version 4 changed training (depth noise once, fc5's bias zero, the best epoch kept), the
    baselines (a parameter sweep) and the CEM's endpoint features; version 3 reads as before, and a
    setting the protocol writes wins over its version's."""
    from benchbin.learn.train_config import config_from_dict

    def train_protocol(version, **config):
        data = {"benchbin": version, "name": "t", "seed": 1, "train": {"model_name": "m", "dataset": {"path": "d"}}}
        if config:
            data["train"]["config"] = config
        return validate_protocol(data)

    old, new = train_protocol(3).train.config, train_protocol(4).train.config
    assert old == {"depth_noise": "always", "fc5_bias": "truncated_normal", "keep_best": None} and new == {}
    c3, c4 = config_from_dict(old), config_from_dict(new)
    assert (c3.depth_noise, c3.fc5_bias, c3.keep_best) == ("always", "truncated_normal", None)
    assert (c4.depth_noise, c4.fc5_bias, c4.keep_best) == ("if_clean", "zero", "val_ap")
    assert train_protocol(3, keep_best="val_loss").train.config["keep_best"] == "val_loss"
    fit = validate_protocol(
        {
            "benchbin": 3,
            "name": "t",
            "seed": 1,
            "train": {"model_name": "m", "dataset": {"path": "d"}, "kind": "svm", "init": "c.json"},
        }
    )
    assert fit.train.baseline == {"tune": False} and fit.train.config == {}
    trials = resolve(
        validate_protocol(_minimal(3, policies=["dexnet-2.0", {"name": "dexnet-2.1", "params": {"eps": 0.5}}]))
    )
    assert [p["params"]["cem_endpoints"] for p in trials["policies"]] == ["contacts", "contacts"]
    assert trials["policies"][1]["params"]["eps"] == 0.5
    now = resolve(validate_protocol(_minimal(4, policies=["dexnet-2.0"])))
    assert now["policies"][0]["params"]["cem_endpoints"] == "gripper_width"


def test_version_4_plans_in_bf16_or_fp32_eager_and_version_5_auto(monkeypatch):
    """Version 5 made a GQ-CNN policy's inference variant dtype auto (bf16 + compile where bf16 is
    native, else int8 + compile where the model's calibration meets its bound, else fp32); version 4
    reads as bf16 where native, else fp32, eager."""
    from benchbin import registry
    from benchbin.learn.auto_dtype import auto_dtype
    from benchbin_policies.gqcnn.models import dexnet20

    from benchbin.learn.auto_dtype import native_bf16

    four = validate_protocol(_minimal(4, policies=["dexnet-2.0", {"name": "dexnet-2.1", "params": {"compile": True}}]))
    assert [e.params for e in four.policy_entries()] == [
        {"dtype": "bf16-or-fp32", "compile": False},
        {"compile": True, "dtype": "bf16-or-fp32"},
    ]  # what the protocol sets wins over its version's
    old = resolve(four)
    native = "bf16" if native_bf16() else "fp32"
    assert [(p["params"]["dtype"], p["params"]["compile"]) for p in old["policies"]] == [
        (native, False),
        (native, True),
    ]
    five = validate_protocol(_minimal(5, policies=["dexnet-2.0"]))
    assert five.policy_entries()[0].params == {}  # auto: the schema's default
    Config = registry.policies.load("dexnet-2.0").Config
    v4 = Config.model_validate(four.policy_entries()[0].params)
    assert v4.inference()["reason"].startswith("bf16-or-fp32: ")
    v5, choice = Config.model_validate({}), auto_dtype(dexnet20().resolve())
    assert v5.inference() == {
        "dtype": choice.dtype,
        "compile": choice.compile,
        "device": "cpu",
        "reason": f"auto: {choice.reason}",
    }
    assert resolve(five)["policies"][0]["params"]["dtype"] == choice.dtype


def test_the_hash_covers_backend_and_policy_defaults():
    plain = validate_protocol(_minimal(2))
    resolved = resolve(plain)
    assert resolved["backend"]["params"]["close_stop"] == "gap"  # filled in, not as written ({})
    assert "params" in resolved["policies"][0]
    same = validate_protocol(_minimal(2, backend={"name": "pybullet", "params": {"close_stop": "gap"}}))
    assert protocol_hash(same) == protocol_hash(plain)  # a default written out is the same protocol
    other = validate_protocol(_minimal(2, backend={"name": "pybullet", "params": {"close_stop": "joint_velocity"}}))
    assert protocol_hash(other) != protocol_hash(plain)
    assert protocol_hash(validate_protocol(_minimal(1))) != protocol_hash(plain)
    assert protocol_hash(validate_protocol(_minimal(2, record=True))) == protocol_hash(plain)


def _kinds(version: int = CURRENT_PROTOCOL) -> dict:
    """A minimal protocol of each kind at that version (the current one by default), resolved."""
    base = _minimal(version)
    trials = resolve(validate_protocol(base))
    dataset = resolve(validate_protocol(protocol_dict(base, NO_TRIALS, dataset={"kind": "dexnet-2.1"})))
    return {"trials": trials, "dataset": dataset, **_settings_defaults()}


def _settings_defaults() -> dict:
    """The defaults a protocol does not resolve itself: a GQ-CNN training config, the baselines'
    settings, a GQ-CNN policy's params (less the dtype and compile, which dtype auto resolves from the CPU)."""
    from benchbin import registry
    from benchbin.learn.baseline_predict import BaselineConfig
    from benchbin.learn.train_config import TrainConfig

    policy = registry.policies.load("dexnet-2.0").Config().model_dump(mode="json")
    for machine_dependent in ("dtype", "compile"):  # dtype auto, resolved
        policy.pop(machine_dependent)
    return {
        "train_config": TrainConfig().model_dump(mode="json"),
        "baseline_svm": BaselineConfig(kind="svm").model_dump(mode="json"),
        "baseline_rf": BaselineConfig(kind="rf").model_dump(mode="json"),
        "gqcnn_policy": policy,
    }


def test_current_defaults_are_the_recorded_ones():
    """A default changed without a new protocol version fails here. Then: give the old value to the
    version before in an overlay (benchbin/protocol/versions/vN.yaml), bump CURRENT_PROTOCOL
    (benchbin/versions.py), say in CHANGELOG.md what changed and whether the shipped models must be
    retrained, and record the new defaults with
    `PYTHONPATH=tests python tests/integration/test_protocol_versions.py`."""
    recorded = json.loads(SNAPSHOT.read_text())
    now = _kinds()
    for kind in recorded:
        # a field added later and unset (null) is no changed default (docs/protocol-versions.md)
        added = {p for p, v in flatten(now[kind]).items() if v is None and p not in flatten(recorded[kind])}
        diff = first_difference(recorded[kind], now[kind], ignore=added)
        assert diff is None, (
            f"{kind}: {diff[0]} was {diff[1]!r} in version {CURRENT_PROTOCOL}'s defaults, now {diff[2]!r}: "
            "a changed default needs a new protocol version (see this test's docstring)"
        )


def test_a_null_field_changes_no_hash():
    """The hash leaves out null fields: a field added to the schema later, unset, changes no hash,
    while null against a value still differs."""
    from benchbin.protocol.resolve import hash_resolved

    resolved = resolve(validate_protocol(_minimal(CURRENT_PROTOCOL)))
    older = json.loads(json.dumps(resolved))
    older["sim"].pop("scene")  # as a record made before the field was added holds it
    assert resolved["sim"]["scene"] is None and hash_resolved(older) == hash_resolved(resolved)
    assert hash_resolved(json.loads(json.dumps(resolved).replace('"scene": null', '"scene": "pile"'))) != hash_resolved(
        resolved
    )


def test_version_2_reads_as_its_recorded_defaults():
    """Version 3 changed one default (a bin's floor is the workspace); version 2 still reads as its
    defaults were recorded, the field added for it null, which is no difference (the rule for one)."""
    recorded = json.loads((DATA / "protocol-v2-defaults.json").read_text())
    now = _kinds(2)
    for kind in recorded:
        assert now[kind]["sim"]["bin_floor_workspace"] is None
        added = {p for p, v in flatten(now[kind]).items() if v is None and p not in flatten(recorded[kind])}
        assert "sim.bin_floor_workspace" in added  # with the fields added since, all null
        assert first_difference(recorded[kind], now[kind], ignore=added) is None, kind
    assert _kinds(3)["trials"]["sim"]["bin_floor_workspace"] is True


def _tiny(tmp_path):
    return protocol_file(
        tmp_path / "p.yaml", name="v", seed=3, conditions=[{"name": "c", "heap": {"count": 2}, "trials": 2}]
    )


def test_resume_names_the_first_differing_key(tmp_path):
    from benchbin.run.runner import run_protocol

    path = _tiny(tmp_path)
    out = tmp_path / "run"
    run_protocol(load_protocol(path), str(path), out, progress=False)
    meta = json.loads((out / "run.json").read_text())
    assert meta["protocol_resolved"] is True and meta["protocol"]["backend"]["params"]["close_stop"] == "gap"
    run_protocol(load_protocol(path), str(path), out, resume=True, progress=False)  # the same: fine
    with pytest.raises(ResultsError, match=r"backend\.params\.close_stop \(the record's 'gap', now 'joint_velocity'\)"):
        run_protocol(
            load_protocol(path, ["backend.params.close_stop=joint_velocity"]),
            str(path),
            out,
            resume=True,
            progress=False,
        )
    with pytest.raises(ResultsError, match=r"first difference at benchbin"):
        p1 = tmp_path / "p1.yaml"
        p1.write_text(path.read_text().replace("benchbin: 5", "benchbin: 1"))
        run_protocol(load_protocol(p1), str(p1), out, resume=True, progress=False)
    # a run made before protocol versions holds the protocol as written: not resumed, still read
    del meta["protocol_resolved"]
    (out / "run.json").write_text(json.dumps(meta))
    with pytest.raises(ResultsError, match="made before protocol versions"):
        run_protocol(load_protocol(path), str(path), out, resume=True, progress=False)


def test_dataset_resume_names_the_first_differing_key(tmp_path):
    from benchbin.dataset.generate import generate_dataset

    path = protocol_file(
        tmp_path / "d.yaml",
        NO_TRIALS,
        name="d",
        seed=4,
        objects={"set": "primitives", "names": ["box_40x40x40"]},
        dataset={"kind": "dexnet-2.0", "max_poses": 1, "cameras_per_pose": 1, "pose_grasps": 5},
    )
    out = tmp_path / "ds"
    generate_dataset(load_protocol(path), str(path), out, progress=False)
    with pytest.raises(DatasetError, match=r"first difference at gripper\.finger_tip_beyond_m"):
        generate_dataset(load_protocol(path, ["gripper.finger_tip_beyond_m=0.005"]), str(path), out, resume=True)


def test_grasp_database_keys_are_those_of_before():
    """Databases built before protocol versions keep their keys: the key's JSON of these configs
    hashes to what the code before versions made of them (computed at git 5ecebfb)."""
    import hashlib

    from benchbin.grasping.contacts import ContactConfig
    from benchbin.grasping.database import DatabaseConfig, key_json
    from benchbin.grasping.robust import QualityConfig, UncertaintyConfig

    def h(cfg):
        return hashlib.sha256(key_json(cfg).encode()).hexdigest()[:16]

    v1 = UncertaintyConfig(friction_sigma=0.1, friction_draw="truncate")
    assert h(DatabaseConfig()) == "da9fe16029a463e2"
    assert h(DatabaseConfig(quality=QualityConfig(uncertainty=v1))) == "d6bc0c36f104680b"
    clip = UncertaintyConfig(friction_sigma=0.1, friction_draw="clip")
    assert h(DatabaseConfig(quality=QualityConfig(uncertainty=clip))) == "31931b2831405677"
    pad = QualityConfig(contacts=ContactConfig(pad_tip_m=0.005))
    assert h(DatabaseConfig(quality=pad, width_m=0.045, friction=0.45)) == "297df78feb157dfc"


if __name__ == "__main__":  # record the current version's defaults (after a version bump only)
    SNAPSHOT.parent.mkdir(exist_ok=True)
    SNAPSHOT.write_text(json.dumps(_kinds(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {SNAPSHOT}")


def test_an_older_version_reads_with_every_later_overlay_its_own_winning(monkeypatch):
    """With versions 1-3: version 1 is read with v2's overlay under v1's (v1 wins where both set a
    key), version 2 with v2's alone, version 3 with none."""
    from benchbin.protocol import defaults

    fake = {1: {"stop": {"failures_on": "any"}, "seed": 1}, 2: {"stop": {"max_attempts": 7}, "seed": 2}, 3: {}}
    monkeypatch.setattr(defaults, "PROTOCOL_VERSIONS", (1, 2, 3))
    monkeypatch.setattr(defaults, "CURRENT_PROTOCOL", 3)
    monkeypatch.setattr(defaults, "overlay", lambda v: fake[v])
    one = defaults.with_version_defaults({"benchbin": 1, "stop": {"consecutive_failures": 4}}, "pybullet")
    assert one == {
        "benchbin": 1,
        "seed": 1,
        "stop": {"failures_on": "any", "max_attempts": 7, "consecutive_failures": 4},
    }
    two = defaults.with_version_defaults({"benchbin": 2}, "pybullet")
    assert two == {"benchbin": 2, "seed": 2, "stop": {"max_attempts": 7}}
    assert defaults.with_version_defaults({"benchbin": 3, "seed": 9}, "pybullet") == {"benchbin": 3, "seed": 9}
