"""gripper.clip_to_table: the cell stops a too-deep approach above the table (off by default)."""

import numpy as np
import pytest

from benchbin.backends import make_backend
from benchbin.grasping.table_clip import clip_to_table
from benchbin.gripper_geometry import GripperGeometry
from benchbin.objects import open_object_set
from benchbin.protocol.schema import GripperSpec
from benchbin.protocol.resolve import protocol_hash
from benchbin.sim.camera import sample_camera
from benchbin.sim.heap import HeapSpec
from benchbin.types import Grasp3D
from builders import make_protocol

DOWN = np.array([0.0, 0.0, -1.0])


def test_clip_raises_the_fingertips_to_the_offset_and_keeps_the_rest():
    spec = GripperSpec()
    tilt = np.array([np.sin(0.3), 0.0, -np.cos(0.3)])
    for approach in (DOWN, tilt):
        g = Grasp3D(np.array([0.01, 0.02, 0.001]), np.array([0.0, 1.0, 0.0]), approach, 0.04)
        out, moved = clip_to_table(g, spec)
        low = GripperGeometry.of(spec).lowest_tip_z(out.frame(), out.width_m)
        assert low == pytest.approx(spec.table_offset_m, abs=1e-6) and low >= spec.table_offset_m
        assert moved > 0 and np.allclose(out.center, g.center - approach * moved)
        assert np.allclose(out.axis, g.axis) and out.width_m == g.width_m
        again, moved2 = clip_to_table(out, spec)  # already above: unchanged
        assert moved2 == 0.0 and again is out


QUASI_STATIC = {"backend": {"execution": "quasi_static"}}


def test_option_is_off_by_default_and_in_the_hash():
    assert make_protocol(QUASI_STATIC, count=1).gripper.clip_to_table is None
    assert make_protocol(QUASI_STATIC, count=1).model_dump()["gripper"]["clip_to_table"] is None
    off = make_protocol(QUASI_STATIC, count=1, gripper={"clip_to_table": False})
    on = make_protocol(QUASI_STATIC, count=1, gripper={"clip_to_table": True})
    assert protocol_hash(off) != protocol_hash(on)


@pytest.mark.parametrize("execution", ["quasi_static", "dynamic"])
def test_a_too_deep_grasp_collides_unless_the_cell_clips_it(execution):
    prims = open_object_set(make_protocol(count=1, backend={"execution": execution}).objects)
    outcomes = {}
    for clip in (None, True):
        b = make_backend(make_protocol(count=1, backend={"execution": execution}, gripper={"clip_to_table": clip}))
        cam = sample_camera(b.protocol.camera, np.random.default_rng(0))
        heap = HeapSpec(0, ["box_30x40x60"], [np.zeros(2)], [np.array([0, 0, 0, 1.0])], 0.6, cam)
        b.reset(heap, [prims.asset("box_30x40x60")])
        x = b.state().objects[0].pose[:3, 3]
        # planned 2 mm above the table: the fingertips (finger_tip_beyond_m past the centre) end inside it
        outcomes[clip] = b.execute(Grasp3D(np.array([x[0], x[1], 0.002]), np.array([1.0, 0, 0]), DOWN, 0.05))
        b.close()
    plain, clipped, spec = outcomes[None], outcomes[True], GripperSpec()
    assert "clipped_to_table_m" not in plain.info and clipped.info["clipped_to_table_m"] == pytest.approx(
        spec.finger_tip_beyond_m + spec.table_offset_m - 0.002, abs=1e-5
    )
    if execution == "quasi_static":
        assert plain.reason == "collision" and clipped.reason != "collision"
    else:  # the recorded verdict judges the grasp that was executed: the clipped one
        assert plain.info["quasi_static"]["reason"] == "collision"
        assert clipped.info["quasi_static"]["reason"] != "collision"


def test_the_vectorised_raise_matches_the_collision_checks_fingertips():
    """raise_above_table's closed-form lowest corner against GripperGeometry.lowest_tip_z, grasp by
    grasp, on a tilted approach: raised grasps end exactly at the offset, the others stay put above it."""
    from benchbin.grasping.table_clip import raise_above_table

    spec, rng = GripperSpec(), np.random.default_rng(0)
    z = np.array([0.1, -0.05, -1.0])
    z /= np.linalg.norm(z)
    centers = rng.uniform([-0.05, -0.05, 0.0], [0.05, 0.05, 0.03], (300, 3))
    axes = rng.normal(size=(300, 3))
    axes -= (axes @ z)[:, None] * z
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    raised, back = raise_above_table(centers, axes, z, 0.04, spec)
    assert 0 < (back > 0).sum() < 300  # some end too low, some do not
    for c, a, r, m in zip(centers, axes, raised, back):
        low = GripperGeometry.of(spec).lowest_tip_z(Grasp3D(r, a, z, 0.04).frame(), 0.04)
        if m > 0:
            assert low == pytest.approx(spec.table_offset_m, abs=1e-6) and low >= spec.table_offset_m
            assert np.allclose(r, c - z * m)
        else:
            assert low >= spec.table_offset_m and np.array_equal(r, c)
