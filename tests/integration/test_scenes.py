"""sim.scene (VGN's pile and packed) and camera.views (GIGA's side view, VGN's circle of views)."""

import math

import numpy as np
import pytest

from benchbin.backends import make_backend
from benchbin.backends.heap.overlap import overlap
from benchbin.errors import ProtocolError
from benchbin.objects import open_object_set
from benchbin.objects.scaled import scaled_asset
from benchbin.protocol.load import load_protocol
from benchbin.sim.heap import sample_heap
from benchbin.sim.scenes import PACKED_MAX_ATTEMPTS, outside_square
from builders import make_protocol


# pybullet's dynamic cell
CELL = {"backend": {"name": "pybullet", "execution": "dynamic"}}


@pytest.fixture(scope="module")
def prims():
    return open_object_set(make_protocol(CELL, count=5).objects)


def _build(p, prims, seed):
    heap = sample_heap(p, p.conditions[0], prims.valid_names(), seed)
    b = make_backend(p)
    obs = b.reset(heap, [prims.asset(n) for n in heap.objects])
    return b, heap, obs


def _poses(b):
    return [(o.name, o.pose.copy()) for o in b.state().objects]


def test_scene_specs_are_pure_and_follow_vgn(prims):
    names = prims.valid_names()
    pile, packed = (
        make_protocol(CELL, count=5, sim={"scene": "pile"}),
        make_protocol(CELL, count=5, sim={"scene": "packed"}),
    )
    h1, h2 = sample_heap(pile, pile.conditions[0], names, 7), sample_heap(pile, pile.conditions[0], names, 7)
    assert h1.objects == h2.objects and all(np.array_equal(a, b) for a, b in zip(h1.drop_xy, h2.drop_xy))
    assert len(h1.objects) == 5 and h1.scene == "pile" and h1.count is None
    assert all(0.8 <= s <= 1.0 for s in h1.scales)
    assert all(np.abs(xy).max() <= 0.05 for xy in h1.drop_xy)  # VGN: [s/3, 2s/3] of s = 0.30
    k = sample_heap(packed, packed.conditions[0], names, 7)
    assert k.count == 5 and len(k.objects) == PACKED_MAX_ATTEMPTS and all(0.7 <= s <= 0.9 for s in k.scales)
    assert all(np.abs(xy).max() <= 0.07 for xy in k.drop_xy)  # VGN: [0.08, 0.22]
    assert all(abs(q[0]) < 1e-12 and abs(q[1]) < 1e-12 for q in k.drop_quat)  # yaw only: upright
    other = sample_heap(packed, packed.conditions[0], names, 8)
    assert other.objects != k.objects or not np.allclose(other.drop_xy, k.drop_xy)


@pytest.mark.parametrize("scene", ["pile", "packed"])
def test_same_scene_twice_under_one_seed(prims, scene):
    p = make_protocol(CELL, count=5, sim={"scene": scene})
    b1, heap, o1 = _build(p, prims, 3)
    first = _poses(b1)
    other = sample_heap(p, p.conditions[0], prims.valid_names(), 4)
    b1.reset(other, [prims.asset(n) for n in other.objects])
    o2 = b1.reset(heap, [prims.asset(n) for n in heap.objects])  # history must not matter
    second = _poses(b1)
    assert [n for n, _ in first] == [n for n, _ in second] and len(first) >= 1
    for (_, a), (_, b) in zip(first, second):
        assert np.allclose(a, b, atol=1e-9)
    assert np.array_equal(o1.depth, o2.depth)
    # every object is inside VGN's workspace once the scene is built
    assert all(not outside_square(T[:3, 3], 0.30) for _, T in second)
    # the pile's box is gone: nothing static is left (no bin asked for)
    assert b1.state().obstacles == []
    b1.close()


@pytest.mark.parametrize("seed", [1, 2])
def test_packed_objects_stand_upright_apart(prims, seed):
    p = make_protocol(CELL, count=5, sim={"scene": "packed"})
    b, heap, _ = _build(p, prims, seed)
    objs = b.state().objects
    assert 1 <= len(objs) <= 5
    assert b.stats["placement_attempts"] <= PACKED_MAX_ATTEMPTS
    assert b.stats["placement_attempts"] == len(objs) + b.stats["placements_rejected"] + b.stats["removed_in_scene"]
    # placed upright (the sampled rotations are yaws); what stands on a flat face stays so (an
    # ellipsoid or capsule on its end may topple, as in VGN)
    flat = [o for o in objs if _flat(o.name)]
    for o in flat:
        assert math.degrees(math.acos(min(1.0, o.pose[2, 2]))) < 3.0, o.name  # body z stays vertical
    for i, a in enumerate(objs):
        for c in objs[i + 1 :]:
            assert not overlap(a.asset, a.pose, c.asset, c.pose, depth_m=0.001), (a.name, c.name)
    b.close()


