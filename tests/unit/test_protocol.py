import pytest

from benchbin.errors import ProtocolError
from benchbin.protocol import load_protocol
from conftest import write
from builders import REPO_ROOT, protocol_text

# the protocol the loader's tests patch: its YAML text, to which a test appends the (bad) YAML it tests
P = {
    "name": "p",
    "seed": 3,
    "conditions": [{"name": "c5", "heap": {"count": 5}, "trials": 2}],
    "policies": ["random", {"name": "force-closure", "params": {"friction": 0.8}}],
}
BASE = protocol_text(P)


def test_defaults_are_the_papers(tmp_path):
    p = load_protocol(write(tmp_path / "p.yaml", BASE))
    assert p.noise.gamma_shape == 1000 and p.noise.gamma_scale == 0.001
    assert p.noise.gp_sigma_m == 0.005 and p.noise.gp_prob == 0.5
    assert p.sim.drop_height_m == 0.2 and p.sim.workspace_radius_m == 0.2
    assert p.sim.friction.mean == 0.5 and p.sim.friction.variance == 0.1
    assert p.camera.polar_deg == [1.0, 10.0] and p.camera.focal_px == [520.0, 530.0]
    assert p.gripper.max_width_m == 0.05 and p.gripper.force_n == 20
    assert p.stop.consecutive_failures == 5 and p.stop.max_attempts == 50
    assert [e.key for e in p.policy_entries()] == ["random", "force-closure"]


def test_malformed_yaml_names_file_and_line(tmp_path):
    f = write(tmp_path / "bad.yaml", "benchbin: 2\nname: [unclosed\n")
    with pytest.raises(ProtocolError) as e:
        load_protocol(f)
    assert "bad.yaml" in str(e.value) and "malformed YAML" in str(e.value) and "line" in str(e.value)


@pytest.mark.parametrize(
    "patch, field, words",
    [
        ("conditions:\n  - {name: c5, heap: {count: 0}, trials: 2}\n", "conditions.0.heap.count", "greater than 0"),
        ("conditions:\n  - {name: c5, heap: {count: -3}, trials: 2}\n", "conditions.0.heap.count", "-3"),
        ("conditions:\n  - {name: c5, heap: {count: 5}, trials: two}\n", "conditions.0.trials", "'two'"),
        ("stop: {consecutive_failure: 5}\n", "stop.consecutive_failure", "unknown key"),
        ("noise: {gp_prob: 1.5}\n", "noise.gp_prob", "1.5"),
        ("camera: {polar_deg: [10, 1]}\n", "camera.polar_deg", "low must not exceed high"),
        ("conditions:\n  - {name: c5, heap: {count: 5, poisson: 5}, trials: 2}\n", "conditions.0.heap", "exactly one"),
    ],
)
def test_bad_values_name_field_and_value(tmp_path, patch, field, words):
    f = write(tmp_path / "p.yaml", BASE + patch)
    with pytest.raises(ProtocolError) as e:
        load_protocol(f)
    assert e.value.field == field
    assert "p.yaml" in str(e.value)
    assert words in str(e.value)


def test_include_inherits_and_blames_the_right_file(tmp_path):
    write(tmp_path / "base.yaml", BASE + "stop: {max_attempts: 7}\n")
    child = write(tmp_path / "child.yaml", "include: base.yaml\nname: child\nseed: 9\n")
    p = load_protocol(child)
    assert p.name == "child" and p.seed == 9 and p.stop.max_attempts == 7 and p.stop.consecutive_failures == 5
    write(tmp_path / "base2.yaml", BASE + "timing: {robot_cycle_s: -1}\n")
    child2 = write(tmp_path / "child2.yaml", "include: base2.yaml\nname: child\n")
    with pytest.raises(ProtocolError) as e:
        load_protocol(child2)
    assert e.value.file.endswith("base2.yaml") and e.value.field == "timing.robot_cycle_s"


def test_include_cycle_is_an_error(tmp_path):
    write(tmp_path / "a.yaml", "include: b.yaml\n" + BASE)
    write(tmp_path / "b.yaml", "include: a.yaml\n")
    with pytest.raises(ProtocolError, match="include cycle"):
        load_protocol(tmp_path / "a.yaml")


def test_set_overrides_and_their_errors(tmp_path):
    f = write(tmp_path / "p.yaml", BASE)
    p = load_protocol(f, ["conditions.0.trials=4", "noise.enabled=false", "seed=11"])
    assert p.conditions[0].trials == 4 and p.noise.enabled is False and p.seed == 11
    with pytest.raises(ProtocolError) as e:
        load_protocol(f, ["conditions.3.trials=4"])
    assert "no list item 3" in str(e.value)
    with pytest.raises(ProtocolError) as e:
        load_protocol(f, ["conditions.0.trials=0"])
    assert e.value.file == "--set conditions.0.trials=0" and e.value.field == "conditions.0.trials"


