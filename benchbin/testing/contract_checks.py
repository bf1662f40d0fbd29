"""The conformance checks of the backend contract itself: its classes and return types, the same
heap for the same seed, objects beyond the workspace leaving the heap, and the outcomes of a grasp
in empty space and of one through an isolated box.
"""

from __future__ import annotations

import numpy as np

from .. import registry
from ..backends.base import Backend, BackendConfig, BackendInfo, SceneState
from ..types import CameraIntrinsics, Grasp3D, Observation, Outcome
from .harness import BOX, Harness, world_points

OUTCOME_REASONS = {
    "success",
    "missed",
    "slipped",
    "collision",
    "invalid_grasp",
    "epsilon_below_threshold",
    "load_not_held",
}


def _check_observation(obs, where: str) -> None:
    assert isinstance(obs, Observation), f"{where} returned {type(obs).__name__}, expected Observation"
    assert isinstance(obs.intrinsics, CameraIntrinsics), f"{where}: intrinsics is {type(obs.intrinsics).__name__}"
    shape = (obs.intrinsics.height, obs.intrinsics.width)
    assert isinstance(obs.depth, np.ndarray) and obs.depth.shape == shape, (
        f"{where}: depth has shape {getattr(obs.depth, 'shape', None)}, the intrinsics say {shape}"
    )
    assert obs.depth.dtype == np.float32, f"{where}: depth is {obs.depth.dtype}, expected float32 metres"
    assert np.isfinite(obs.depth).all() and (obs.depth >= 0).all(), f"{where}: depth has NaN, inf or negative values"
    assert obs.camera_pose is not None and np.asarray(obs.camera_pose).shape == (4, 4), (
        f"{where}: camera_pose must be a 4x4 world_T_camera"
    )
    if obs.segmask is not None:
        assert obs.segmask.shape == shape and obs.segmask.dtype == bool, f"{where}: segmask must be a bool image"


def _check_outcome(out, where: str) -> None:
    assert isinstance(out, Outcome), f"{where} returned {type(out).__name__}, expected Outcome"
    assert isinstance(out.success, bool), f"{where}: success is {type(out.success).__name__}, expected bool"
    assert out.reason in OUTCOME_REASONS, f"{where}: reason {out.reason!r} is not one of {sorted(OUTCOME_REASONS)}"
    assert out.success == (out.reason == "success"), f"{where}: success={out.success} with reason {out.reason!r}"


def check_contract(h: Harness) -> None:
    """The contract's classes, methods and return types."""
    cls = registry.backends.load(h.name)
    assert isinstance(cls, type) and issubclass(cls, Backend), f"{h.name!r} is not a benchbin Backend class"
    assert issubclass(cls.Config, BackendConfig), f"{h.name!r}.Config is not a BackendConfig"
    b = h.backend()
    heap, assets = h.heap(b.protocol, 1)
    obs = b.reset(heap, assets)
    _check_observation(obs, "reset()")
    n = b.num_objects()
    assert isinstance(n, int) and 1 <= n <= len(assets), f"num_objects() = {n!r} after a heap of {len(assets)}"
    _check_observation(b.observe(), "observe()")
    info = b.info()
    assert isinstance(info, BackendInfo), f"info() returned {type(info).__name__}"
    assert info.name == h.name and info.execution == "dynamic", f"info() says {info.name!r}/{info.execution!r}"
    assert all(isinstance(getattr(info, f), str) and getattr(info, f) for f in ("engine", "version", "renderer")), (
        "info() needs engine, version and renderer strings"
    )
    if cls.grants_state:
        st = b.state()
        assert isinstance(st, SceneState) and len(st.objects) == n, "state() must list every object in the heap"
        for o in st.objects:
            R = np.asarray(o.pose)[:3, :3]
            assert np.allclose(R @ R.T, np.eye(3), atol=1e-5), f"state(): {o.name} pose is not a rigid transform"
    wide = b.execute(Grasp3D(np.array([0.0, 0.0, 0.03]), np.array([1.0, 0, 0]), np.array([0, 0, -1.0]), 0.5))
    _check_outcome(wide, "execute(a 0.5 m wide grasp)")
    assert wide.reason == "invalid_grasp", f"a grasp wider than the gripper gave {wide.reason!r}, not invalid_grasp"


