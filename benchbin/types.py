"""The values that flow between backends, policies, the runner and the result store.

Conventions: SI units; the camera frame is OpenCV's (x right, y down, z forward along the optical
axis); pixel coordinates are (u, v) = (column, row); poses are 4x4 ``world_T_frame`` matrices.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from pydantic import ConfigDict

from .errors import IntrinsicsError


def intrinsics_problem(fx, fy, cx, cy, width, height) -> str | None:
    """What is wrong with these camera intrinsics (None: nothing): the focal lengths must be finite
    and > 0, width and height whole numbers > 0, the principal point finite and inside the image
    (0 <= cx <= width, 0 <= cy <= height)."""
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
            return f"{name} must be a whole number of pixels > 0, got {v!r}"
    for name, v in (("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
            return f"{name} must be a finite number, got {v!r}"
    if fx <= 0 or fy <= 0:
        return f"the focal lengths must be > 0, got fx={fx!r}, fy={fy!r}"
    if not (0 <= cx <= width and 0 <= cy <= height):
        return f"the principal point ({cx!r}, {cy!r}) is outside the {width}x{height} image"
    return None


@dataclass(frozen=True)
class CameraIntrinsics:
    """A pinhole depth camera: focal lengths ``fx``, ``fy`` and principal point ``cx``, ``cy`` in
    pixels, the image ``width`` x ``height``. The one intrinsics type: observations, heap manifests
    and the rig wire all carry it. A model that reads it from a file or the wire (pydantic) takes
    exactly these six keys, NaN and infinity refused; made or read, invalid values
    (``intrinsics_problem``) raise ValueError. The values are kept as given (not converted)."""

    __pydantic_config__ = ConfigDict(extra="forbid", allow_inf_nan=False)

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self):
        problem = intrinsics_problem(self.fx, self.fy, self.cx, self.cy, self.width, self.height)
        if problem:
            raise IntrinsicsError(f"camera intrinsics: {problem}")

    def to_dict(self) -> dict:
        return asdict(self)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(n, 3) camera-frame points to (n, 2) pixel (u, v)."""
        p = np.asarray(points_cam, dtype=float)
        return np.stack([self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy], axis=1)

    def deproject_pixel(self, u: float, v: float, depth: float) -> np.ndarray:
        return np.array([(u - self.cx) * depth / self.fx, (v - self.cy) * depth / self.fy, depth])

    def deproject(self, depth: np.ndarray) -> np.ndarray:
        """Depth image (H, W) to an (H, W, 3) camera-frame point image."""
        v, u = np.indices(depth.shape)
        return np.stack([(u - self.cx) * depth / self.fx, (v - self.cy) * depth / self.fy, depth], axis=-1)


@dataclass
class View:
    """One depth camera's image: depth in metres (0 = no return), its intrinsics and world_T_camera
    (None for images from elsewhere)."""

    depth: np.ndarray
    intrinsics: CameraIntrinsics
    camera_pose: np.ndarray | None = None


@dataclass
class Observation:
    """What a policy sees. ``depth`` in metres, 0 = no return. ``segmask``: bool (H, W) of the heap
    region or None. ``camera_pose`` (world_T_camera) is None for images from elsewhere. ``state`` is
    filled only for policies that declare ``needs_state`` on backends that grant it.

    ``depth``/``intrinsics``/``camera_pose`` are the primary view, the one a grasp's pixel refers
    to. ``views``, when a protocol asks for several cameras, holds every view, the primary first;
    single-view policies ignore it. ``all_views()`` gives the list either way."""

    depth: np.ndarray
    intrinsics: CameraIntrinsics
    camera_pose: np.ndarray | None = None
    segmask: np.ndarray | None = None
    state: Any = None
    info: dict = field(default_factory=dict)
    views: list[View] | None = None

    def all_views(self) -> list[View]:
        return list(self.views) if self.views else [View(self.depth, self.intrinsics, self.camera_pose)]


@dataclass(frozen=True)
class Grasp2D:
    """4-DOF image-space parallel-jaw grasp: centre pixel, in-plane axis angle, depth of the grasp
    centre from the camera, and the jaw opening. The approach is along the camera's optical axis."""

    center_px: tuple[float, float]
    angle_rad: float
    depth_m: float
    width_m: float

    def is_finite(self) -> bool:
        return all(math.isfinite(x) for x in (*self.center_px, self.angle_rad, self.depth_m, self.width_m))

    def to_3d(self, intrinsics: CameraIntrinsics, camera_pose: np.ndarray) -> "Grasp3D":
        c_cam = intrinsics.deproject_pixel(self.center_px[0], self.center_px[1], self.depth_m)
        axis_cam = np.array([math.cos(self.angle_rad), math.sin(self.angle_rad), 0.0])
        approach_cam = np.array([0.0, 0.0, 1.0])
        R = camera_pose[:3, :3]
        return Grasp3D(
            center=R @ c_cam + camera_pose[:3, 3],
            axis=R @ axis_cam,
            approach=R @ approach_cam,
            width_m=self.width_m,
        )

    def to_dict(self) -> dict:
        return {
            "center_px": [float(self.center_px[0]), float(self.center_px[1])],
            "angle_rad": float(self.angle_rad),
            "depth_m": float(self.depth_m),
            "width_m": float(self.width_m),
        }


