"""The backend conformance suite: what every benchbin backend must do, as plain checks.

``check_backend(name)`` runs them all on the registered backend ``name`` and raises AssertionError
naming the first check that fails and why; a third-party backend's own tests call it::

    from benchbin.testing import check_backend

    def test_my_backend_conforms():
        check_backend("mybackend", params={"port": 9000})

Each check builds its backend from a small protocol of ``primitives`` objects (160x120 depth images,
the protocol's other defaults) and closes it. A check that needs full state (``grants_state``) is
skipped, with the reason, for a backend that does not grant it. benchbin's own suite
(tests/test_backend_conformance.py) runs every check on every registered backend, skipping backends
that set ``requires_external`` (a server or hardware it cannot start), whose params have no
defaults, or whose engine is not installed (``skip_reason``).
"""

from __future__ import annotations

import gc
import os
from collections.abc import Callable

import numpy as np

from ..backends import make_backend
from ..backends.base import Backend, BackendConfig, BackendInfo, SceneState
from ..errors import MissingDependencyError
from ..objects import open_object_set
from ..protocol.schema import Protocol
from ..sim.camera import sample_camera
from ..sim.heap import HeapSpec, sample_heap
from ..types import CameraIntrinsics, Grasp3D, Observation, Outcome

BOX = "box_30x40x60"  # primitives: 30 x 40 mm across, 60 mm tall (stands on its 30 x 40 face)
OUTCOME_REASONS = {
    "success",
    "missed",
    "slipped",
    "collision",
    "invalid_grasp",
    "epsilon_below_threshold",
    "load_not_held",
}
LEAK_RESETS = 100
LEAK_WARMUP = 10
LEAK_RSS_MB = 25.0  # resident memory growth allowed over LEAK_RESETS resets after the warm-up (a kept PhysX
# scene of one object is about 1.4 MB; a clean SAPIEN or pybullet backend grows < 1 MB)


class Skip(Exception):
    """A check that does not apply to this backend (the message says why)."""


class Harness:
    """Makes small protocols and heaps for one backend."""

    def __init__(self, name: str, params: dict | None = None):
        self.name = name
        self.params = dict(params or {})
        self.objects = open_object_set(self.protocol().objects)
        self._open: list[Backend] = []

    def protocol(self, execution: str = "dynamic", **sections) -> Protocol:
        spec = {
            "benchbin": 2,
            "name": "conformance",
            "seed": 3,
            "objects": {"set": "primitives"},
            "backend": {"name": self.name, "execution": execution, "params": self.params},
            "camera": {"width_px": 160, "height_px": 120, "focal_px": [130.0, 132.5]},
            "conditions": [{"name": "c", "heap": {"count": 3}, "trials": 1}],
            "policies": ["random"],
        }
        spec.update(sections)
        return Protocol.model_validate(spec)

    def backend(self, execution: str = "dynamic", **sections) -> Backend:
        b = make_backend(self.protocol(execution, **sections))
        self._open.append(b)
        return b

    def heap(self, protocol: Protocol, seed: int) -> tuple[HeapSpec, list]:
        heap = sample_heap(protocol, protocol.conditions[0], self.objects.valid_names(), seed)
        return heap, [self.objects.asset(n) for n in heap.objects]

    def placed(self, protocol: Protocol, names: list[str], xys: list, seed: int = 0) -> tuple[HeapSpec, list]:
        """A heap of the named objects dropped upright at the given planar positions."""
        cam = sample_camera(protocol.camera, np.random.default_rng(seed))
        heap = HeapSpec(
            seed,
            list(names),
            [np.asarray(xy, dtype=float) for xy in xys],
            [np.array([0.0, 0.0, 0.0, 1.0]) for _ in names],
            0.5,
            cam,
        )
        return heap, [self.objects.asset(n) for n in names]

    def close(self) -> None:
        while self._open:
            self._open.pop().close()


def _world_points(obs: Observation, mask: np.ndarray) -> np.ndarray:
    pts = obs.intrinsics.deproject(obs.depth)[mask]
    return pts @ obs.camera_pose[:3, :3].T + obs.camera_pose[:3, 3]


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
    from .. import registry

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
    pts = _world_points(obs, obs.segmask & (obs.depth > 0))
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