def test_packed_rejects_a_placement_on_a_placed_object(prims):
    """Two attempts at the same spot: the second is rejected, the third (elsewhere) accepted."""
    p = make_protocol(CELL, count=3, sim={"scene": "packed"})
    heap = sample_heap(p, p.conditions[0], prims.valid_names(), 0)
    heap.objects = ["box_40x40x40"] * 3 + heap.objects[3:]
    heap.drop_xy = [np.zeros(2), np.array([0.01, 0.0]), np.array([0.0, 0.065])] + heap.drop_xy[3:]
    heap.count = 2
    b = make_backend(p)
    b.reset(heap, [prims.asset(n) for n in heap.objects])
    assert b.stats["placements_rejected"] == 1 and b.stats["placement_attempts"] == 3
    assert len(b.state().objects) == 2
    b.close()


def _flat(name):
    return name.split("/")[-1].startswith(("box_", "cylinder_", "ring_"))


@pytest.mark.parametrize("seed", [2, 3])
def test_packed_same_on_both_engines(prims, seed):
    """The same objects accepted in both engines (the overlap test is engine-independent); what
    stands on a flat face stands where it was placed in both (a toppling ellipsoid need not)."""
    pytest.importorskip("sapien")
    pb, _, _ = _build(make_protocol(CELL, count=5, sim={"scene": "packed"}), prims, seed)
    sp, _, _ = _build(make_protocol(CELL, count=5, backend={"name": "sapien"}, sim={"scene": "packed"}), prims, seed)
    a, b = _poses(pb), _poses(sp)
    assert [n for n, _ in a] == [n for n, _ in b]
    assert pb.stats["placements_rejected"] == sp.stats["placements_rejected"]
    compared = 0
    for (name, Ta), (_, Tb) in zip(a, b):
        if _flat(name):
            assert np.linalg.norm(Ta[:3, 3] - Tb[:3, 3]) < 0.003, name
            compared += 1
    assert compared >= 2
    pb.close()
    sp.close()


def test_scaled_asset_scales_everything(prims):
    a = prims.asset("box_40x40x40")
    s = scaled_asset(a, 0.8)
    assert s.name == a.name and np.allclose(s.mesh.extents, 0.8 * a.mesh.extents)
    assert s.mass_kg == pytest.approx(a.mass_kg * 0.512) and s.scale == pytest.approx(a.scale * 0.8)
    import trimesh

    part = trimesh.load(str(s.collision_files[0]), force="mesh")
    assert np.allclose(part.extents, 0.8 * trimesh.load(str(a.collision_files[0]), force="mesh").extents)
    assert scaled_asset(a, 1.0) is a
    with pytest.raises(ValueError):
        scaled_asset(a, 0.0)


def test_outside_square_is_vgns_cube():
    assert not outside_square([0.14, -0.14, 0.0], 0.30)
    assert outside_square([0.16, 0.0, 0.0], 0.30) and outside_square([0.0, -0.16, 0.0], 0.30)
    assert outside_square([0.0, 0.0, -0.06], 0.30) and outside_square([0.0, 0.0, 0.26], 0.30)


# -- views ---------------------------------------------------------------------------------------


def _looks_at(T, target):
    d = np.asarray(target) - T[:3, 3]
    return np.linalg.norm(np.cross(T[:3, 2], d / np.linalg.norm(d))) < 1e-9 and T[:3, 2] @ d > 0


def test_vgn_views_circle_the_workspace(prims):
    p = make_protocol(CELL, count=2, camera={"views": "vgn_multi", "focal_px": [540, 540]})
    b, heap, obs = _build(p, prims, 0)
    views = obs.all_views()
    assert len(views) == 6 and obs.views is not None
    assert views[0].depth is obs.depth and np.array_equal(views[0].camera_pose, obs.camera_pose)
    centre = np.array([0.0, 0.0, -0.05])  # VGN's origin: the workspace floor, 5 cm below its table
    azimuths = []
    for v in views:
        T = v.camera_pose
        assert _looks_at(T, centre)
        assert np.linalg.norm(T[:3, 3] - centre) == pytest.approx(0.6)  # r = 2 s
        rel = T[:3, 3] - centre
        assert math.degrees(math.acos(rel[2] / 0.6)) == pytest.approx(30.0)  # theta = pi / 6
        azimuths.append(math.degrees(math.atan2(rel[1], rel[0])) % 360)
        assert T[:3, 1] @ np.array([0, 0, 1.0]) < 0  # image down is world down: no view is upside down
        assert v.depth.shape == (480, 640) and v.intrinsics.fx == 540
    assert np.allclose(azimuths, [0, 60, 120, 180, 240, 300])
    # every view sees the heap, each with its own noise draw
    assert all((v.depth > 0).mean() > 0.5 for v in views)
    assert not np.array_equal(views[1].depth, views[2].depth)
    b.close()


