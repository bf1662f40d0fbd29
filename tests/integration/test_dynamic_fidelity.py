"""The dynamic gripper against Coulomb friction and the quasi-static model, on shapes whose answer
is known: a sphere, a box, a union of convex pieces."""

import json

import numpy as np
import pytest
import trimesh
from pydantic import ValidationError

from benchbin.backends import make_backend
from benchbin.backends.heap.motion import path_fractions
from benchbin.cache import content_key
from benchbin.grasping.contacts import ContactConfig
from benchbin.grasping.judge import judge_grasp
from benchbin.grasping.robust import QualityConfig
from benchbin.objects import open_object_set
from benchbin.objects.decompose import CONVEX_THRESHOLD, VHACD_PARAMS, collision_parts, convex_pieces
from benchbin.sim.camera import sample_camera
from benchbin.sim.heap import HeapSpec
from benchbin.types import Grasp3D
from builders import make_protocol

DOWN = np.array([0.0, 0.0, -1.0])
ACROSS = np.array([1.0, 0.0, 0.0])
PAD_TIP = {"contacts": {"pad_tip_m": 0.005}}  # the pad ends at 5 mm fingertips
TIP5 = {"finger_tip_beyond_m": 0.005}  # the fingertips of before December 2026


@pytest.fixture(scope="module")
def sphere_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("sphere")
    trimesh.creation.icosphere(subdivisions=3, radius=0.02).export(d / "sphere.obj")
    return d


def _alone(objects, name, friction, quality=None, gripper=None, **params):
    """A backend with ``name`` resting alone at the table centre; its state."""
    p = make_protocol(
        count=1,
        objects=objects,
        quality=quality or {},
        gripper=gripper or {},
        backend={"execution": "dynamic", "params": params},
    )
    objs = open_object_set(p.objects)
    b = make_backend(p)
    cam = sample_camera(p.camera, np.random.default_rng(0))
    b.reset(HeapSpec(0, [name], [np.zeros(2)], [np.array([0, 0, 0, 1.0])], friction, cam), [objs.asset(name)])
    return b, b.state()


def _judge(b, state, g, quality=None):
    q = QualityConfig.model_validate(quality or {})
    return judge_grasp(g, state.objects, state.friction, b.protocol.gripper, q, state.table_z)


def test_a_sphere_lifts_through_its_centre(sphere_dir):
    b, st = _alone({"path": str(sphere_dir), "scale": 1.0}, "sphere", 0.5)
    g = Grasp3D(st.objects[0].pose[:3, 3].copy(), ACROSS, DOWN, 0.05)
    assert _judge(b, st, g).success and _judge(b, st, g, PAD_TIP).success
    out = b.execute(g)
    assert out.success and out.info["gap_m"] == pytest.approx(0.04, abs=0.003)  # held across its 40 mm
    b.close()


@pytest.mark.parametrize("above_m, lifts", [(0.008, True), (0.014, False)])
def test_with_5mm_fingertips_a_sphere_squeezes_out_where_the_papers_pad_still_holds(sphere_dir, above_m, lifts):
    """mu = 0.3: the friction cone's half-angle is 16.7 deg. Fingertips ending 5 mm past the grasp
    centre (the default until December 2026): a centre 8 mm above the sphere's centre touches 3 mm
    above the equator (normal 8.6 deg off the closing axis: holds) and one 14 mm above touches 9 mm
    above it (26.7 deg: squeezed out, the jaws close fully). The paper's pad reaches 10 mm past the
    centre, to 4 mm above the equator, and accepts both; the pad that ends at those fingertips
    (``pad_tip_m`` 0.005) agrees with the lift."""
    b, st = _alone({"path": str(sphere_dir), "scale": 1.0}, "sphere", 0.3, gripper=TIP5)
    g = Grasp3D(st.objects[0].pose[:3, 3] + np.array([0.0, 0.0, above_m]), ACROSS, DOWN, 0.05)
    assert _judge(b, st, g).success
    assert _judge(b, st, g, PAD_TIP).success is lifts
    out = b.execute(g)
    assert out.success is lifts
    if not lifts:
        assert out.reason == "slipped" and out.info["gap_m"] < 0.001
    b.close()


