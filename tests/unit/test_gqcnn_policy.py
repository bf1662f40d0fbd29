"""The GQ-CNN cross-entropy-method policies (gqcnn, dexnet-2.0, dexnet-2.1): candidates, plans, models, the
command line and a trial (the method itself: test_cem.py; the symmetric views: test_gqcnn_symmetries.py)."""

import json
import math

import numpy as np
import pytest
import torch

from benchbin.errors import ModelError, ProtocolError
from benchbin.grasping.image_antipodal import Candidates
from benchbin.learn.card import save_model
from benchbin.learn.gqcnn import GQCNN
from benchbin.policy import make_policy
from benchbin.protocol.schema import GripperSpec
from benchbin.types import Observation
from benchbin.vision.crop import grasp_crops
from benchbin.planning.candidates import candidate_features, feature_grasps
from benchbin_policies.gqcnn import models
from builders import protocol_file
from conftest import box_scene, plan_ok, registered_policies

torch.set_num_threads(2)

TARGETS = {
    "gqcnn": "benchbin_policies.gqcnn:GQCNNPolicy",
    "dexnet-2.0": "benchbin_policies.gqcnn:DexNet20Policy",
    "dexnet-2.1": "benchbin_policies.gqcnn:DexNet21Policy",
}
# a smaller search than the paper's (250 + 3 x 50) keeps the tests quick
FAST = {"seed_samples": 60, "samples_per_round": 20}  # 120 grasps scored instead of 400


@pytest.fixture(scope="module", autouse=True)
def _registered():
    yield from registered_policies(TARGETS)


@pytest.fixture(scope="module")
def card(tmp_path_factory):
    """A randomly initialised GQ-CNN saved as a model card."""
    m = GQCNN(torch.Generator().manual_seed(0))
    m.set_normalization(0.68, 0.012, 0.68, 0.011)
    return save_model(m, tmp_path_factory.mktemp("model"), "random-gqcnn")


def depth_preferring(sign: float) -> GQCNN:
    """A hand-set GQ-CNN that ignores the image: logit1 - logit0 = 2 * sign * (z - 0.68) / 0.01, so
    it prefers deep (sign > 0) or shallow (sign < 0) grasps."""
    m = GQCNN()
    with torch.no_grad():
        for p in m.parameters():
            p.zero_()
        m.pc1.weight[0, 0], m.pc1.bias[0] = 1.0, 10.0  # pc1_0 = z_norm + 10 (> 0: past the ReLU)
        m.fc4.weight_pose[0, 0] = 1.0
        m.fc5.weight[1, 0], m.fc5.bias[1] = 2.0 * sign, -20.0 * sign
    m.set_normalization(0.68, 0.012, 0.68, 0.01)
    return m


def on_box(plan, inside) -> bool:
    u, v = plan.grasp.center_px
    return bool(inside[int(round(v)), int(round(u))])


# -- the policy ------------------------------------------------------------------------------------
def test_candidate_features_are_distinct_grasps_with_their_depth():
    depth = np.full((200, 200), 0.7, np.float32)
    depth[90:110, 100:140] = 0.65
    p1 = np.array([[100.0, 100.0], [120.0, 100.0], [130.0, 90.0]])
    p2 = np.array([[120.0, 100.0], [100.0, 100.0], [110.0, 110.0]])  # the 2nd is the 1st seen from p2
    center = (p1 + p2) / 2
    angle = np.mod(np.arctan2(*(p2 - p1).T[::-1]), np.pi)
    cands = Candidates(p1, p2, center, angle, np.full(3, 0.02), np.ones(3))
    x = candidate_features(cands, depth, (0.005, 0.04), np.random.default_rng(0))
    assert x.shape == (2, 5)
    c, a, z = feature_grasps(x)
    assert np.allclose(c, [[110, 100], [120, 100]]) and np.allclose(a, [0.0, 3 * np.pi / 4])
    assert np.allclose(x[0, :4], [100, 100, 120, 100]) and np.allclose(x[1, :4], [130, 90, 110, 110])
    assert ((z >= 0.655) & (z <= 0.69)).all()


