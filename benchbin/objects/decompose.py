"""Convex decomposition for collision geometry (V-HACD through ``vhacdx``), computed once and cached.

pybullet treats a mesh collision shape as its convex hull, so a concave object needs a compound of
convex parts. Near-convex watertight meshes (volume >= ``convex_threshold`` of the hull) use the hull
directly. (pybullet's own ``p.vhacd`` crashes on this machine; ``vhacdx`` is the same algorithm.)

``exact=True`` first looks for the mesh's own convex pieces: a mesh that is a union of at most
``MAX_EXACT_PIECES`` closed convex pieces (its connected components, each filling at least
``PIECE_CONVEXITY`` of its hull; 93 of the 100 ``random_urdfs`` test objects are such unions) collides
as exactly those pieces, where V-HACD's parts stray from the surface by a median 1.2 mm and tilt its
normals by a median 4.7 degrees (bench/experiments/bench_fidelity.py). Any other mesh gets the decomposition above.
``inset_m`` moves those pieces' faces that far inward, for an engine that pads convex meshes with a
collision margin (pybullet: 1 mm), so that piece + margin is the surface again (edges and corners
rounded by the margin); a piece too thin for it stays as it is. (V-HACD parts are left as they are:
inset, they open seams between parts, and foreign meshes lifted less often, 84 % against 96 %.)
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
MAX_EXACT_PIECES = 32
PIECE_CONVEXITY = 0.99


def convex_pieces(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh] | None:
    """The mesh's connected components when it is a union of at most ``MAX_EXACT_PIECES`` closed
    convex pieces, else None."""
    pieces = mesh.split(only_watertight=False)
    if not 1 <= len(pieces) <= MAX_EXACT_PIECES:
        return None
    for piece in pieces:
        if not piece.is_watertight or piece.volume < PIECE_CONVEXITY * piece.convex_hull.volume:
            return None
    return [piece.convex_hull for piece in pieces]


def inset(part: trimesh.Trimesh, d: float) -> trimesh.Trimesh | None:
    """The convex ``part`` with every face plane moved ``d`` inward, or None when it is too thin."""
    from scipy.spatial import HalfspaceIntersection

    n = np.asarray(part.face_normals)
    offset = -np.einsum("ij,ij->i", n, part.triangles[:, 0])  # inside: n . x + offset <= 0
    c = np.asarray(part.centroid)
    if (-(n @ c + offset)).min() <= d + 1e-5:
        return None
    planes = np.hstack([n, (offset + d)[:, None]])
    # near-coplanar faces (a finely tessellated sphere) meet in clusters of almost equal points: merged
    # at 0.1 mm (at 1 um a 7,260-face ball keeps 5,832 corners, and Bullet shot it off the table)
    corners = np.unique(np.round(HalfspaceIntersection(planes, c).intersections, 4), axis=0)
    shrunk = trimesh.convex.convex_hull(corners)
    return shrunk if shrunk.is_watertight and shrunk.volume > 0 else None


def _parts(mesh: trimesh.Trimesh, convexity: float, exact: bool = False, inset_m: float = 0.0) -> list[trimesh.Trimesh]:
    if exact:
        pieces = convex_pieces(mesh)
        if pieces is not None:
            return [inset(p, inset_m) or p for p in pieces] if inset_m > 0 else pieces
    if convexity >= CONVEX_THRESHOLD:
        return [mesh.convex_hull]
    from vhacdx import compute_vhacd  # heavy; imported only when a decomposition is computed

    parts = []
    for verts, faces in compute_vhacd(
        np.ascontiguousarray(mesh.vertices), np.ascontiguousarray(mesh.faces), **VHACD_PARAMS
    ):
        part = trimesh.Trimesh(verts, faces, process=True)
        if len(part.vertices) >= 4 and part.convex_hull.volume > 1e-12:
            parts.append(part.convex_hull)
    if not parts:
        log.warning("convex decomposition produced no parts; using the convex hull")
        parts = [mesh.convex_hull]
    return parts


def collision_parts(mesh: trimesh.Trimesh, convexity: float, exact: bool = False, inset_m: float = 0.0) -> list[Path]:
    """Paths of ``.obj`` files, one convex part each, in the mesh's frame (cached by content).
    ``exact`` on a mesh that is no union of convex pieces gives its decomposition (the same files)."""
    if exact and convex_pieces(mesh) is None:
        exact = False
    params = {"vhacd": VHACD_PARAMS, "convex": convexity >= CONVEX_THRESHOLD, "v": 1}
    if exact:  # (only then: the keys of existing decompositions stay what they were)
        params["exact"] = {
            "max_pieces": MAX_EXACT_PIECES,
            "piece_convexity": PIECE_CONVEXITY,
            "inset_m": float(inset_m),
            "v": 3,
        }
    key = content_key(
        np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes(),
        np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes(),
        params,
    )
    final = cache_root() / "collision" / key

    def fill(tmp: Path) -> None:
        for i, part in enumerate(_parts(mesh, convexity, exact, inset_m)):
            part.export(str(tmp / f"part_{i:02d}.obj"))

    atomic_dir(final, fill)
    return sorted(final.glob("part_*.obj"))