def test_giga_side_view_and_custom_views(prims):
    p = make_protocol(CELL, count=2, camera={"views": "giga_side"}, sim={"workspace_size_m": 0.3})
    b, heap, obs = _build(p, prims, 0)
    (v,) = obs.all_views()
    T = v.camera_pose
    target = np.array([0.0, 0.0, 0.05])  # GIGA: s/3 above VGN's floor
    assert _looks_at(T, target) and np.linalg.norm(T[:3, 3] - target) == pytest.approx(0.6)
    assert T[0, 3] == pytest.approx(0.0, abs=1e-12) and T[1, 3] < 0  # phi = -90 deg: on the -y side
    assert math.degrees(math.acos((T[2, 3] - 0.05) / 0.6)) == pytest.approx(60.0)
    assert obs.segmask.any()
    b.close()
    custom = [
        {"distance_m": 0.5, "polar_deg": 0.0},
        {"distance_m": 0.7, "polar_deg": 45.0, "azimuth_deg": 90.0, "target_m": [0.02, 0.0, 0.0]},
    ]
    b2, _, obs2 = _build(make_protocol(CELL, count=2, camera={"views": custom}), prims, 0)
    v0, v1 = obs2.all_views()
    assert np.allclose(v0.camera_pose[:3, 3], [0, 0, 0.5]) and _looks_at(v0.camera_pose, [0, 0, 0])
    assert _looks_at(v1.camera_pose, [0.02, 0, 0]) and v1.camera_pose[1, 3] > 0.4
    assert obs2.depth[240, 320] == pytest.approx(0.5, abs=0.1)  # straight down from 0.5 m onto the heap or table
    b2.close()


def test_single_view_protocols_keep_one_view(prims):
    b, _, obs = _build(make_protocol(CELL, count=2), prims, 0)
    assert obs.views is None and len(obs.all_views()) == 1
    b.close()


def test_view_count_without_vgn_multi_is_an_error(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(
        "benchbin: 2\nname: t\nobjects: {set: primitives}\npolicies: [random]\n"
        "conditions: [{name: c, heap: {count: 2}, trials: 1}]\ncamera: {views: giga_side, view_count: 3}\n"
    )
    with pytest.raises(ProtocolError) as e:
        load_protocol(f)
    assert str(f) in str(e.value) and "camera" in str(e.value) and "view_count" in str(e.value)
    text = f.read_text()
    f.write_text(text.replace("camera: {views: giga_side, view_count: 3}", "sim: {scene: heap}"))
    with pytest.raises(ProtocolError) as e:
        load_protocol(f)
    assert "sim.scene" in str(e.value)
    # a bad named view and a bad pose: each error names its own branch only
    f.write_text(text.replace("camera: {views: giga_side, view_count: 3}", "camera: {views: side}"))
    with pytest.raises(ProtocolError) as e:
        load_protocol(f)
    assert "camera.views.named: Input should be 'giga_side' or 'vgn_multi' (got 'side')" in str(e.value)
    f.write_text(
        text.replace("camera: {views: giga_side, view_count: 3}", "camera: {views: [{distance_m: 0.5, polar_deg: 95}]}")
    )
    with pytest.raises(ProtocolError) as e:
        load_protocol(f)
    assert "camera.views.poses.0.polar_deg: Input should be less than 90 (got 95)" in str(e.value)


def test_a_packed_trial_records_the_objects_that_stand(cli, tmp_path):
    import json

    from conftest import write

    f = write(
        tmp_path / "packed.yaml",
        "benchbin: 2\nname: packed\nseed: 2\nobjects: {set: primitives}\n"
        "policies: [random]\nbackend: {name: pybullet, execution: quasi_static}\n"
        "conditions: [{name: c, heap: {count: 4}, trials: 1}]\nsim: {scene: packed}\n"
        "stop: {consecutive_failures: 1}\ncamera: {width_px: 160, height_px: 120, focal_px: [130, 130]}\n",
    )
    code, out, err = cli("run", f, "--out", tmp_path / "run", "--workers", "1", "--no-progress")
    assert code == 0, err
    (trial,) = [json.loads(line) for line in (tmp_path / "run" / "trials.jsonl").read_text().splitlines()]
    assert len(trial["objects"]) == trial["n_objects_initial"] <= 4  # not the 12 placement attempts
    assert trial["info"]["backend"]["placement_attempts"] <= 12