def test_plans_on_the_box_with_and_without_a_segmask(card):
    depth, intr, inside = box_scene()
    default = make_policy("gqcnn", {"model": str(card)})
    assert default.config.dtype in ("bf16", "fp32") and default.config.seed_samples == 250
    fast = make_policy("gqcnn", {"model": str(card), **FAST})
    for pol, mask, n_scored in ((default, inside, 250 + 3 * 50), (fast, None, 60 + 3 * 20)):
        plan = plan_ok(pol, Observation(depth, intr, None, mask))
        assert on_box(plan, inside)
        assert plan.info["n_scored"] == n_scored and plan.info["n_candidates"] > 250
        assert plan.grasp.width_m == pol.gripper.max_width_m
        # the seed round, scored, is shown in replays: one centre and score per seed, all on the box
        shown = plan.info["candidates"]
        n_seeds = pol.config.seed_samples
        assert shown["center_px"].shape == (n_seeds, 2) and shown["q"].shape == (n_seeds,)
        assert ((shown["q"] >= 0) & (shown["q"] <= 1)).all() and shown["q"].std() > 0
        u, v = np.round(shown["center_px"]).astype(int).T
        assert inside[v, u].mean() > 0.9
        # q is the network's probability of the returned grasp, on the image's crop
        g = plan.grasp
        crop = grasp_crops(depth, np.array([g.center_px]), np.array([g.angle_rad]))
        p = pol.scorer.predict(crop, np.array([g.depth_m], np.float32))[0]
        assert plan.q == pytest.approx(float(p), abs=1e-5)


def test_tilted_table_with_holes_and_nan(card):
    depth, intr, inside = box_scene(tilt_deg=10.0)
    depth = depth.copy()
    depth[100:130, 60:300] = 0.0
    depth[200:260, 250:330] = np.nan  # across the box's edge
    pol = make_policy("gqcnn", {"model": str(card), **FAST})
    plan = plan_ok(pol, Observation(depth, intr, None, None), seed=4)
    assert on_box(plan, inside)
    assert 0.6 < plan.grasp.depth_m < 0.75


def test_deterministic_under_reset(card):
    depth, intr, inside = box_scene()
    obs = Observation(depth, intr, None, inside)
    pol = make_policy("gqcnn", {"model": str(card), **FAST})
    a, b, c = plan_ok(pol, obs, 7), plan_ok(pol, obs, 7), plan_ok(pol, obs, 8)
    assert a.grasp == b.grasp and a.q == b.q
    assert a.grasp != c.grasp


@pytest.mark.slow
def test_the_network_decides_the_grasp(tmp_path):
    """With a network that prefers deep (shallow) grasps, the plan's depth goes to the deep (shallow)
    end of the candidates' range [top + 0.005, top + 0.04]; with the jaw-room constraint the deep end
    is where the fingertips (10 mm past the centre) keep 5 mm above the table (0.70 m): 0.685 m."""
    depth, intr, inside = box_scene()  # box top at 0.66 m
    obs = Observation(depth, intr, None, inside)
    got = {}
    for sign, room in ((1.0, True), (1.0, False), (-1.0, True)):
        path = save_model(depth_preferring(sign), tmp_path, f"sign{int(sign)}")
        pol = make_policy("gqcnn", {"model": str(path), "dtype": "fp32", "jaw_room": room, **FAST})
        got[sign, room] = plan_ok(pol, obs)
        assert on_box(got[sign, room], inside)
        z = got[sign, room].grasp.depth_m
        assert got[sign, room].q == pytest.approx(1 / (1 + math.exp(-2 * sign * (z - 0.68) / 0.01)), abs=1e-4)
    spec = GripperSpec()
    deepest = 0.70 - spec.table_offset_m - spec.finger_tip_beyond_m
    assert deepest - 0.005 < got[1.0, True].grasp.depth_m <= deepest + 1e-6
    assert got[1.0, False].grasp.depth_m > 0.66 + 0.03
    assert got[-1.0, True].grasp.depth_m < 0.66 + 0.015


def test_empty_mask_and_no_candidate_are_no_grasp(card):
    depth, intr, inside = box_scene()
    pol = make_policy("gqcnn", {"model": str(card), **FAST})
    pol.reset(0)
    assert pol.plan(Observation(depth, intr, None, np.zeros_like(inside))) is None
    assert pol.last_failure == "the segmentation mask is empty"
    table_patch = np.zeros_like(inside)
    table_patch[60:120, 60:120] = True  # flat table, far from the box: no edge pair
    assert pol.plan(Observation(depth, intr, None, table_patch)) is None
    assert pol.last_failure == "no antipodal candidate grasp in the grasp region"
    flat, intr, _ = box_scene(box_height=0.0)
    assert pol.plan(Observation(flat, intr, None, None)) is None
    assert pol.last_failure == "no pixel stands above the table plane"


