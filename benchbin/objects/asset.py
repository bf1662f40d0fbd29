"""ObjectAsset: everything a backend and the grasp analysis need about one object."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from .decompose import collision_parts
from .mesh import ScaledMesh, normalise, read_mesh
from .urdf import read_urdf_visual


@dataclass
class ObjectAsset:
    """``mesh`` is in the body frame, metres. For mesh assets the body frame is the centre of mass
    and collision is ``collision_files`` (convex parts in that frame). For URDF assets, used as they
    are, the body frame is the URDF link frame and pybullet loads ``urdf_path`` at ``urdf_scale``."""

    name: str
    source: str
    mesh: trimesh.Trimesh
    scale: float
    mass_kg: float
    collision_files: list[Path] = field(default_factory=list)
    urdf_path: Path | None = None
    urdf_scale: float = 1.0
    link_T_com: np.ndarray = field(default_factory=lambda: np.eye(4))  # where the engine's body frame is

    @property
    def bounding_radius(self) -> float:
        return float(np.linalg.norm(self.mesh.vertices, axis=1).max())


def _mass(scaled: ScaledMesh, density: float) -> float:
    return float(np.clip(scaled.volume_m3 * density, 0.01, 1.0))


def mesh_geometry(name: str, mesh: trimesh.Trimesh, source: str, spec, base_scale: float = 1.0) -> ScaledMesh:
    """Validate and scale only (cheap): what an object set runs over every candidate."""
    scale = None if spec.scale is None else spec.scale * base_scale
    return normalise(mesh, source, scale, spec.fit_extent_m, spec.max_extent_m)


def asset_from_mesh(name: str, mesh: trimesh.Trimesh, source: str, spec, base_scale: float = 1.0) -> ObjectAsset:
    """A mesh asset: validated, scaled (explicit or fitted), centred, with a cached decomposition."""
    scaled = mesh_geometry(name, mesh, source, spec, base_scale)
    parts = collision_parts(scaled.mesh, scaled.convexity)
    return ObjectAsset(name, source, scaled.mesh, scaled.scale, _mass(scaled, spec.density_kg_m3), parts)


def asset_from_file(name: str, path: Path, spec) -> ObjectAsset:
    if path.suffix.lower() == ".urdf":
        visual, inertial = read_urdf_visual(path)
        scaled = normalise(visual, str(path), spec.scale, spec.fit_extent_m, spec.max_extent_m, centre=False)
        link_T_com = inertial.copy()
        link_T_com[:3, 3] *= scaled.scale
        return ObjectAsset(
            name, str(path), scaled.mesh, scaled.scale, _mass(scaled, spec.density_kg_m3),
            urdf_path=path, urdf_scale=scaled.scale, link_T_com=link_T_com,
        )
    return asset_from_mesh(name, read_mesh(path), str(path), spec)
