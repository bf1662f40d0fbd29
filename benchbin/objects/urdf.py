"""A small reader for single-link URDF objects: their visual geometry, in the link frame, and what
they name and declare (``read_urdf_info``: mesh files, mass, inertia and contact tags)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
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


def _single_link(path: Path):
    """The one <link> of a one-link URDF (MeshError naming the file otherwise)."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise MeshError(str(path), f"cannot parse URDF: {exc}") from None
    links = root.findall("link")
    if len(links) != 1 or root.findall("joint"):
        raise MeshError(str(path), f"only single-link URDF objects are supported (found {len(links)} links)")
    return links[0]


def _merged(elems, base: Path, source: str) -> trimesh.Trimesh:
    """The geometry of <visual> or <collision> elements, scaled and placed, merged into one mesh."""
    meshes = []
    for elem in elems:
        m, _, scale = _geometry(elem.find("geometry"), base, source)
        m = trimesh.Trimesh(np.asarray(m.vertices, dtype=float) * scale, m.faces, process=False)
        m.apply_transform(_origin(elem))
        meshes.append(m)
    return trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]


def read_urdf_visual(path: str | Path) -> tuple[trimesh.Trimesh, np.ndarray]:
    """All visual geometry of a one-link URDF merged into one mesh in the link frame (URDF units),
    and link_T_inertial, the pose of the link's inertial frame (what pybullet reports as the body
    pose)."""
    path = Path(path)
    source = str(path)
    link = _single_link(path)
    visuals = link.findall("visual") or link.findall("collision")
    if not visuals:
        raise MeshError(source, "link has no visual or collision geometry")
    return _merged(visuals, path.parent, source), _origin(link.find("inertial"))


# -- what a URDF names and declares (object folders with ``layout: urdf``) -------------------------


@dataclass(frozen=True)
class UrdfInfo:
    """What a one-link object URDF names and declares, read without loading any mesh.

    ``visual_files`` / ``collision_files``: the mesh files its ``<visual>`` / ``<collision>``
    elements name, resolved against the URDF's folder (``package://`` stripped), in file order;
    ``mass_kg``: its ``<inertial><mass value>`` (None when absent); ``has_inertia``: it gives an
    ``<inertia>`` tensor; ``contact_tags``: the tags inside its ``<contact>`` element (pybullet's
    friction/stiffness extensions); ``scaled``: some ``<mesh>`` has a ``scale`` other than 1."""

    path: Path
    visual_files: tuple[Path, ...]
    collision_files: tuple[Path, ...]
    mass_kg: float | None
    has_inertia: bool
    contact_tags: tuple[str, ...]
    scaled: bool

    @property
    def mesh_files(self) -> tuple[Path, ...]:
        return tuple(dict.fromkeys(self.visual_files + self.collision_files))


def _mesh_file(g, base: Path) -> Path:
    return (base / g.get("filename", "").replace("package://", "")).resolve()


def read_urdf_info(path: str | Path) -> UrdfInfo:
    """Parse a URDF for the files it names and the physical tags it declares (MeshError naming the
    file when it is not a readable one-link URDF, or a ``<mesh>`` has no filename)."""
    path = Path(path)
    source = str(path)
    link = _single_link(path)
    files: dict[str, list[Path]] = {"visual": [], "collision": []}
    scaled = False
    for kind in files:
        for elem in link.findall(kind):
            for g in elem.iter("mesh"):
                if not g.get("filename"):
                    raise MeshError(source, f"a <{kind}> <mesh> has no filename attribute")
                files[kind].append(_mesh_file(g, path.parent))
                scale = [float(s) for s in g.get("scale", "1 1 1").split()]
                scaled = scaled or any(abs(s - 1.0) > 1e-12 for s in scale)
    inertial = link.find("inertial")
    mass = inertial.find("mass") if inertial is not None else None
    mass_kg = None
    if mass is not None:
        try:
            mass_kg = float(mass.get("value", ""))
        except ValueError:
            raise MeshError(source, f"<mass value={mass.get('value')!r}> is not a number") from None
        if not mass_kg > 0:
            raise MeshError(source, f"<mass value={mass.get('value')!r}> must be > 0")
    contact = link.find("contact")
    tags = tuple(sorted({c.tag for c in contact})) if contact is not None else ()
    return UrdfInfo(
        path,
        tuple(files["visual"]),
        tuple(files["collision"]),
        mass_kg,
        inertial is not None and inertial.find("inertia") is not None,
        tags,
        scaled,
    )


def read_urdf_collision(path: str | Path) -> trimesh.Trimesh:
    """All collision geometry of a one-link URDF merged into one mesh in the link frame (URDF units)."""
    path = Path(path)
    collisions = _single_link(path).findall("collision")
    if not collisions:
        raise MeshError(str(path), "link has no collision geometry")
    return _merged(collisions, path.parent, str(path))