@pytest.mark.parametrize("above_m, lifts", [(0.008, True), (0.014, True), (0.018, False)])
def test_with_the_default_fingertips_the_papers_pad_and_the_lift_agree_on_a_sphere(sphere_dir, above_m, lifts):
    """The default fingertips end 10 mm past the grasp centre, where the paper's pad ends: at 14 mm
    above the centre the finger reaches 4 mm above the equator and holds, as the model says; at 18 mm
    (8 mm above it, 23.6 deg) both the model and the lift give up."""
    b, st = _alone({"path": str(sphere_dir), "scale": 1.0}, "sphere", 0.3)
    assert b.protocol.gripper.finger_tip_beyond_m == 0.01
    g = Grasp3D(st.objects[0].pose[:3, 3] + np.array([0.0, 0.0, above_m]), ACROSS, DOWN, 0.05)
    assert _judge(b, st, g).success is lifts
    out = b.execute(g)
    assert out.success is lifts
    if not lifts:
        assert out.reason == "slipped" and out.info["gap_m"] < 0.001
    b.close()


def test_jaws_above_a_box_close_on_air_and_only_the_fingertip_pad_knows():
    """5 mm fingertips: jaws whose tips end 2 mm above a box close on air, but the paper's pad
    (10 mm past the centre) reaches 3 mm down its sides; ``pad_tip_m`` knows better."""
    b, st = _alone({"set": "primitives"}, "box_30x40x60", 0.5, gripper=TIP5)
    top = st.objects[0].pose[2, 3] + 0.03  # the box stands 60 mm tall
    g = Grasp3D(np.array([*st.objects[0].pose[:2, 3], top + 0.007]), ACROSS, DOWN, 0.05)  # tips 2 mm above it
    assert _judge(b, st, g).reason != "missed"  # the paper's pad reaches 3 mm down the box's sides
    assert _judge(b, st, g, PAD_TIP).reason == "missed"
    out = b.execute(g)
    assert out.reason == "missed" and out.info["quasi_static"]["reason"] != "missed"
    b.close()


def test_with_the_default_fingertips_the_papers_pad_knows_jaws_above_a_box_close_on_air():
    b, st = _alone({"set": "primitives"}, "box_30x40x60", 0.5)
    tip = b.protocol.gripper.finger_tip_beyond_m
    top = st.objects[0].pose[2, 3] + 0.03
    above = Grasp3D(np.array([*st.objects[0].pose[:2, 3], top + tip + 0.002]), ACROSS, DOWN, 0.05)
    assert _judge(b, st, above).reason == "missed"
    out = b.execute(above)
    assert out.reason == "missed" and out.info["quasi_static"]["reason"] == "missed"
    b.close()


def test_pad_tip_unset_keeps_grasp_database_keys():
    """Grasp database keys of configs without it stay what they were (it is None in the dump)."""
    from benchbin.grasping.database import DatabaseConfig, key_json

    assert ContactConfig().model_dump()["pad_tip_m"] is None
    assert "pad_tip_m" not in json.loads(key_json(DatabaseConfig()))["quality"]["contacts"]
    assert QualityConfig(contacts={"pad_tip_m": None}).model_dump_json() == QualityConfig().model_dump_json()
    assert json.loads(QualityConfig.model_validate(PAD_TIP).model_dump_json())["contacts"]["pad_tip_m"] == 0.005
    with pytest.raises(ValidationError, match="pad_tip_m"):
        ContactConfig(pad_tip_m=-0.001)


def _two_blocks() -> trimesh.Trimesh:
    """An L of two boxes (two closed convex components that overlap): 40 x 20 x 10 mm lying, with a
    10 x 20 x 20 mm block standing on one end."""
    a = trimesh.creation.box(extents=[0.04, 0.02, 0.01])
    b = trimesh.creation.box(extents=[0.01, 0.02, 0.03])
    b.apply_translation([0.015, 0.0, 0.01])
    return trimesh.util.concatenate([a, b])


def test_convex_pieces_of_a_union_and_of_a_concave_mesh():
    pieces = convex_pieces(_two_blocks())
    assert pieces is not None and sorted(round(p.volume * 1e6, 3) for p in pieces) == [6.0, 8.0]
    assert convex_pieces(trimesh.creation.annulus(r_min=0.01, r_max=0.02, height=0.01)) is None  # one concave piece
    many = trimesh.util.concatenate(
        [trimesh.creation.box(extents=[0.002] * 3).apply_translation([0.004 * i, 0, 0]) for i in range(40)]
    )
    assert convex_pieces(many) is None  # more pieces than MAX_EXACT_PIECES