def check_depth_matches_state(h: Harness) -> None:
    """Deprojected heap pixels lie on the objects' surfaces at their state poses, the rest on the table."""
    import trimesh

    b = h.backend(noise={"enabled": False})
    if not type(b).grants_state:
        raise Skip(f"backend {h.name!r} does not grant state")
    heap, assets = h.heap(b.protocol, 2)
    obs = b.reset(heap, assets)
    rng = np.random.default_rng(0)
    heap_pts = _world_points(obs, obs.segmask & (obs.depth > 0))
    assert len(heap_pts) > 0, "no heap pixel in view"
    heap_pts = heap_pts[rng.choice(len(heap_pts), size=min(300, len(heap_pts)), replace=False)]
    dist = np.full(len(heap_pts), np.inf)
    for o in b.state().objects:
        mesh = o.asset.mesh.copy()
        mesh.apply_transform(o.pose)
        _, d, _ = trimesh.proximity.closest_point(mesh, heap_pts)
        dist = np.minimum(dist, d)
    assert dist.max() < 1e-3, f"a heap pixel lies {1000 * dist.max():.2f} mm from every object's surface"
    table_pts = _world_points(obs, ~obs.segmask & (obs.depth > 0))
    assert np.abs(table_pts[:, 2] - b.state().table_z).max() < 1e-3, "a table pixel is off the table plane"


def _rss_mb() -> float | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _threads_and_fds() -> tuple[int, int] | None:
    try:
        return len(os.listdir("/proc/self/task")), len(os.listdir("/proc/self/fd"))
    except OSError:
        return None


def check_resets_do_not_leak(h: Harness) -> None:
    """``LEAK_RESETS`` resets of one backend leave no engine instances, threads, file descriptors
    or memory behind (resident memory grows less than ``LEAK_RSS_MB``)."""
    b = h.backend()
    heaps = [h.placed(b.protocol, [BOX], [(0.01 * (i % 5), 0.0)], seed=i) for i in range(LEAK_WARMUP + LEAK_RESETS)]
    for heap, assets in heaps[:LEAK_WARMUP]:
        b.reset(heap, assets)
    gc.collect()
    rss0, handles0, objects0 = _rss_mb(), _threads_and_fds(), len(gc.get_objects())
    for heap, assets in heaps[LEAK_WARMUP:]:
        b.reset(heap, assets)
    gc.collect()
    rss1, handles1, objects1 = _rss_mb(), _threads_and_fds(), len(gc.get_objects())
    if handles0 is not None:
        assert handles1 == handles0, (
            f"(threads, open files) went from {handles0} to {handles1} over {LEAK_RESETS} resets"
        )
    assert objects1 - objects0 < LEAK_RESETS, (
        f"{objects1 - objects0} more live Python objects after {LEAK_RESETS} resets"
    )
    if rss0 is not None:
        assert rss1 - rss0 < LEAK_RSS_MB, f"resident memory grew {rss1 - rss0:.1f} MB over {LEAK_RESETS} resets"


def check_views(h: Harness) -> None:
    """``camera.views``: every observation carries each view (depth, intrinsics, pose), primary first,
    the primary being the observation's own image."""
    views = [{"distance_m": 0.7, "polar_deg": 0.0}, {"distance_m": 0.6, "polar_deg": 30.0, "azimuth_deg": 120.0}]
    b = h.backend(camera={**h.protocol().camera.model_dump(exclude_none=True), "views": views})
    heap, assets = h.heap(b.protocol, 2)
    assert heap.views is not None and len(heap.views) == 2, "the heap spec does not hold the protocol's views"
    for where, obs in (("reset()", b.reset(heap, assets)), ("observe()", b.observe())):
        got = obs.all_views()
        assert len(got) == 2, f"{where}: {len(got)} views, the protocol asks for 2"
        assert got[0].depth is obs.depth or np.array_equal(got[0].depth, obs.depth), (
            f"{where}: the first view is not the observation's own image"
        )
        for i, (v, spec) in enumerate(zip(got, heap.views)):
            assert v.camera_pose is not None and np.allclose(v.camera_pose, spec.pose, atol=1e-9), (
                f"{where}: view {i} is not at the heap spec's pose"
            )
            shape = (v.intrinsics.height, v.intrinsics.width)
            assert v.depth.shape == shape and v.depth.dtype == np.float32, (
                f"{where}: view {i} depth is not {shape} float32"
            )
            assert np.isfinite(v.depth).all() and (v.depth > 0).mean() > 0.5, f"{where}: view {i} sees no table"


