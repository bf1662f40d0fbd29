"""Per-episode camera sampling: a camera on a sphere around the table centre, looking at it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..transforms import rot_y, rot_z
from ..types import CameraIntrinsics

# camera looking straight down: z (optical axis) = -world z, x = world x, y = -world y
_R_DOWN = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])


@dataclass(frozen=True)
class CameraSample:
    pose: np.ndarray  # world_T_camera
    intrinsics: CameraIntrinsics
    distance_m: float
    polar_rad: float
    azimuth_rad: float


def camera_pose(distance: float, polar: float, azimuth: float) -> np.ndarray:
    R = rot_z(azimuth) @ rot_y(polar)
    T = np.eye(4)
    T[:3, :3] = R @ _R_DOWN
    T[:3, 3] = R @ np.array([0.0, 0.0, distance])
    return T


def sample_camera(spec, rng: np.random.Generator) -> CameraSample:
    d = rng.uniform(*spec.distance_m)
    polar = math.radians(rng.uniform(*spec.polar_deg))
    az = math.radians(rng.uniform(*spec.azimuth_deg))
    f = rng.uniform(*spec.focal_px)
    w, h = spec.width_px, spec.height_px
    cx = spec.cx if spec.cx is not None else (w - 1) / 2.0
    cy = spec.cy if spec.cy is not None else (h - 1) / 2.0
    return CameraSample(camera_pose(d, polar, az), CameraIntrinsics(f, f, cx, cy, w, h), d, polar, az)