@dataclass(frozen=True)
class Grasp3D:
    """A parallel-jaw grasp in the world frame: jaw centre, closing axis (unit), approach direction
    (unit, pointing from the gripper into the scene), opening width."""

    center: np.ndarray
    axis: np.ndarray
    approach: np.ndarray
    width_m: float

    def frame(self) -> np.ndarray:
        """world_T_gripper: x = closing axis, z = approach, y = z × x; origin at the jaw centre."""
        z = self.approach / np.linalg.norm(self.approach)
        x = self.axis - np.dot(self.axis, z) * z
        x = x / np.linalg.norm(x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, self.center
        return T

    def project(self, intrinsics: CameraIntrinsics, camera_pose: np.ndarray) -> Grasp2D:
        """The image-space grasp whose deprojection is this one (approach taken as the optical axis)."""
        R, t = camera_pose[:3, :3], camera_pose[:3, 3]
        c = R.T @ (self.center - t)
        a = R.T @ self.axis
        uv = intrinsics.project(c[None])[0]
        angle = math.atan2(a[1], a[0])
        return Grasp2D((float(uv[0]), float(uv[1])), angle, float(c[2]), float(self.width_m))


@dataclass
class GraspPlan:
    """A policy's answer: the grasp, its confidence q in [0, 1], and free-form info.
    ``plan_time_s`` is filled in by the harness, which times every call to ``plan``.
    ``info["candidates"]``, when a policy gives it, shows the grasps it weighed in replays: a mapping
    with ``center_px`` (n, 2) pixel (u, v), ``q`` (n,) scores in [0, 1] and optionally ``angle_rad``.

    ``grasp_world``, when given, is a full 6-DOF grasp in the world frame (VGN/GIGA-style planners
    approach from any direction, not only along the camera ray): the backend then executes it as
    it is, and ``grasp`` is its projection into the primary view (``Grasp3D.project``), kept for
    records and replays. Without it, the backend executes ``grasp`` deprojected along the ray."""

    grasp: Grasp2D
    q: float
    info: dict = field(default_factory=dict)
    plan_time_s: float | None = None
    grasp_world: Grasp3D | None = None

    @classmethod
    def from_world(
        cls, grasp: Grasp3D, q: float, intrinsics: CameraIntrinsics, camera_pose: np.ndarray, info: dict | None = None
    ) -> "GraspPlan":
        """A plan for a world-frame grasp, with its projection into the view as ``grasp``."""
        return cls(grasp.project(intrinsics, camera_pose), q, info or {}, grasp_world=grasp)

    def executed(self, intrinsics: CameraIntrinsics, camera_pose: np.ndarray) -> Grasp3D:
        """The world-frame grasp a backend executes for this plan."""
        if self.grasp_world is not None:
            return self.grasp_world
        return self.grasp.to_3d(intrinsics, camera_pose)

    def to_dict(self) -> dict:
        out = {**self.grasp.to_dict(), "q": float(self.q), "plan_time_s": self.plan_time_s}
        if self.grasp_world is not None:
            g = self.grasp_world
            out["world"] = {
                "center": [float(x) for x in g.center],
                "axis": [float(x) for x in g.axis],
                "approach": [float(x) for x in g.approach],
                "width_m": float(g.width_m),
            }
        return out


# Failure reasons an attempt can record. Backends add precise detail in Outcome.info.
REASONS = (
    "success",
    "no_grasp",  # the policy returned None
    "policy_error",  # the policy raised; message in AttemptRecord.error
    "invalid_grasp",  # NaN / negative depth / wider than the gripper
    "missed",  # the jaws closed on nothing
    "slipped",  # contact, but nothing came up with the gripper
    "collision",  # quasi-static: gripper collides with table or other objects on approach
    "epsilon_below_threshold",  # quasi-static: robust epsilon <= delta
    "load_not_held",  # quasi-static with quality.resistance: too few samples hold the object's load
)


@dataclass
class Outcome:
    success: bool
    reason: str
    n_lifted: int = 0
    lifted: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)


@dataclass
class AttemptRecord:
    run_key: str  # "<condition>/<trial>/<policy>"
    trial_uid: str
    condition: str
    trial: int
    policy: str
    attempt: int
    plan: dict | None
    q: float | None
    plan_time_s: float | None
    success: bool
    reason: str
    n_lifted: int
    objects_before: int
    objects_after: int
    exec_time_s: float
    error: str | None = None
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class TrialRecord:
    run_key: str
    trial_uid: str
    condition: str
    trial: int
    policy: str
    seed: int
    objects: list[str]
    n_objects_initial: int
    n_objects_remaining: int
    n_attempts: int
    n_successes: int
    stop_reason: str  # cleared | consecutive_failures | max_attempts | error
    wall_s: float
    error: str | None = None
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)
