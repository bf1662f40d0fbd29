"""The pybullet heap simulator: drop, settle, render (Embree), execute grasps."""

from __future__ import annotations

import math
import time
from importlib import metadata

import numpy as np

from ...errors import BackendError
from ...sim.heap import HeapSpec, sample_drop
from ...sim.noise import apply_noise
from ...sim.render import render_depth, table_depth
from ...transforms import invert
from ...types import Grasp3D, Observation, Outcome
from ..base import Backend, BackendInfo, ObjectState, SceneState
from .config import PybulletConfig
from .gripper import Gripper
from .world import World


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


class PybulletBackend(Backend):
    """``execution: dynamic``: a simulated YuMi gripper approaches, closes at 20 N and lifts; success
    means an object came up and is still held. ``execution: quasi_static``: the paper's wrench-space
    test (see benchbin.grasping)."""

    Config = PybulletConfig
    grants_state = True

    def __init__(self, protocol, config: PybulletConfig):
        super().__init__(protocol, config)
        self.world = World(config)
        self.gripper: Gripper | None = None
        self.heap: HeapSpec | None = None
        self.execution = protocol.backend.execution
        self.stats: dict = {}

    # -- episode ----------------------------------------------------------------------------------
    def reset(self, heap: HeapSpec, assets: list) -> Observation:
        self.heap = heap
        self.rng = np.random.default_rng([heap.seed, 0x0B5E])  # noise and re-drops
        self.world.reset(heap.friction)
        self.gripper = Gripper(self.world, self.protocol.gripper, self.config)
        t0 = time.perf_counter()
        steps = 0
        for asset, xy, quat in zip(assets, heap.drop_xy, heap.drop_quat):
            steps += self._drop(asset, xy, quat)
        removed = self.world.outside(self.protocol.sim.workspace_radius_m)
        for uid in removed:
            self.world.remove(uid)
        self.stats = {
            "settle_steps": steps,
            "settle_wall_s": time.perf_counter() - t0,
            "removed_initial": len(removed),
            "max_penetration_m": self.world.max_penetration(),
        }
        cam = heap.camera
        self._background = table_depth(cam.intrinsics, cam.pose, 0.0, self.config.table_half_extent_m)
        self._cam_T_world = invert(cam.pose)
        return self.observe()

    def _drop(self, asset, xy, quat) -> int:
        """Drop one object from h0 (or just above the heap, if the heap is taller) and settle."""
        z = max(self.protocol.sim.drop_height_m, self.world.heap_top() + asset.bounding_radius + 0.01)
        self.world.add(asset, [float(xy[0]), float(xy[1]), z], quat)
        steps, _ = self.world.settle()
        return steps

    def num_objects(self) -> int:
        return len(self.world.bodies)

    def object_names(self) -> list[str]:
        return [b.name for b in self.world.bodies.values()]

    # -- sensing ----------------------------------------------------------------------------------
    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """Noiseless depth and per-pixel body labels (-1 = table / nothing)."""
        cam = self.heap.camera
        meshes, uids = [], []
        for uid, body in self.world.bodies.items():
            T = self._cam_T_world @ self.world.pose(uid)
            meshes.append((body.vertices @ T[:3, :3].T + T[:3, 3], body.faces))
            uids.append(uid)
        depth, labels = render_depth(meshes, cam.intrinsics, self._background)
        lut = np.asarray(uids + [-1], dtype=np.int32)
        return depth, lut[labels]

    def observe(self) -> Observation:
        depth, labels = self.render()
        noisy = apply_noise(depth, self.protocol.noise, self.rng)
        cam = self.heap.camera
        return Observation(noisy, cam.intrinsics, cam.pose.copy(), labels >= 0,
                           info={"n_objects": self.num_objects()})

    def state(self) -> SceneState:
        cam = self.heap.camera
        objs = [ObjectState(uid, b.name, self.world.pose(uid), b.asset) for uid, b in self.world.bodies.items()]
        return SceneState(objs, self.heap.friction, cam.pose.copy(), cam.intrinsics, 0.0)

    # -- acting -----------------------------------------------------------------------------------
    def execute(self, grasp: Grasp3D) -> Outcome:
        problem = self._invalid(grasp)
        if problem:
            return Outcome(False, "invalid_grasp", info={"detail": problem})
        if self.execution == "quasi_static":
            from .quasi_static import execute_quasi_static

            return execute_quasi_static(self, grasp)
        return self._execute_dynamic(grasp)

    def _invalid(self, g: Grasp3D) -> str | None:
        vals = np.concatenate([g.center, g.axis, g.approach, [g.width_m]])
        if not np.isfinite(vals).all():
            return "grasp has NaN or infinite values"
        if g.width_m > self.protocol.gripper.max_width_m + 1e-9 or g.width_m < self.protocol.gripper.min_width_m:
            return f"width {g.width_m:.4f} m outside the gripper's [{self.protocol.gripper.min_width_m}, {self.protocol.gripper.max_width_m}] m"
        if np.linalg.norm(g.axis) < 1e-9 or np.linalg.norm(g.approach) < 1e-9:
            return "zero-length grasp axis or approach"
        if g.approach[2] >= 0:
            return "approach does not point down toward the table"
        return None

    def _execute_dynamic(self, g: Grasp3D) -> Outcome:
        try:
            return self._grasp_dynamic(g)
        finally:
            self.world.set_solver_iterations(self.config.solver_iterations)

    def _grasp_dynamic(self, g: Grasp3D) -> Outcome:
        spec, cfg, w = self.protocol.gripper, self.config, self.world
        T = g.frame()
        approach = T[:3, 2]
        start = T.copy()
        start[:3, 3] = T[:3, 3] - approach * spec.approach_m
        before = {uid: w.com_pose(uid)[0][2] for uid in w.bodies}
        grip = self.gripper
        grip.place(start, spec.max_width_m)
        if grip.overlaps(margin=1e-4):
            grip.park()
            return Outcome(False, "collision", info={"detail": "gripper overlaps the heap at the start of the approach"})
        grip.move_linear(start[:3, 3], T[:3, 3], spec.speed_m_s)
        w.set_solver_iterations(cfg.grasp_solver_iterations)  # fingers tunnel through objects at 10
        grip.close_fingers()
        n_close = int(math.ceil(cfg.close_max_s / cfg.time_step_s))
        for k in range(n_close):
            w.step()
            if k >= 12 and k % 4 == 0 and np.abs(grip.finger_state()[1]).max() < 1e-3:
                break
        touched = grip.touching()
        touched_names = sorted(w.bodies[u].name for u in touched if u in w.bodies)
        if not touched:
            gap = grip.gap()
            grip.park()
            self._after_attempt()
            return Outcome(False, "missed", info={"gap_m": gap})
        top = T[:3, 3] + np.array([0.0, 0.0, spec.lift_m])
        w.set_solver_iterations(cfg.lift_solver_iterations)
        grip.move_linear(T[:3, 3], top, spec.speed_m_s)
        w.step(int(round(spec.hold_s / cfg.time_step_s)))
        held = grip.touching()
        lifted = [uid for uid in w.bodies if w.com_pose(uid)[0][2] - before.get(uid, 0.0) >= cfg.lift_success_m]
        success = any(uid in held for uid in lifted)
        names = [w.bodies[u].name for u in lifted] if success else []
        gap = grip.gap()
        if success:
            for uid in lifted:
                w.remove(uid)
        grip.park()
        self._after_attempt()
        info = {"touched": touched_names, "gap_m": gap}
        return Outcome(success, "success" if success else "slipped", n_lifted=len(names), lifted=names, info=info)

    def _after_attempt(self) -> None:
        """Let the heap settle and re-drop objects that left the workspace."""
        self.world.set_solver_iterations(self.config.solver_iterations)
        self.world.set_sleeping(False)  # what rested on a removed object must fall
        self.world.settle()
        for uid in self.world.outside(self.protocol.sim.workspace_radius_m):
            asset = self.world.bodies[uid].asset
            self.world.remove(uid)
            xy, quat = sample_drop(self.protocol.sim, self.rng)
            self._drop(asset, xy, quat)

    # -- bookkeeping ------------------------------------------------------------------------------
    def info(self) -> BackendInfo:
        try:
            import embreex

            emb = getattr(embreex, "__version__", _version("embreex"))
        except ImportError as exc:
            raise BackendError(f"the Embree renderer is missing: {exc}") from exc
        return BackendInfo(
            name="pybullet",
            engine="Bullet (pybullet)",
            version=_version("pybullet"),
            renderer=f"embree ray casting (embreex {emb})",
            execution=self.execution,
            params=self.config.model_dump(),
        )

    def close(self) -> None:
        self.world.close()