def test_missing_model_is_a_model_error_naming_the_path(tmp_path, card, monkeypatch):
    with pytest.raises(ModelError, match=str(tmp_path / "nope.json")):
        make_policy("gqcnn", {"model": str(tmp_path / "nope.json")})
    with pytest.raises(ProtocolError, match="params.model"):
        make_policy("gqcnn", {})
    # a relative path is read from the current directory
    monkeypatch.chdir(card.parent)
    pol = make_policy("gqcnn", {"model": card.name, **FAST})
    assert pol.card_path == card
    # a card whose weights are gone
    (tmp_path / "w.json").write_text(card.read_text())
    with pytest.raises(ModelError, match=r"weights file .*random-gqcnn\.safetensors not found"):
        make_policy("gqcnn", {"model": str(tmp_path / "w.json")})


def test_a_symmetrised_policy_plans_with_the_mean_q(card):
    depth, intr, inside = box_scene()
    obs = Observation(depth, intr, None, inside)
    pol = make_policy("gqcnn", {"model": str(card), "symmetries": 4, **FAST})
    a, b = plan_ok(pol, obs, 5), plan_ok(pol, obs, 5)
    assert a.grasp == b.grasp and a.q == b.q
    g = a.grasp
    crop = grasp_crops(depth, np.array([g.center_px]), np.array([g.angle_rad]))
    z = np.array([g.depth_m], np.float32)
    views = [crop, crop[:, ::-1, ::-1], crop[:, ::-1, :], crop[:, :, ::-1]]
    mean = np.mean([pol.scorer.predict(np.ascontiguousarray(v), z)[0] for v in views])
    assert a.q == pytest.approx(float(mean), abs=1e-5)
    assert a.q != pytest.approx(float(pol.scorer.predict(crop, z)[0]), abs=1e-4)  # the views differ
    with pytest.raises(ProtocolError, match="params.symmetries"):
        make_policy("gqcnn", {"model": str(card), "symmetries": 3})


def test_bad_params_are_validation_errors(card):
    with pytest.raises(ProtocolError, match="params.dtype"):
        make_policy("gqcnn", {"model": str(card), "dtype": "fp16"})
    with pytest.raises(ProtocolError, match="params.elite_frac"):
        make_policy("gqcnn", {"model": str(card), "elite_frac": 0})


def test_shipped_models(tmp_path, monkeypatch):
    monkeypatch.setattr(models, "MODELS_DIR", tmp_path / "models")
    with pytest.raises(ProtocolError, match=r"params\.eps.*shipped eps values: 0\.1, 0\.5, 0\.9") as e:
        make_policy("dexnet-2.1", {"eps": 0.3})
    assert "0.3" in str(e.value)
    with pytest.raises(ModelError) as e:
        make_policy("dexnet-2.0")
    msg = str(e.value)
    assert str(tmp_path / "models" / "dexnet-2.0.json") in msg and "protocols/train-dexnet20.yaml" in msg
    with pytest.raises(ModelError) as e:
        make_policy("dexnet-2.1", {"eps": 0.5})
    msg = str(e.value)
    assert "dexnet-2.1-eps0.5.json" in msg and "benchbin run protocols/train-dexnet21-eps0.5.yaml" in msg
    assert "shipped eps values: 0.1, 0.5, 0.9" in msg
    # a shipped card in place is found, relative to the registry's folder, not the current directory
    save_model(depth_preferring(1.0), tmp_path / "models", "dexnet-2.1-eps0.5")
    monkeypatch.chdir(tmp_path)
    pol = make_policy("dexnet-2.1", {"eps": 0.5, **FAST})
    assert pol.card_path == tmp_path / "models" / "dexnet-2.1-eps0.5.json" and pol.name == "dexnet-2.1"
    with pytest.raises(ModelError, match="dexnet-2.1-eps0.9.json"):
        make_policy("dexnet-2.1")  # eps defaults to 0.9


def test_registry_points_at_the_repository_models_folder():
    from benchbin.shipped import CHECKOUT, models_dir

    # in a checkout (editable install) the shipped cards are its models/ folder
    assert models.MODELS_DIR == models_dir() == CHECKOUT / "models"
    assert (CHECKOUT / "pyproject.toml").is_file() and (CHECKOUT / "policies" / "gqcnn").is_dir()