def test_duplicate_policy_labels_rejected(tmp_path):
    f = write(tmp_path / "p.yaml", protocol_text(P, policies=["random", "random"], check=False))
    with pytest.raises(ProtocolError, match="appears twice"):
        load_protocol(f)


def test_missing_file_and_empty_file(tmp_path):
    with pytest.raises(ProtocolError, match="file not found"):
        load_protocol(tmp_path / "nope.yaml")
    with pytest.raises(ProtocolError, match="empty"):
        load_protocol(write(tmp_path / "e.yaml", ""))


SHIPPED = sorted((REPO_ROOT / "protocols").glob("*.yaml")) + sorted((REPO_ROOT / "protocols" / "legacy").glob("*.yaml"))


# the Dex-Net 2.0 dataset protocol validates every random_urdfs object (9 s on a fresh cache): slow set
@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.slow) if p.name == "dataset-dexnet20.yaml" else p for p in SHIPPED],
    ids=[p.relative_to(REPO_ROOT / "protocols").as_posix() for p in SHIPPED],
)
def test_every_shipped_protocol_validates(path):
    """What the README tells a user to run loads and passes the second-stage checks (plugins,
    params, object sets, the files a training protocol names)."""
    from benchbin.kinds.check import check_protocol

    check_protocol(load_protocol(path), str(path))


# the model and baseline cards (not the GQ-CNNs' int8 calibrations beside them)
CARDS = sorted(p for p in (REPO_ROOT / "models").glob("*.json") if not p.name.endswith(".int8.json"))


@pytest.mark.parametrize("card_path", CARDS, ids=[p.stem for p in CARDS])
def test_shipped_models_training_protocols_are_unchanged(card_path):
    """Each shipped model's card records the hash of the training protocol that built it; the
    protocol in the repository must still hash the same, so a changed default (like the fingertips'
    length) cannot silently make `benchbin run protocols/train-*.yaml` build a different model than
    the one shipped under that name (a changed default is a new protocol version, and these
    protocols keep theirs)."""
    import json

    from benchbin.protocol.resolve import protocol_hash

    training = json.loads(card_path.read_text())["training"]
    protocol = REPO_ROOT / training["protocol"]
    assert protocol.is_file(), f"{card_path.name}: training protocol {training['protocol']} is not in the repository"
    assert protocol_hash(load_protocol(protocol)) == training["protocol_hash"], (
        f"{protocol.name} no longer hashes as when it built {card_path.name}"
    )


def test_dataset_protocols_of_the_shipped_models_read_with_version_1s_defaults():
    """The shipped models' data were made with 5 mm fingertips (the default before 10 mm): the dataset
    protocols their training protocols build are of version 1, read with its defaults, and the
    current defaults differ."""
    from benchbin.protocol.schema import GripperSpec

    root = REPO_ROOT / "protocols" / "legacy"  # what the shipped cards name (protocols/legacy/README.md)
    assert GripperSpec().finger_tip_beyond_m == 0.01
    for name in ("dataset-dexnet20.yaml", "dataset-dexnet21.yaml"):
        assert load_protocol(root / name).gripper.finger_tip_beyond_m == 0.005, name
    # and the heap datasets settle their heaps on the table as it was (a fixed multibody)
    from benchbin.backends.pybullet.config import PybulletConfig

    assert PybulletConfig().static_maximal_coordinates is True
    for name in ("dataset-dexnet21.yaml",):
        assert load_protocol(root / name).backend.params["static_maximal_coordinates"] is False, name
    # and label with the judge's friction draws of before (sigma 0.1, truncated to [0, 1]), as does
    # every protocol a shipped model's card names
    import json

    from benchbin.grasping.robust import UncertaintyConfig
    from benchbin.protocol.defaults import overlay

    FRICTION_2026 = overlay(1)["quality"]["uncertainty"]

    def draws(u):
        return {k: getattr(u, k) for k in FRICTION_2026}

    assert draws(UncertaintyConfig()) != FRICTION_2026
    trained = {json.loads(c.read_text())["training"]["protocol"].split("/")[-1] for c in CARDS}
    for name in sorted({"dataset-dexnet20.yaml", "dataset-dexnet21.yaml", "train-dexnet21-base.yaml"} | trained):
        assert draws(load_protocol(root / name).quality.uncertainty) == FRICTION_2026, name
    # and end their rollouts by the stop rule of before (5 failures in a row on any object)
    from benchbin.protocol.schema import StopSpec

    assert StopSpec().failures_on == "same_object"
    for name in sorted({"dataset-dexnet20.yaml", "dataset-dexnet21.yaml", "train-dexnet21-base.yaml"} | trained):
        assert load_protocol(root / name).stop.failures_on == "any", name
    for name in ("vgn-pile.yaml", "vgn-packed.yaml"):  # VGN's protocols set it themselves
        assert load_protocol(root.parent / name).stop.failures_on == "any", name
