"""The fidelity bench's variants and the protocol they run in (``bench_fidelity``): physics
variants (pybullet backend params, and for some a gripper setting), model variants (protocol quality
overrides), the protocol of one supervisor condition, the object sets, a single object's heap and
the failure kinds."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from bench.experiments.foreign_meshes import make_folder
from benchbin.grasping.robust import QualityConfig
from benchbin.protocol.defaults import overlay
from benchbin.protocol.schema import Protocol
from benchbin.sim.camera import sample_camera
from benchbin.sim.heap import HeapSpec, sample_friction
from benchbin.transforms import random_quat


# physics variants (pybullet backend params, and for some a gripper setting). The fingertips reach
# 10 mm past the grasp centre by default since December 2026 (5 mm before); since 24 December 2026
# the table and bin walls are static rigid bodies (fixed multibodies before) and the close ends when
# the jaw gap stalls (when the joints reported under 1 mm/s before): every variant the README
# measured before keeps its settings (TIP5, TIP10 pin them), so its figures still reproduce;
# "default" is today's defaults, "tip10" those of early December 2026, "tip5" those before.
BULLET_2026 = {"static_maximal_coordinates": False, "close_stop": "joint_velocity"}  # until 24 December 2026
TIP5 = {"gripper": {"finger_tip_beyond_m": 0.005}, **BULLET_2026}
TIP10 = {"gripper": {"finger_tip_beyond_m": 0.01}, **BULLET_2026}
PHYSICS = {
    # "before" is the gripper as it was before this benchmark
    "before": {**TIP5, "finger_friction_anchor": False, "arm_accel_m_s2": None, "finger_pad_m": 0.0},
    "anchors": {**TIP5, "arm_accel_m_s2": None, "finger_pad_m": 0.0},  # + friction anchors on the fingers
    "flat": {**TIP5, "finger_pad_m": 0.0},  # + the arm's acceleration limit (the defaults until the finger pad)
    "tip5": {**TIP5},  # + the finger pad (finger_pad_m 0.004): the defaults until the 10 mm tips
    "default": {},  # the current defaults: the finger pad, fingertips 10 mm past the centre, a rigid-body table
    "step": {**TIP5, "arm_accel_m_s2": None},  # tip5 less the acceleration limit (also on SAPIEN)
    "exact": {**TIP5, "collision": "exact"},
    "flat+exact": {**TIP5, "collision": "exact", "finger_pad_m": 0.0},
    "exact+erp0.2": {**TIP5, "collision": "exact", "contact_erp": 0.2, "finger_pad_m": 0.0},
    "convex_hull": {**TIP5, "collision": "convex_hull", "finger_pad_m": 0.0},
    "close0.05": {**TIP5, "close_speed_m_s": 0.05, "close_max_s": 1.2, "finger_pad_m": 0.0},
    "iters150": {**TIP5, "grasp_solver_iterations": 150, "lift_solver_iterations": 150, "finger_pad_m": 0.0},
    "pad2": {**TIP5, "finger_pad_m": 0.002},  # a shallower pad
    # the pad's compound of boxes with the face set back 0.01 mm only: the flat face's geometry, the
    # pad's collision shapes (does Bullet grip differently with a compound finger?)
    "padtiny": {**TIP5, "finger_pad_m": 0.00001},
    # fingertips 10 mm past the grasp centre: the model's whole pad lies on the finger; a gripper
    # setting, so the model's collision checks (and quasi_static, datasets) change too. "tip10" is
    # the defaults of early December 2026 (10 mm tips, the table a fixed multibody, the joint-velocity
    # stop), kept for the README's commands that name it
    "tip10": {**TIP10},
    "rigid_table": {"close_stop": "joint_velocity"},  # today's defaults less the stall stop: the table's share
    "tip10+flat": {**TIP10, "finger_pad_m": 0.0},
    "tip10+pad2": {**TIP10, "finger_pad_m": 0.002},
}
# model variants (protocol quality overrides); paper2026: the judge's friction draws until 24 December 2026
MODELS = {
    "paper": {},
    "pad_tip": {"contacts": {"pad_tip_m": 0.005}},
    "resist": {"resistance": {}},
    "resist+pad_tip": {"resistance": {}, "contacts": {"pad_tip_m": 0.005}},
    "paper2026": {"uncertainty": dict(overlay(1)["quality"]["uncertainty"])},  # protocol version 1's draws
}
DELTA = QualityConfig().metric.threshold
EPS_BINS = [-1.0, 1e-9, 0.001, 0.002, 0.003, 0.005, 1.0]
MU_BINS = [0.0, 0.2, 0.35, 0.5, 0.7, 1.01]


BACKEND = {"name": "pybullet"}  # --backend


def protocol(objects: dict, params: dict, quality: dict | None = None, count: int = 1, **extra) -> Protocol:
    params = dict(params)
    if "gripper" in params:  # a physics variant may change the gripper (both judges see it)
        extra["gripper"] = params.pop("gripper")
    if BACKEND["name"] != "pybullet":  # how Bullet holds the table: no other engine has the setting
        params.pop("static_maximal_coordinates", None)
    return Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "fidelity",
            "objects": objects,
            "quality": quality or {},
            "backend": {"name": BACKEND["name"], "execution": "dynamic", "params": {"model_verdict": False, **params}},
            "conditions": [{"name": f"heap{count}", "heap": {"count": count}, "trials": 1}],
            "policies": ["supervisor"],
            **extra,
        }
    )


def object_sets(args) -> list[tuple[str, dict]]:
    foreign = make_folder(Path(tempfile.gettempdir()) / "benchbin_foreign_meshes")
    return [("random_urdfs test", {"set": "random_urdfs", "split": "test"}), ("foreign meshes", {"path": str(foreign)})]


def single_heap(p: Protocol, name: str, index: int, seed: int) -> HeapSpec:
    rng = np.random.default_rng([seed, index])
    friction = sample_friction(p.sim, rng)
    cam = sample_camera(p.camera, rng)
    return HeapSpec(seed * 1000 + index, [name], [np.zeros(2)], [random_quat(rng)], friction, cam)


def failure_kind(out) -> str:
    if out.success:
        return "lifted"
    if out.reason == "slipped":
        return "slipped, jaws closed fully" if out.info.get("gap_m", 1.0) < 0.001 else "slipped, jaws on the object"
    return out.reason


def pct(x) -> str:
    x = np.asarray(x, dtype=float)
    return f"{100 * x.mean():5.1f}% ({int(x.sum())}/{len(x)})" if len(x) else "   -   "


def rate(x) -> dict:
    """``pct``'s figure for the JSON: the share (None when there is nothing), the count and the total."""
    x = np.asarray(x, dtype=float)
    return {"rate": float(x.mean()) if len(x) else None, "n": int(x.sum()), "of": len(x)}