def check_same_seed_same_heap(h: Harness) -> None:
    """The same heap spec gives the same objects, camera and image, whatever came before."""
    b1, b2 = h.backend(), h.backend()
    heap, assets = h.heap(b1.protocol, 5)
    other, other_assets = h.heap(b1.protocol, 6)
    o1 = b1.reset(heap, assets)
    b2.reset(other, other_assets)  # history must not matter
    o2 = b2.reset(heap, assets)
    assert np.array_equal(o1.camera_pose, heap.camera.pose) and o1.intrinsics == heap.camera.intrinsics, (
        "the observation's camera is not the heap spec's"
    )
    assert np.array_equal(o1.camera_pose, o2.camera_pose) and o1.intrinsics == o2.intrinsics, "camera differs"
    assert b1.num_objects() == b2.num_objects(), f"{b1.num_objects()} vs {b2.num_objects()} objects"
    if type(b1).grants_state:
        s1, s2 = b1.state(), b2.state()
        assert [o.name for o in s1.objects] == [o.name for o in s2.objects], "object lists differ"
        for a, b in zip(s1.objects, s2.objects):
            assert np.allclose(a.pose, b.pose, atol=1e-6), f"{a.name} rests elsewhere after another heap"
        assert s1.friction == s2.friction == heap.friction, "the friction is not the heap spec's"
    assert np.array_equal(o1.depth, o2.depth), "the same heap gave different depth images"


def check_workspace(h: Harness) -> None:
    """An object dropped beyond W leaves the heap."""
    b = h.backend()
    W = b.protocol.sim.workspace_radius_m
    heap, assets = h.placed(b.protocol, [BOX, "cylinder_r20_h40"], [(0.0, 0.0), (W + 0.15, 0.0)])
    b.reset(heap, assets)
    assert b.num_objects() == 1, f"{b.num_objects()} objects after dropping one inside and one {W + 0.15} m out"
    if type(b).grants_state:
        names = [o.name for o in b.state().objects]
        assert names == [h.objects.qualified(BOX)], f"the heap holds {names}"


def check_empty_grasp_missed(h: Harness) -> None:
    """A grasp in empty space is ``missed`` under both execution models and changes nothing."""
    for execution in ("dynamic", "quasi_static"):
        b = h.backend(execution)
        heap, assets = h.placed(b.protocol, [BOX], [(0.0, 0.0)])
        b.reset(heap, assets)
        out = b.execute(Grasp3D(np.array([0.12, 0.12, 0.02]), np.array([1.0, 0, 0]), np.array([0, 0, -1.0]), 0.05))
        _check_outcome(out, f"{execution}: execute(an empty-space grasp)")
        assert out.reason == "missed", f"{execution}: a grasp in empty space gave {out.reason!r}, not missed"
        assert "target" not in out.info, f"{execution}: a grasp in empty space names a target {out.info['target']!r}"
        assert b.num_objects() == 1, f"{execution}: {b.num_objects()} objects after a missed grasp"


def _box_grasp(obs: Observation) -> Grasp3D:
    """A top-down grasp through the centre of the one box in view, across its narrow side, from
    the image alone (the box is where the segmask is)."""
    pts = world_points(obs, obs.segmask & (obs.depth > 0))
    assert len(pts) > 20, f"the box covers {len(pts)} pixels of the segmask"
    top = pts[pts[:, 2] > pts[:, 2].max() - 0.003]
    centre = top[:, :2].mean(axis=0)
    evals, evecs = np.linalg.eigh(np.cov((top[:, :2] - centre).T))
    axis = np.r_[evecs[:, 0], 0.0]  # the narrow horizontal direction of the top face
    return Grasp3D(np.r_[centre, pts[:, 2].max() / 2], axis, np.array([0.0, 0.0, -1.0]), 0.05)


def check_box_grasp_succeeds(h: Harness) -> None:
    """A grasp through the centre of an isolated box succeeds under both execution models."""
    for execution in ("dynamic", "quasi_static"):
        b = h.backend(execution, noise={"enabled": False})
        heap, assets = h.placed(b.protocol, [BOX], [(0.0, 0.0)])
        obs = b.reset(heap, assets)
        assert obs.segmask is not None, "the observation needs a segmask for this check"
        out = b.execute(_box_grasp(obs))
        _check_outcome(out, f"{execution}: execute(a grasp through the box)")
        assert out.success, f"{execution}: a grasp through the centre of an isolated box gave {out.reason!r} {out.info}"
        # a backend that names the attempt's target (stop.failures_on: same_object) names the box
        assert out.info.get("target", assets[0].name) == assets[0].name, (
            f"{execution}: the grasp on the box names the target {out.info['target']!r}"
        )
        assert out.n_lifted == 1 and b.num_objects() == 0, f"{execution}: the box did not leave the heap"
