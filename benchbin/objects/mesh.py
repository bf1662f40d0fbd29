"""Mesh loading and validation, and the Dex-Net-style fit to the gripper.

Meshes from elsewhere come in any unit and scale, concave, not watertight, with degenerate faces.
``load_mesh`` reads the file without trimesh's processing (so NaN vertices are seen, not dropped),
checks it, removes zero-area faces, scales it and centres it on its centre of mass.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..errors import MeshError

MESH_EXTENSIONS = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")
MIN_EXTENT_M = 0.002
MAX_EXTENT_M = 0.5


@dataclass
class ScaledMesh:
    mesh: trimesh.Trimesh  # metres, centred on the centre of mass
    scale: float  # applied to the file's coordinates
    volume_m3: float  # enclosed volume if watertight, else the convex hull's
    convexity: float  # volume / hull volume (1 = convex); 0 when not watertight


def read_mesh(path: str | Path) -> trimesh.Trimesh:
    path = Path(path)
    if not path.exists():
        raise MeshError(str(path), "file not found")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise MeshError(str(path), f"cannot read mesh: {type(exc).__name__}: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0 or len(loaded.vertices) == 0:
        raise MeshError(str(path), "no triangles in file")
    return loaded


def check_geometry(mesh: trimesh.Trimesh, source: str) -> trimesh.Trimesh:
    v = np.asarray(mesh.vertices, dtype=float)
    if not np.isfinite(v).all():
        bad = int((~np.isfinite(v).all(axis=1)).sum())
        raise MeshError(source, f"{bad} vertices are NaN or infinite")
    faces = np.asarray(mesh.faces)
    if faces.min() < 0 or faces.max() >= len(v):
        raise MeshError(source, "faces index vertices that do not exist")
    m = trimesh.Trimesh(v, faces, process=True, validate=False)
    m.update_faces(m.nondegenerate_faces())
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        raise MeshError(source, "all faces have zero area")
    return m


def _hull(mesh: trimesh.Trimesh, source: str) -> trimesh.Trimesh:
    try:
        hull = mesh.convex_hull
    except Exception:
        raise MeshError(source, "zero volume (the vertices are coplanar or collinear)") from None
    if hull.volume <= 0 or not np.isfinite(hull.volume):
        raise MeshError(source, "zero volume (the vertices are coplanar or collinear)")
    return hull


def fit_scale(
    mesh: trimesh.Trimesh, fit_extent_m: float, max_extent_m: float, source: str, max_middle_m: float | None = None
) -> float:
    """Dex-Net-style fit: the smallest extent of the oriented bounding box becomes ``fit_extent_m``
    (so the object fits the jaws), capped so that the largest extent stays under ``max_extent_m``
    and, when ``max_middle_m`` is given, the middle extent under it: then whichever face the object
    rests on, one of its horizontal extents fits between the jaws of a top-down grasp (a plate
    lying flat is otherwise wider than the opening both ways)."""
    try:
        extents = np.sort(mesh.bounding_box_oriented.primitive.extents)
    except Exception:
        extents = np.sort(mesh.extents)
    if extents[0] <= 0:
        raise MeshError(source, "zero thickness: cannot be fitted to the gripper")
    s = fit_extent_m / extents[0]
    if extents[-1] * s > max_extent_m:
        s = max_extent_m / extents[-1]
    if max_middle_m is not None and extents[1] * s > max_middle_m:
        s = max_middle_m / extents[1]
    return float(s)


def normalise(
    mesh: trimesh.Trimesh,
    source: str,
    scale: float | None,
    fit_extent_m: float = 0.04,
    max_extent_m: float = 0.15,
    centre: bool = True,
    max_middle_m: float | None = None,
) -> ScaledMesh:
    """Validate, scale (explicit ``scale`` or the gripper fit) and (optionally) centre a mesh on its
    centre of mass."""
    m = check_geometry(mesh, source)
    _hull(m, source)
    s = float(scale) if scale is not None else fit_scale(m, fit_extent_m, max_extent_m, source, max_middle_m)
    m.apply_scale(s)
    ext = m.extents
    if ext.max() > MAX_EXTENT_M or ext.max() < MIN_EXTENT_M:
        raise MeshError(
            source,
            f"size {ext.max():.4g} m after scaling by {s:g} is outside [{MIN_EXTENT_M}, {MAX_EXTENT_M}] m "
            "(wrong units? give objects.scale, or leave it out to fit the gripper)",
        )
    hull = _hull(m, source)
    if m.is_watertight and m.is_volume and m.volume > 0:
        com, volume = m.center_mass, float(m.volume)
        convexity = volume / float(hull.volume)
    else:
        com, volume, convexity = hull.center_mass, float(hull.volume), 0.0
    if centre:
        m.apply_translation(-np.asarray(com))
    return ScaledMesh(m, s, volume, float(convexity))
