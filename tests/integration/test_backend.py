import numpy as np
import pytest

from benchbin.backends import make_backend
from benchbin.objects import open_object_set
from benchbin.sim.camera import sample_camera
from benchbin.sim.heap import HeapSpec, sample_heap
from benchbin.types import Grasp3D
from builders import make_protocol


@pytest.fixture(scope="module")
def prims():
    p = make_protocol(count=4)
    return open_object_set(p.objects)


def _single(backend, objs, name, seed=0):
    p = backend.protocol
    cam = sample_camera(p.camera, np.random.default_rng(seed))
    heap = HeapSpec(seed, [name], [np.zeros(2)], [np.array([0, 0, 0, 1.0])], 0.5, cam)
    return backend.reset(heap, [objs.asset(name)])


def test_same_seed_same_heap(prims):
    p = make_protocol(count=4)
    names = prims.valid_names()
    b1, b2 = make_backend(p), make_backend(p)
    heap = sample_heap(p, p.conditions[0], names, 5)
    assets = [prims.asset(n) for n in heap.objects]
    o1 = b1.reset(heap, assets)
    other = sample_heap(p, p.conditions[0], names, 6)
    b2.reset(other, [prims.asset(n) for n in other.objects])  # history must not matter
    o2 = b2.reset(heap, assets)
    s1, s2 = b1.state(), b2.state()
    assert [o.name for o in s1.objects] == [o.name for o in s2.objects]
    for a, b in zip(s1.objects, s2.objects):
        assert np.allclose(a.pose, b.pose, atol=1e-9)
    assert np.array_equal(o1.depth, o2.depth)
    assert b1.stats["max_penetration_m"] < 0.002
    b1.close()
    b2.close()


def test_observation_contract(prims):
    p = make_protocol(count=4)
    b = make_backend(p)
    heap = sample_heap(p, p.conditions[0], prims.valid_names(), 3)
    obs = b.reset(heap, [prims.asset(n) for n in heap.objects])
    assert obs.depth.shape == (480, 640) and obs.depth.dtype == np.float32
    assert obs.segmask.dtype == bool and obs.segmask.any()
    assert (obs.depth > 0).all()  # the table fills the view
    assert obs.depth[obs.segmask].mean() < obs.depth[~obs.segmask].mean()  # objects are nearer
    assert np.allclose(obs.camera_pose, heap.camera.pose)
    assert b.num_objects() <= 4
    info = b.info()
    assert info.name == "pybullet" and "embree" in info.renderer
    b.close()


def _top_grasp(backend, axis):
    st = backend.state().objects[0]
    lo, hi = backend.world.client.getAABB(st.key)
    return Grasp3D(
        np.array([st.pose[0, 3], st.pose[1, 3], hi[2] - 0.015]),
        np.asarray(axis, float),
        np.array([0.0, 0.0, -1.0]),
        0.05,
    )


def test_dynamic_grasp_lifts_a_box(prims):
    b = make_backend(make_protocol(count=4))
    _single(b, prims, "box_30x40x60")
    g = _top_grasp(b, [1, 0, 0])  # across the 30 mm side
    out = b.execute(g)
    assert out.success and out.reason == "success" and out.n_lifted == 1
    assert b.num_objects() == 0
    b.close()


def test_dynamic_grasp_outcomes(prims):
    b = make_backend(make_protocol(count=4))
    _single(b, prims, "box_30x40x60")
    g = _top_grasp(b, [1, 0, 0])
    miss = Grasp3D(g.center + np.array([0.15, 0.0, 0.0]), g.axis, g.approach, 0.05)
    out = b.execute(miss)
    assert not out.success and out.reason == "missed" and b.num_objects() == 1
    wide = b.execute(Grasp3D(g.center, g.axis, g.approach, 0.08))
    assert wide.reason == "invalid_grasp" and "width" in wide.info["detail"]
    nan = b.execute(Grasp3D(g.center * np.nan, g.axis, g.approach, 0.05))
    assert nan.reason == "invalid_grasp"
    up = b.execute(Grasp3D(g.center, g.axis, -g.approach, 0.05))
    assert up.reason == "invalid_grasp"
    inside = b.execute(Grasp3D(g.center - np.array([0, 0, 0.08]), g.axis, g.approach, 0.05))
    assert inside.reason in ("collision", "missed", "slipped") and not inside.success
    b.close()


def test_objects_beyond_workspace_are_removed(prims):
    p = make_protocol(count=4, sim={"workspace_radius_m": 0.05, "planar_range_m": 0.1})
    b = make_backend(p)
    heap = sample_heap(p, p.conditions[0], prims.valid_names(), 1)
    b.reset(heap, [prims.asset(n) for n in heap.objects])
    assert b.stats["removed_initial"] >= 1
    for uid in b.world.bodies:
        assert b.world.planar_distance(uid) <= 0.05
    b.close()


URDF = """<robot name="mug">
  <link name="body">
    <inertial><origin xyz="0.01 0.0 0.005" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="part.obj" scale="0.001 0.001 0.001"/></geometry></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="part.obj" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
</robot>
"""


def test_urdf_object_used_as_it_is_renders_where_it_collides(tmp_path):
    import trimesh

    from benchbin.protocol.schema import ObjectsSpec

    box = trimesh.creation.box(extents=[30, 40, 50])  # millimetres, scaled by the URDF
    box.apply_translation([5, -3, 2])  # mesh origin off the centre, inertial origin elsewhere again
    box.export(tmp_path / "part.obj")
    (tmp_path / "mug.urdf").write_text(URDF)
    objs = open_object_set(ObjectsSpec(path=str(tmp_path), scale=1.0))
    assert objs.valid_names() == ["mug"]
    asset = objs.asset("mug")
    assert asset.urdf_path is not None and np.allclose(sorted(asset.mesh.extents), [0.03, 0.04, 0.05])
    b = make_backend(make_protocol(count=4))
    cam = sample_camera(b.protocol.camera, np.random.default_rng(0))
    heap = HeapSpec(0, ["mug"], [np.array([0.02, 0.01])], [np.array([0.3, 0.1, 0.0, 0.95])], 0.5, cam)
    b.reset(heap, [asset])
    st = b.state().objects[0]
    world_verts = asset.mesh.vertices @ st.pose[:3, :3].T + st.pose[:3, 3]
    lo, hi = b.world.client.getAABB(st.key)
    # pybullet pads AABBs by its collision margin (a few mm, the same on every side)
    centre_render = (world_verts.min(axis=0) + world_verts.max(axis=0)) / 2
    assert np.allclose(centre_render, (np.array(lo) + np.array(hi)) / 2, atol=1e-3)
    assert np.allclose(np.ptp(world_verts, axis=0), np.array(hi) - np.array(lo), atol=0.01)
    assert world_verts[:, 2].min() == pytest.approx(0.0, abs=0.002)  # resting on the table
    b.close()
