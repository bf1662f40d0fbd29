"""Procedural shapes sized for the 5 cm gripper: boxes, cylinders, capsules, ellipsoids, rings."""

from __future__ import annotations

import trimesh

# name -> (kind, dimensions in millimetres)
SHAPES: dict[str, tuple[str, tuple[float, ...]]] = {
    "box_30x40x60": ("box", (30, 40, 60)),
    "box_25x50x80": ("box", (25, 50, 80)),
    "box_40x40x40": ("box", (40, 40, 40)),
    "box_20x45x100": ("box", (20, 45, 100)),
    "cylinder_r15_h60": ("cylinder", (15, 60)),
    "cylinder_r20_h40": ("cylinder", (20, 40)),
    "cylinder_r12_h90": ("cylinder", (12, 90)),
    "capsule_r15_h50": ("capsule", (15, 50)),
    "capsule_r12_h70": ("capsule", (12, 70)),
    "ellipsoid_20x30x45": ("ellipsoid", (20, 30, 45)),
    "ellipsoid_15x25x40": ("ellipsoid", (15, 25, 40)),
    "ring_R25_r6": ("ring", (25, 6)),
    "ring_R20_r8": ("ring", (20, 8)),
}


def make(name: str) -> trimesh.Trimesh:
    kind, dims = SHAPES[name]
    d = [x / 1000.0 for x in dims]
    if kind == "box":
        return trimesh.creation.box(extents=d)
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=d[0], height=d[1], sections=32)
    if kind == "capsule":
        return trimesh.creation.capsule(height=d[1], radius=d[0], count=[16, 16])
    if kind == "ellipsoid":
        m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
        m.apply_scale(d)
        return m
    if kind == "ring":
        return trimesh.creation.torus(major_radius=d[0], minor_radius=d[1], major_sections=32, minor_sections=12)
    raise KeyError(name)
