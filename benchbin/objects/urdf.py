"""A small reader for single-link URDF objects: their visual geometry, in the link frame."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

from ..errors import MeshError
from ..transforms import rot_x, rot_y, rot_z


def _origin(elem) -> np.ndarray:
    T = np.eye(4)
    o = elem.find("origin") if elem is not None else None
    if o is not None:
        xyz = [float(x) for x in o.get("xyz", "0 0 0").split()]
        r, p, y = [float(x) for x in o.get("rpy", "0 0 0").split()]
        T[:3, :3] = rot_z(y) @ rot_y(p) @ rot_x(r)
        T[:3, 3] = xyz
    return T


def _geometry(geom, base: Path, source: str) -> tuple[trimesh.Trimesh, Path | None, np.ndarray]:
    """Returns (mesh in file units, mesh path or None, per-axis scale)."""
    from .mesh import read_mesh

    if geom is None or len(geom) == 0:
        raise MeshError(source, "visual element has no geometry")
    g = geom[0]
    if g.tag == "mesh":
        fname = g.get("filename", "")
        fname = fname.replace("package://", "")
        path = (base / fname).resolve()
        scale = np.array([float(s) for s in g.get("scale", "1 1 1").split()])
        return read_mesh(path), path, scale
    if g.tag == "box":
        return trimesh.creation.box(extents=[float(s) for s in g.get("size").split()]), None, np.ones(3)
    if g.tag == "cylinder":
        return trimesh.creation.cylinder(radius=float(g.get("radius")), height=float(g.get("length"))), None, np.ones(3)
    if g.tag == "sphere":
        return trimesh.creation.icosphere(radius=float(g.get("radius"))), None, np.ones(3)
    raise MeshError(source, f"unsupported URDF geometry <{g.tag}>")


def read_urdf_visual(path: str | Path) -> tuple[trimesh.Trimesh, np.ndarray]:
    """All visual geometry of a one-link URDF merged into one mesh in the link frame (URDF units),
    and link_T_inertial, the pose of the link's inertial frame (what pybullet reports as the body
    pose)."""
    path = Path(path)
    source = str(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise MeshError(source, f"cannot parse URDF: {exc}") from None
    links = root.findall("link")
    if len(links) != 1 or root.findall("joint"):
        raise MeshError(source, f"only single-link URDF objects are supported (found {len(links)} links)")
    visuals = links[0].findall("visual") or links[0].findall("collision")
    if not visuals:
        raise MeshError(source, "link has no visual or collision geometry")
    meshes = []
    for vis in visuals:
        m, _, scale = _geometry(vis.find("geometry"), path.parent, source)
        m = trimesh.Trimesh(np.asarray(m.vertices, dtype=float) * scale, m.faces, process=False)
        m.apply_transform(_origin(vis))
        meshes.append(m)
    inertial = _origin(links[0].find("inertial"))
    return (trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]), inertial