def test_decomposition_cache_keys_are_unchanged_without_exact():
    m = trimesh.creation.annulus(r_min=0.01, r_max=0.02, height=0.01)
    old_key = content_key(
        np.ascontiguousarray(m.vertices, dtype=np.float64).tobytes(),
        np.ascontiguousarray(m.faces, dtype=np.int64).tobytes(),
        {"vhacd": VHACD_PARAMS, "convex": 0.5 >= CONVEX_THRESHOLD, "v": 1},
    )
    assert collision_parts(m, 0.5)[0].parent.name == old_key
    assert collision_parts(m, 0.5, exact=True, inset_m=0.001)[0].parent.name == old_key  # no convex pieces
    ell = _two_blocks()
    assert collision_parts(ell, 0.5, exact=True)[0].parent != collision_parts(ell, 0.5)[0].parent


@pytest.mark.parametrize("mode", ["exact", "convex_hull"])
def test_exact_collision_follows_the_pieces(tmp_path, mode):
    """A ray down into the L's notch meets the low block's top (10 mm) with the exact pieces, the hull's
    slanted roof with the convex hull (up to 30 mm)."""
    _two_blocks().export(tmp_path / "ell.obj")
    b, st = _alone({"path": str(tmp_path), "scale": 1.0}, "ell", 0.5, collision=mode)
    T, (lo, hi) = st.objects[0].pose, st.objects[0].asset.mesh.bounds  # body frame: the centre of mass
    notch = T[:3, :3] @ np.array([lo[0] + 0.008, (lo[1] + hi[1]) / 2, lo[2]]) + T[:3, 3]
    hit = b.world.client.rayTest([notch[0], notch[1], 0.2], [notch[0], notch[1], -0.1])[0]
    assert hit[0] == st.objects[0].key
    if mode == "exact":
        assert hit[3][2] == pytest.approx(notch[2] + 0.01, abs=3e-4)  # the parts are inset by pybullet's 1 mm margin
    else:
        assert hit[3][2] > notch[2] + 0.015
    assert b.info().params["collision"] == mode
    b.close()


def test_gripper_params_are_recorded_and_checked():
    b, _ = _alone({"set": "primitives"}, "box_30x40x60", 0.5)
    params = b.info().params
    assert params["finger_friction_anchor"] is True and params["collision"] == "decomposition"
    assert params["arm_accel_m_s2"] == 5.0
    assert params["model_verdict"] is True
    b.close()
    for bad in ({"collision": "exactly"}, {"finger_friction_anchor": "maybe"}):
        with pytest.raises(ValidationError, match=next(iter(bad))):
            make_backend(make_protocol(count=1, backend={"execution": "dynamic", "params": bad}))


def test_the_arm_ramps_its_speed_within_its_acceleration_limit():
    dt = 1.0 / 240.0
    f = path_fractions(0.15, 0.5, 5.0, dt)
    s = np.concatenate([[0.0], f * 0.15])
    v = np.diff(s) / dt
    assert f[-1] == 1.0 and (np.diff(s) >= 0).all()
    assert len(f) == 96  # 0.1 s up to 0.5 m/s over 2.5 cm, 0.2 s at speed, 0.1 s down
    assert v.max() == pytest.approx(0.5, abs=1e-9) and np.abs(np.diff(v) / dt).max() <= 5.0 * (1 + 1e-6)
    short = np.diff(np.concatenate([[0.0], path_fractions(0.01, 0.5, 5.0, dt)])) * 0.01 / dt
    assert short.max() < 0.23  # a 1 cm move never reaches the speed: accelerate half way, brake
    assert np.allclose(path_fractions(0.15, 0.5, None, dt), np.arange(1, 73) / 72)  # no limit: constant speed


def _lift_200g_box(mu, gripper=None, **params):
    objects = {"set": "primitives", "names": ["box_30x40x60"], "density_kg_m3": 0.2 / (0.03 * 0.04 * 0.06)}
    b, st = _alone(objects, "box_30x40x60", mu, gripper=gripper, **params)
    assert st.objects[0].asset.mass_kg == pytest.approx(0.2)
    out = b.execute(Grasp3D(st.objects[0].pose[:3, 3].copy(), ACROSS, DOWN, 0.05))
    b.close()
    return out.success


def test_a_held_box_slips_exactly_when_coulomb_friction_says():
    """20 N jaws hold 2 mu 20 N; lifting 200 g at 5 m/s^2 needs 0.2 (9.81 + 5) = 2.96 N: mu = 0.1 (4 N)
    and mu = 0.075 (3 N) hold, mu = 0.05 does not (2 N). Without the acceleration limit the palm jerks
    and mu = 0.075 slips (with 5 mm fingertips mu = 0.1 slipped too)."""
    assert _lift_200g_box(0.1)
    assert _lift_200g_box(0.075)
    assert not _lift_200g_box(0.05)
    assert not _lift_200g_box(0.075, arm_accel_m_s2=None)
