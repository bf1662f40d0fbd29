"""The supervisor's 4-DOF pose grasps, its verdict memo and its determinism."""

import numpy as np
import pytest

from benchbin.backends import make_backend
from benchbin.grasping.contacts import ContactConfig, jaw_contacts
from benchbin.grasping.mesh_sampler import SamplerConfig
from benchbin.grasping.planar_sampler import planar_directions, sample_planar_grasps
from benchbin.grasping.raycast import Raycaster
from benchbin.grasping.wrench import axis_in_cones
from benchbin.objects import open_object_set
from benchbin.policy import PolicyContext, make_policy
from benchbin.sim.heap import sample_heap
from builders import make_protocol
import trimesh


# the supervisor in the quasi-static cell
QUASI_STATIC = {"backend": {"name": "pybullet", "execution": "quasi_static"}, "policies": ["supervisor"]}


def test_planar_directions_lie_in_the_plane_and_the_cone():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(500, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    z = np.array([0.0, 0.0, 1.0])
    d, ok = planar_directions(n, z, 0.5, rng)
    assert ok.any() and not ok.all()
    assert np.abs(d[ok] @ z).max() < 1e-9
    assert np.allclose(np.linalg.norm(d[ok], axis=1), 1.0)
    cos_a = 1 / np.sqrt(1 + 0.25)
    assert (np.einsum("ij,ij->i", d[ok], n[ok]) >= cos_a - 1e-9).all()
    # a normal steeper than the cone's half-angle to the plane has no direction in it
    steep = np.array([[0.0, np.cos(np.radians(70)), np.sin(np.radians(70))]])
    assert not planar_directions(steep, z, 0.5, rng)[1][0]


def test_planar_grasps_on_a_box_are_antipodal_and_perpendicular_to_the_approach():
    box = trimesh.creation.box(extents=[0.03, 0.04, 0.02])
    caster = Raycaster(box)
    z = np.array([0.0, 0.0, -1.0])
    cfg, ccfg = SamplerConfig(), ContactConfig()
    c, a = sample_planar_grasps(box, caster, z, 0.05, cfg, ccfg, np.random.default_rng(1), max_grasps=40)
    assert len(c) >= 10
    assert np.abs(a @ z).max() < 1e-9
    con = jaw_contacts(caster, c, a, 0.05, ccfg, np.broadcast_to(z, a.shape))
    assert con.found.all()
    assert axis_in_cones(con.points[:, 0], con.normals[:, 0], con.points[:, 1], con.normals[:, 1], 0.5).all()
    # the box's 3 cm and 4 cm sides are the only ones a horizontal axis can close across
    sep = np.abs(con.points[:, 1] - con.points[:, 0])
    across = (np.abs(sep[:, 0] - 0.03) < 1e-4) | (np.abs(sep[:, 1] - 0.04) < 1e-4)
    assert across.mean() >= 0.9  # (a pad straddling an edge puts its centroid off the face)
    # same seed, same grasps
    c2, _ = sample_planar_grasps(box, caster, z, 0.05, cfg, ccfg, np.random.default_rng(1), max_grasps=40)
    assert np.array_equal(c, c2)


@pytest.fixture(scope="module")
def heap_backend():
    p = make_protocol(QUASI_STATIC, count=4)
    prims = open_object_set(p.objects)
    b = make_backend(p)
    heap = sample_heap(p, p.conditions[0], prims.valid_names(), 5)
    obs = b.reset(heap, [prims.asset(n) for n in heap.objects])
    yield p, b, obs
    b.close()


def test_pose_grasps_add_executable_candidates(heap_backend):
    p, b, obs = heap_backend
    ctx = PolicyContext.from_protocol(p)
    st = b.state()
    db_only = make_policy("supervisor", {"pose_grasps": 0}, ctx)
    both = make_policy("supervisor", {}, ctx)
    db_only.reset(0)
    both.reset(0)
    n_db = len(db_only.candidates(st))
    cands = both.candidates(st)
    pose = [g for g, r, _, source in cands if source.startswith("pose")]
    assert len(cands) == n_db + len(pose) and len(pose) > 0
    z = st.camera_pose[:3, 2]
    assert max(abs(float(g.axis @ z)) for g in pose) < 1e-9  # exactly 4-DOF executable
    assert all(r is not None for _, r, _, source in cands if source == "database")


def test_candidates_too_low_for_the_table_are_raised(heap_backend):
    """A grasp whose fingertips would end below the table plus table_offset_m (thin objects lying
    flat) is raised along its approach to clear it, and judged as raised; without the option it stays
    as it is and collides with the table."""
    from benchbin.gripper_geometry import GripperGeometry
    from benchbin.grasping.judge import judge_grasp

    p, b, obs = heap_backend
    ctx = PolicyContext.from_protocol(p)
    st = b.state()
    low, raised = make_policy("supervisor", {"raise_to_table": False}, ctx), make_policy("supervisor", {}, ctx)
    low.reset(0)
    raised.reset(0)
    a, c = low.candidates(st), raised.candidates(st)
    assert len(a) == len(c)
    moved = [(x, y) for x, y in zip(a, c) if y[3].endswith(" raised")]
    assert moved, "the heap has candidates the table stops"
    spec = p.gripper
    for (g0, _, _, s0), (g1, r1, _, s1) in moved:
        assert s1 == s0 + " raised" and r1 is None
        assert GripperGeometry.of(spec).lowest_tip_z(g0.frame(), g0.width_m) < spec.table_offset_m
        assert GripperGeometry.of(spec).lowest_tip_z(g1.frame(), g1.width_m) >= spec.table_offset_m
        assert np.allclose(np.cross(g1.center - g0.center, g0.approach), 0, atol=1e-9)  # moved along the approach
        j0 = judge_grasp(g0, st.objects, st.friction, spec, p.quality, st.table_z)
        assert j0.reason == "collision" and "table" in j0.info["collides_with"]
    for (g0, r0, _, s0), (g1, r1, _, s1) in zip(a, c):
        if not s1.endswith(" raised"):
            assert np.allclose(g0.center, g1.center) and r0 == r1 and s0 == s1


def test_supervisor_is_deterministic_and_reuses_verdicts(heap_backend, monkeypatch):
    p, b, obs = heap_backend
    ctx = PolicyContext.from_protocol(p)
    obs.state = b.state()
    plans = []
    for _ in range(2):
        sup = make_policy("supervisor", {}, ctx)
        sup.reset(42)
        plans.append(sup.plan(obs))
    assert plans[0] is not None and plans[0].grasp == plans[1].grasp
    # on an unchanged state a second call judges nothing new
    import benchbin_policies.supervisor.policy as mod

    calls = {"n": 0}
    real = mod.judge_grasp

    def counting(*a, **k):
        calls["n"] += 1
        return real(*a, **k)

    monkeypatch.setattr(mod, "judge_grasp", counting)
    sup = make_policy("supervisor", {}, ctx)
    sup.reset(7)
    first = sup.plan(obs)
    n_first = calls["n"]
    assert n_first >= 1
    sup.reset(7)  # a new trial forgets verdicts
    sup.plan(obs)
    assert calls["n"] == 2 * n_first
    calls["n"] = 0
    sup.rng = np.random.default_rng(7)  # same order of candidates, same trial, same state
    again = sup.plan(obs)
    assert again.grasp == first.grasp
    assert calls["n"] == 0  # every verdict came from the memo
