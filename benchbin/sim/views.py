"""Fixed camera views (``camera.views``): GIGA's side view, VGN's circle of views, or given look-at poses.

VGN and GIGA place cameras with ``camera_on_sphere(origin, r, theta, phi)``: the eye at
origin + r (sin theta cos phi, sin theta sin phi, cos theta), looking at the origin with world z up.
Their workspace is the cube [0, s]^3 with the table 5 cm above its floor; benchbin's table surface is
z = 0 with the workspace centred on the origin, so VGN's origin (s/2, s/2, 0) is (0, 0, -0.05) here
and GIGA's side-view origin (s/2, s/2, s/3) is (0, 0, s/3 - 0.05). Both use r = 2 s.
"""

from __future__ import annotations

import math

import numpy as np

from .camera import CameraSample
from .scenes import VGN_TABLE_HEIGHT_M, workspace_side

VGN_VIEWS = 6  # views in VGN's clutter-removal experiment (n = 6)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """world_T_camera (OpenCV axes: z forward, x right, y down) of a camera at ``eye`` looking at
    ``target``, its image's up toward ``up``. A view straight down (parallel to up) takes world -y as
    image up, as the Dex-Net camera does at polar 0."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def on_sphere(target, r: float, theta: float, phi: float) -> np.ndarray:
    """VGN's camera_on_sphere: polar ``theta`` from vertical, azimuth ``phi`` from world x."""
    target = np.asarray(target, dtype=float)
    eye = target + r * np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])
    return look_at(eye, target)


def view_spheres(camera, sim) -> list[tuple[np.ndarray, float, float, float]]:
    """(target, r, theta, phi) of every view a ``camera.views`` setting names, primary first."""
    s = workspace_side(sim)
    views = camera.views
    if views == "giga_side":
        return [(np.array([0.0, 0.0, s / 3 - VGN_TABLE_HEIGHT_M]), 2 * s, math.pi / 3, -math.pi / 2)]
    if views == "vgn_multi":
        n = camera.view_count or VGN_VIEWS
        target = np.array([0.0, 0.0, -VGN_TABLE_HEIGHT_M])
        return [(target, 2 * s, math.pi / 6, 2 * math.pi * k / n) for k in range(n)]
    return [
        (np.asarray(v.target_m, dtype=float), v.distance_m, math.radians(v.polar_deg), math.radians(v.azimuth_deg))
        for v in views
    ]


def fixed_views(camera, sim, intrinsics) -> list[CameraSample] | None:
    """The views of ``camera.views`` with the episode's intrinsics (None when unset: one sampled camera)."""
    if camera.views is None:
        return None
    return [
        CameraSample(on_sphere(t, r, th, ph), intrinsics, float(r), float(th), float(ph))
        for t, r, th, ph in view_spheres(camera, sim)
    ]
