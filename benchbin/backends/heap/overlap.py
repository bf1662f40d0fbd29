"""Whether two placed objects interpenetrate, engine-independent (VGN's packed-scene rejection).

Each object is its convex collision parts (URDF assets, which carry no parts of their own: the
convex hull of their mesh); A and B overlap when a surface probe of one (vertices plus area-uniform
samples, ObjectAsset.surface_points) lies inside a part of the other. The same poses give the same
answer in every engine.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import ConvexHull


def part_planes(asset) -> list[np.ndarray]:
    """(k, 4) half-space equations (n . p + d <= 0 inside) of each convex part, body frame, cached."""
    if "part_planes" not in asset._cache:
        if asset.collision_files:
            clouds = [
                np.asarray(trimesh.load(str(f), force="mesh", process=False).vertices) for f in asset.collision_files
            ]
        else:
            clouds = [np.asarray(asset.mesh.vertices)]
        asset._cache["part_planes"] = [ConvexHull(c).equations for c in clouds]
    return asset._cache["part_planes"]


def _probes_inside(probes_world: np.ndarray, asset, T: np.ndarray, depth_m: float) -> bool:
    Ti = np.linalg.inv(T)
    p = probes_world @ Ti[:3, :3].T + Ti[:3, 3]
    for eq in part_planes(asset):
        d = p @ eq[:, :3].T + eq[:, 3]
        if (d < -depth_m).all(axis=1).any():
            return True
    return False


def overlap(asset_a, T_a: np.ndarray, asset_b, T_b: np.ndarray, depth_m: float = 0.0) -> bool:
    """Do A at world_T_body ``T_a`` and B at ``T_b`` interpenetrate by more than ``depth_m``?"""
    gap = np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])
    if gap > asset_a.bounding_radius + asset_b.bounding_radius:
        return False
    pa = asset_a.surface_points() @ T_a[:3, :3].T + T_a[:3, 3]
    pb = asset_b.surface_points() @ T_b[:3, :3].T + T_b[:3, 3]
    return _probes_inside(pa, asset_b, T_b, depth_m) or _probes_inside(pb, asset_a, T_a, depth_m)
