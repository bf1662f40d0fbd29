"""Convex decomposition for collision geometry (V-HACD through ``vhacdx``), computed once and cached.

pybullet treats a mesh collision shape as its convex hull, so a concave object needs a compound of
convex parts. Near-convex watertight meshes (volume >= ``convex_threshold`` of the hull) use the hull
directly. (pybullet's own ``p.vhacd`` crashes on this machine; ``vhacdx`` is the same algorithm.)
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import trimesh

from ..cache import atomic_dir, cache_root, content_key

log = logging.getLogger("benchbin.objects")

VHACD_PARAMS = {"maxConvexHulls": 8, "resolution": 20000, "maxNumVerticesPerCH": 32}
CONVEX_THRESHOLD = 0.9


def _parts(mesh: trimesh.Trimesh, convexity: float) -> list[trimesh.Trimesh]:
    if convexity >= CONVEX_THRESHOLD:
        return [mesh.convex_hull]
    from vhacdx import compute_vhacd  # heavy; imported only when a decomposition is computed

    parts = []
    for verts, faces in compute_vhacd(np.ascontiguousarray(mesh.vertices), np.ascontiguousarray(mesh.faces), **VHACD_PARAMS):
        part = trimesh.Trimesh(verts, faces, process=True)
        if len(part.vertices) >= 4 and part.convex_hull.volume > 1e-12:
            parts.append(part.convex_hull)
    if not parts:
        log.warning("convex decomposition produced no parts; using the convex hull")
        parts = [mesh.convex_hull]
    return parts


def collision_parts(mesh: trimesh.Trimesh, convexity: float) -> list[Path]:
    """Paths of ``.obj`` files, one convex part each, in the mesh's frame (cached by content)."""
    key = content_key(
        np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes(),
        np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes(),
        {"vhacd": VHACD_PARAMS, "convex": convexity >= CONVEX_THRESHOLD, "v": 1},
    )
    final = cache_root() / "collision" / key

    def fill(tmp: Path) -> None:
        for i, part in enumerate(_parts(mesh, convexity)):
            part.export(str(tmp / f"part_{i:02d}.obj"))

    atomic_dir(final, fill)
    return sorted(final.glob("part_*.obj"))
