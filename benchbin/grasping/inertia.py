"""Mass properties of an ObjectAsset from its mesh (trimesh), for engines that take them explicitly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MassProperties:
    mass_kg: float
    com: np.ndarray  # centre of mass in the body frame
    principal_axes: np.ndarray  # (3, 3) rotation, columns = principal axes in the body frame (det +1)
    moments: np.ndarray  # (3,) principal moments of inertia, kg m^2


def mass_properties(asset) -> MassProperties:
    """The asset's mass spread uniformly through its mesh (its convex hull when the mesh is not
    watertight), about ``link_T_com``'s origin: the mesh's own centre of mass for mesh assets, the
    URDF's inertial origin for URDF assets (as pybullet uses them). Computed once per asset."""
    if "mass_properties" not in asset._cache:
        asset._cache["mass_properties"] = _compute(asset)
    return asset._cache["mass_properties"]


def _compute(asset) -> MassProperties:
    mesh = asset.mesh if asset.mesh.is_watertight and asset.mesh.volume > 0 else asset.mesh.convex_hull
    com = np.asarray(asset.link_T_com[:3, 3], dtype=float)
    # trimesh's inertia is about the mesh's own centre of mass at density 1: scale to the mass, shift
    offset = np.asarray(mesh.center_mass, dtype=float) - com
    inertia = np.asarray(mesh.moment_inertia, dtype=float) * (asset.mass_kg / mesh.mass)
    inertia = inertia + asset.mass_kg * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return MassProperties(float(asset.mass_kg), com, axes, np.maximum(moments, 1e-9))
