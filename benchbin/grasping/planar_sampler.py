"""Antipodal grasps whose axis is perpendicular to a given approach direction (the 4-DOF action).

Dex-Net 2.0 keeps, per stable pose, the database grasps whose axis is parallel to the table; a
top-down 4-DOF action can only execute those. This sampler makes such grasps directly for any
approach direction (the camera's optical axis in the object's frame, or the table normal of a
stable pose): at an area-uniform surface point with inward normal n, the axis is drawn uniformly
among the directions perpendicular to the approach that lie inside the friction cone around n
(empty when n is steeper than the cone's half-angle to that plane); the axis line is followed
through the object, and the candidate is kept when the closing jaws (pads oriented by the
approach) make antipodal contacts at least ``min_contact_distance_m`` apart and it is not a
near-duplicate. Everything is in the mesh (body) frame.
"""

from __future__ import annotations

import numpy as np
import trimesh

from .contacts import ContactConfig, jaw_contacts
from .mesh_sampler import SamplerConfig, _dedupe
from .raycast import Raycaster
from .wrench import axis_in_cones


def planar_directions(
    normals_in: np.ndarray, approach: np.ndarray, mu: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions perpendicular to ``approach`` inside each normal's friction cone (one per
    normal), and a mask of the normals for which one exists."""
    z = approach / np.linalg.norm(approach)
    n = normals_in / np.linalg.norm(normals_in, axis=1, keepdims=True)
    n_p = n - (n @ z)[:, None] * z
    cos_b = np.linalg.norm(n_p, axis=1)  # cosine of the normal's angle to the plane
    cos_a = 1.0 / np.sqrt(1.0 + mu * mu)
    ok = cos_b > cos_a + 1e-9
    gmax = np.arccos(np.clip(cos_a / np.where(ok, cos_b, 1.0), -1.0, 1.0))
    g = rng.uniform(-1.0, 1.0, len(n)) * gmax
    e1 = n_p / np.where(cos_b > 0, cos_b, 1.0)[:, None]
    e2 = np.cross(z, e1)
    d = np.cos(g)[:, None] * e1 + np.sin(g)[:, None] * e2
    return d, ok


def sample_planar_grasps(
    mesh: trimesh.Trimesh,
    caster: Raycaster,
    approach: np.ndarray,
    width: float,
    cfg: SamplerConfig,
    contact_cfg: ContactConfig,
    rng: np.random.Generator,
    max_grasps: int | None = None,
    surface_points: int | None = None,
    rounds: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``max_grasps`` (default ``cfg.max_grasps``) distinct antipodal grasps with axes
    perpendicular to ``approach`` (mesh frame): centres (n, 3), unit axes (n, 3)."""
    limit = cfg.max_grasps if max_grasps is None else max_grasps
    n_pts = cfg.surface_points if surface_points is None else surface_points
    z = np.asarray(approach, dtype=float)
    z = z / np.linalg.norm(z)
    kept_c: list = []
    kept_a: list = []
    for _ in range(cfg.rounds if rounds is None else rounds):
        if len(kept_c) >= limit:
            break
        pts, faces = trimesh.sample.sample_surface(mesh, n_pts, seed=int(rng.integers(2**31)))
        n_in = -np.asarray(mesh.face_normals)[faces]
        v, ok = planar_directions(n_in, z, cfg.friction, rng)
        if not ok.any():
            continue
        p1, v = pts[ok], v[ok]
        t, _ = caster.first_hits(p1 + v * 1e-5, v)
        hit = np.isfinite(t) & (t >= cfg.min_contact_distance_m) & (t <= width)
        if not hit.any():
            continue
        centers = p1[hit] + v[hit] * (t[hit, None] / 2.0)
        axes = v[hit]
        con = jaw_contacts(caster, centers, axes, width, contact_cfg, np.broadcast_to(z, axes.shape))
        good = con.found & ~con.back_face
        good &= axis_in_cones(con.points[:, 0], con.normals[:, 0], con.points[:, 1], con.normals[:, 1], cfg.friction)
        good &= np.linalg.norm(con.points[:, 1] - con.points[:, 0], axis=1) >= cfg.min_contact_distance_m
        idx = rng.permutation(np.flatnonzero(good))
        _dedupe(centers[idx], axes[idx], kept_c, kept_a, cfg, limit)
    if not kept_c:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.asarray(kept_c), np.asarray(kept_a)