# -- through the command line and a protocol ------------------------------------------------------
def test_cli_plan_on_a_depth_file(cli, card, tmp_path):
    depth, intr, inside = box_scene(tilt_deg=6.0)
    depth = depth.copy()
    depth[150:160, 200:400] = np.nan
    np.save(tmp_path / "d.npy", depth)
    (tmp_path / "k.json").write_text(json.dumps(intr.to_dict()))
    code, out, err = cli(
        "plan",
        "--policy",
        "gqcnn",
        "--param",
        f"model={card}",
        "--param",
        "seed_samples=60",
        "--param",
        "samples_per_round=20",
        "--depth",
        tmp_path / "d.npy",
        "--intrinsics",
        tmp_path / "k.json",
        "--json",
    )
    assert code == 0, err
    res = json.loads(out)
    u, v = res["center_px"]
    assert inside[int(round(v)), int(round(u))] and 0 <= res["q"] <= 1 and res["holes_px"] == 2000
    code, out, err = cli(
        "plan",
        "--policy",
        "gqcnn",
        "--param",
        f"model={tmp_path / 'none.json'}",
        "--depth",
        tmp_path / "d.npy",
        "--intrinsics",
        tmp_path / "k.json",
    )
    assert code == 2 and str(tmp_path / "none.json") in err


def tiny_protocol(path, model):
    """A protocol of one 2-object trial (2 attempts at most, seed 3, quasi-static) with a small search of ``model``."""
    return protocol_file(
        path,
        name="gqcnn-tiny",
        seed=3,
        backend={"name": "pybullet", "execution": "quasi_static"},
        conditions=[{"name": "h2", "heap": {"count": 2}, "trials": 1}],
        stop={"consecutive_failures": 2, "max_attempts": 2},
        policies=[{"name": "gqcnn", "params": {"model": str(model), "seed_samples": 40, "samples_per_round": 16}}],
    )


def test_a_trial_runs_with_the_gqcnn_policy(cli, card, tmp_path):
    proto = tiny_protocol(tmp_path / "p.yaml", card)
    code, out, err = cli("run", proto, "--out", tmp_path / "run", "--workers", "1", "--no-progress")
    assert code == 0, err
    attempts = [json.loads(line) for line in (tmp_path / "run" / "attempts.jsonl").read_text().splitlines()]
    assert attempts and all(a["policy"] == "gqcnn" and a["reason"] != "policy_error" for a in attempts)
    planned = [a for a in attempts if a["plan"] is not None]
    assert planned and all(0 <= a["q"] <= 1 and a["plan_time_s"] > 0 for a in planned)
    # the machine-dependent default (dtype auto) is recorded as resolved, with its reason
    from benchbin.learn.auto_dtype import auto_dtype

    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    config = meta["plugins"]["gqcnn"]["config"]
    choice = auto_dtype(card)
    assert (config["dtype"], config["compile"]) == (choice.dtype, choice.compile)
    assert meta["plugins"]["gqcnn"]["inference"]["reason"] == f"auto: {choice.reason}"
    assert config["seed_samples"] == 40 and config["iterations"] == 3
    assert config["model"] == str(card)
    assert meta["machine"]["arch"] and meta["machine"]["cores"] >= 1
    assert meta["policy_context"] == {"table_clearance_m": 0.005}  # quasi_static: the model's table offset
    bad = tiny_protocol(tmp_path / "bad.yaml", tmp_path / "gone.json")
    code, out, err = cli("validate", bad)
    assert code == 2 and str(tmp_path / "gone.json") in err


def test_jaw_room_constraint_keeps_only_grasps_whose_jaws_fit(card):
    from benchbin.vision.jaw_room import jaws_free

    depth, intr, inside = box_scene()
    v, u = np.indices(depth.shape)
    x, y = (u - intr.cx) * 0.7 / intr.fx, (v - intr.cy) * 0.7 / intr.fy
    wall = (x > 0.03) & (x < 0.06) & (y > 0.0) & (y < 0.04)  # a taller neighbour beside half the box
    depth = np.where(wall, 0.62, depth).astype(np.float32)
    obs = Observation(depth, intr, None, inside)
    blocked = []
    for room in (True, False):
        pol = make_policy("gqcnn", {"model": str(card), "jaw_room": room, **FAST})
        plan = plan_ok(pol, obs)
        shown = plan.info["candidates"]
        z = np.array([plan.grasp.depth_m])
        c = pol.config
        args = (
            pol.gripper.max_width_m,
            intr,
            pol.gripper,
            pol.gripper.table_offset_m,
            c.jaw_max_obstructed,
            c.jaw_inner_margin_m,
        )  # the policy's settings: 5 mm under the tips, 10 %, 3 mm inside
        ok = jaws_free(depth, shown["center_px"], shown["angle_rad"], shown["depth_m"], *args)
        chosen = jaws_free(depth, np.array([plan.grasp.center_px]), np.array([plan.grasp.angle_rad]), z, *args)[0]
        blocked.append((chosen, ok.mean()))
    (chosen_on, free_on), (_, free_off) = blocked
    assert chosen_on and free_on == 1.0  # with the constraint every seed and the grasp have room for both jaws
    assert free_off < 0.95  # without it, part of the seeds put a jaw on the wall