def check_bin(h: Harness) -> None:
    """``sim.bin``: the walls stand where the protocol puts them, in the depth image (not the segmask)
    and in the world (an object dropped against a wall stays inside)."""
    from ..sim.bins import bin_walls

    spec = {"inner_size_m": [0.16, 0.12], "wall_height_m": 0.08, "pose": {"xy_m": [0.01, -0.01], "yaw_deg": 10.0}}
    b = h.backend(
        sim={"bin": spec},
        noise={"enabled": False},
        camera={**h.protocol().camera.model_dump(exclude_none=True), "views": [{"distance_m": 0.6, "polar_deg": 0.0}]},
    )
    walls = bin_walls(b.protocol.sim.bin)
    inner = walls[2].pose()  # the +x wall's frame: a box dropped 3 cm inside it, falling against it
    drop = (inner @ np.array([-0.0325, 0.0, 0.0, 1.0]))[:2]
    heap, assets = h.placed(b.protocol, [BOX], [drop])
    from ..sim.views import fixed_views

    heap.views = fixed_views(b.protocol.camera, b.protocol.sim, heap.camera.intrinsics)
    heap.camera = heap.views[0]
    obs = b.reset(heap, assets)
    assert b.num_objects() == 1, "the box dropped inside the bin left it"
    T = np.linalg.inv(obs.camera_pose)
    for w in walls:
        top = T[:3, :3] @ (w.center + np.array([0.0, 0.0, w.half[2]])) + T[:3, 3]
        u, v = (int(round(x)) for x in obs.intrinsics.project(top[None])[0])
        assert abs(float(obs.depth[v, u]) - top[2]) < 0.002, (
            f"{w.name}: depth {obs.depth[v, u]:.3f} m where its top is {top[2]:.3f} m from the camera"
        )
        assert obs.segmask is None or not obs.segmask[v, u], f"{w.name} is in the segmask"
    if type(b).grants_state:
        st = b.state()
        assert len(st.obstacles) == 4, f"state() lists {len(st.obstacles)} obstacles, the bin has 4 walls"
        R = np.linalg.inv(walls[2].pose())
        x = (R @ np.append(st.objects[0].pose[:3, 3], 1.0))[0]
        assert x < -walls[2].half[0], f"the box went into the +x wall ({x:.3f} m from its middle)"


BACKEND_CHECKS: dict[str, Callable[[Harness], None]] = {
    "contract": check_contract,
    "same_seed_same_heap": check_same_seed_same_heap,
    "workspace": check_workspace,
    "empty_grasp_missed": check_empty_grasp_missed,
    "box_grasp_succeeds": check_box_grasp_succeeds,
    "depth_matches_state": check_depth_matches_state,
    "resets_do_not_leak": check_resets_do_not_leak,
    "views": check_views,
    "bin": check_bin,
}


def skip_reason(name: str) -> str | None:
    """Why benchbin's own suite cannot run backend ``name`` here: it needs something outside this
    process (``requires_external``), params without defaults, or an engine that is not installed;
    None when it can."""
    from .. import registry

    cls = registry.backends.load(name)
    if getattr(cls, "requires_external", None):
        return f"backend {name!r} needs {cls.requires_external}"
    required = [f for f, info in cls.Config.model_fields.items() if info.is_required()]
    if required:
        return f"backend {name!r} needs backend.params {', '.join(required)}: call check_backend({name!r}, params=...)"
    try:
        cls.check_available()
    except MissingDependencyError as exc:
        return str(exc)
    return None


def run_check(name: str, check: str, params: dict | None = None) -> str | None:
    """Run one check on backend ``name``: None when it passed, the reason when it does not apply;
    AssertionError (``[name] check: why``) when it fails."""
    h = Harness(name, params)
    try:
        BACKEND_CHECKS[check](h)
    except Skip as exc:
        return str(exc)
    except AssertionError as exc:
        raise AssertionError(f"[{name}] {check}: {exc}") from None
    finally:
        h.close()
    return None


def check_backend(name: str, params: dict | None = None) -> dict[str, str]:
    """Run every conformance check on the registered backend ``name`` (with ``backend.params``
    ``params``). Returns {check: "ok" or "skipped: why"}; raises AssertionError on the first failure."""
    return {
        check: "ok" if (why := run_check(name, check, params)) is None else f"skipped: {why}"
        for check in BACKEND_CHECKS
    }
