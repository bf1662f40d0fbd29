"""Room for both jaws in a depth image: the image-space collision constraint of a 4-DOF grasp.

A top-down parallel-jaw grasp (centre pixel, axis angle, depth of the grasp centre, jaw opening)
descends along the optical axis with the jaws open. Each jaw is a box of the finger's thickness
(along the grasp axis) by its breadth (across it), its inner face ``opening / 2`` from the centre;
its tip goes ``finger_tip_beyond_m`` deeper than the grasp centre. A depth image shows the nearest
surface along each ray, so the jaw's whole path down is free when no pixel of its footprint (sized in
pixels at the grasp depth) shows a surface nearer than the tip plus a margin: ``margin_m`` > 0 asks
for that much clearance under the tips (the simulator's judge wants the fingertips 5 mm above the
table, ``gripper.table_offset_m``), < 0 forgives that much for sensor noise. A jaw is *obstructed*
when more than ``max_fraction`` of the valid footprint pixels show a surface nearer than
``tip + margin_m``; pixels <= 0 (holes) count neither way. ``inner_margin_m`` widens the footprint
toward the grasp centre: the simulator's judge calls a jaw that grazes an object by a tenth of a
millimetre a collision, and a real robot's calibration error is millimetres.

The paper's policies take the argmax over a constraint set "such as collisions"
(Dex-Net 2.1, Sec. 3); the GQ-CNN policies use this as that constraint, and ``bench/experiments/real_images.py``
uses it to judge grasps on real images.
"""

from __future__ import annotations

import functools

import numpy as np

from ..types import CameraIntrinsics
from ..gripper_geometry import GripperGeometry

SAMPLES_ACROSS = 11  # footprint samples per jaw across the axis
SAMPLES_ALONG = 7  # and along it


@functools.lru_cache(maxsize=16)
def footprint_offsets(
    opening_m: float, thickness_m: float, breadth_m: float, inner_margin_m: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Metres along the grasp axis and across it (each (2 S,), read-only: jaw 0's S samples, then
    jaw 1's) of the footprint sample points of both jaws, S = SAMPLES_ALONG x SAMPLES_ACROSS."""
    span = thickness_m + inner_margin_m
    a = np.linspace(-0.5, 0.5, SAMPLES_ALONG) * span
    b = np.linspace(-0.5, 0.5, SAMPLES_ACROSS) * breadth_m
    A, B = (g.reshape(-1) for g in np.meshgrid(a, b, indexing="ij"))  # (S,)
    offset = opening_m / 2 - inner_margin_m + span / 2
    along, across = np.concatenate([-offset + A, offset + A]), np.concatenate([B, B])
    along.flags.writeable = across.flags.writeable = False
    return along, across


def _footprint_uv(centers_px, angles_rad, depth_m, opening_m, intr, thickness_m, breadth_m, inner_margin_m):
    """u, v (n, 2 S) of the footprint samples, the pixels-per-metre scale (n,) and the depths (n,)."""
    c = np.asarray(centers_px, dtype=np.float64).reshape(-1, 2)
    ang = np.asarray(angles_rad, dtype=np.float64).reshape(-1)
    z = np.asarray(depth_m, dtype=np.float64).reshape(-1)
    px = intr.fx / np.maximum(z, 1e-6)
    along, across = footprint_offsets(float(opening_m), float(thickness_m), float(breadth_m), float(inner_margin_m))
    pc, ps = (px * np.cos(ang))[:, None], (px * np.sin(ang))[:, None]
    u = c[:, 0, None] + pc * along - ps * across
    v = c[:, 1, None] + ps * along + pc * across
    return u, v, px, z


def jaw_footprints(
    centers_px: np.ndarray,
    angles_rad: np.ndarray,
    depth_m: np.ndarray,
    opening_m: float,
    intr: CameraIntrinsics,
    thickness_m: float,
    breadth_m: float,
    inner_margin_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Footprint sample points (n, 2, S, 2) as (u, v) for both jaws of n grasps (jaw 0 on the -axis
    side), S = SAMPLES_ALONG x SAMPLES_ACROSS, and the pixels-per-metre scale (n,) at each grasp's depth.
    ``inner_margin_m`` widens each footprint toward the grasp centre (a jaw grazing an object by a
    fraction of a pixel is a collision to the simulator's judge)."""
    u, v, px, _ = _footprint_uv(
        centers_px, angles_rad, depth_m, opening_m, intr, thickness_m, breadth_m, inner_margin_m
    )
    return np.stack([u, v], axis=-1).reshape(len(px), 2, -1, 2), px


def obstructed_fractions(
    depth: np.ndarray,
    centers_px: np.ndarray,
    angles_rad: np.ndarray,
    depth_m: np.ndarray,
    opening_m: float,
    intr: CameraIntrinsics,
    thickness_m: float,
    breadth_m: float,
    tip_beyond_m: float,
    margin_m: float = 0.0,
    inner_margin_m: float = 0.0,
) -> np.ndarray:
    """(n, 2) fraction of each jaw's valid footprint pixels that show a surface nearer than the
    jaw's tip + ``margin_m``. Footprint samples outside the image count as free. (Called on
    hundreds of grasps per plan: the sample points stay flat (n, 2 S) and are rounded in place.)"""
    u, v, px, z = _footprint_uv(
        centers_px, angles_rad, depth_m, opening_m, intr, thickness_m, breadth_m, inner_margin_m
    )
    h, w = depth.shape
    np.rint(u, out=u)
    np.rint(v, out=v)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    np.clip(u, 0, w - 1, out=u)
    np.clip(v, 0, h - 1, out=v)
    idx = v.astype(np.intp)
    idx *= w
    idx += u.astype(np.intp)
    d = np.asarray(depth, dtype=np.float64).reshape(-1)[idx]
    valid = inside & np.isfinite(d) & (d > 0)
    hit = valid & (d < ((z + tip_beyond_m)[:, None] + margin_m))
    n = len(z)
    n_valid = valid.reshape(n, 2, -1).sum(axis=2)
    n_hit = hit.reshape(n, 2, -1).sum(axis=2)
    return np.where(n_valid > 0, n_hit / np.maximum(n_valid, 1), 0.0)


def jaws_free(
    depth: np.ndarray,
    centers_px: np.ndarray,
    angles_rad: np.ndarray,
    depth_m: np.ndarray,
    opening_m: float,
    intr: CameraIntrinsics,
    gripper,
    margin_m: float = 0.0,
    max_fraction: float = 0.02,
    inner_margin_m: float = 0.0,
) -> np.ndarray:
    """(n,) bool: both jaws of each grasp have room (see the module docstring); ``gripper`` is a
    GripperGeometry or the protocol's gripper section (finger thickness, breadth and tip)."""
    geometry = GripperGeometry.of(gripper)
    frac = obstructed_fractions(
        depth,
        centers_px,
        angles_rad,
        depth_m,
        opening_m,
        intr,
        geometry.finger_thickness_m,
        geometry.finger_breadth_m,
        geometry.tip_beyond_m,
        margin_m,
        inner_margin_m,
    )
    return (frac <= max_fraction).all(axis=1)
