"""Antipodal grasp sampling on meshes (Dex-Net 2.0's mesh sampler).

Surface points are drawn uniformly by area; at each, ``samples_per_point`` axes are drawn inside the
friction cone (mu = 0.5) around the inward normal; the axis line is followed through the object to
the opposite surface. A candidate is kept when the jaws, closing from outside along that axis with
the full opening, make contacts that are antipodal (the axis inside both cones), at least
``min_contact_distance_m`` apart, and it is not a near-duplicate of a kept grasp.
"""

from __future__ import annotations

import numpy as np
import trimesh
from pydantic import BaseModel, ConfigDict, Field

from .contacts import ContactConfig, jaw_contacts
from .raycast import Raycaster
from .wrench import axis_in_cones, tangent_basis


class SamplerConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    friction: float = Field(0.5, gt=0, description="friction cone of the antipodal test (supplement: 0.6)")
    max_grasps: int = Field(100, gt=0)
    surface_points: int = Field(400, gt=0, description="surface points per round")
    samples_per_point: int = Field(2, gt=0)
    rounds: int = Field(4, gt=0)
    min_contact_distance_m: float = Field(0.0025, ge=0)
    min_center_distance_m: float = Field(0.004, ge=0, description="two grasps closer than this in centre ...")
    min_axis_angle_deg: float = Field(15.0, ge=0, description="... and axis angle are duplicates")


def cone_directions(normals_in: np.ndarray, mu: float, k: int, rng: np.random.Generator) -> np.ndarray:
    """(n*k, 3) unit directions uniform (in solid angle) inside cones of half-angle arctan(mu)."""
    n = np.repeat(normals_in, k, axis=0)
    t1, t2 = tangent_basis(n)
    cos_a = 1.0 / np.sqrt(1.0 + mu * mu)
    cz = rng.uniform(cos_a, 1.0, len(n))
    sz = np.sqrt(1.0 - cz * cz)
    phi = rng.uniform(0, 2 * np.pi, len(n))
    return cz[:, None] * n + sz[:, None] * (np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2)


def _dedupe(centers, axes, kept_c, kept_a, cfg: SamplerConfig, limit: int):
    cos_min = np.cos(np.radians(cfg.min_axis_angle_deg))
    for c, a in zip(centers, axes):
        if len(kept_c) >= limit:
            break
        if kept_c:
            kc, ka = np.asarray(kept_c), np.asarray(kept_a)
            close = np.linalg.norm(kc - c, axis=1) < cfg.min_center_distance_m
            parallel = np.abs(ka @ a) > cos_min
            if (close & parallel).any():
                continue
        kept_c.append(c)
        kept_a.append(a)


def sample_grasps(
    mesh: trimesh.Trimesh,
    caster: Raycaster,
    width: float,
    cfg: SamplerConfig,
    contact_cfg: ContactConfig,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``max_grasps`` distinct antipodal grasps: centres (n, 3) and unit axes (n, 3), mesh frame."""
    kept_c: list = []
    kept_a: list = []
    for _ in range(cfg.rounds):
        if len(kept_c) >= cfg.max_grasps:
            break
        pts, faces = trimesh.sample.sample_surface(mesh, cfg.surface_points, seed=int(rng.integers(2**31)))
        n_in = -np.asarray(mesh.face_normals)[faces]
        v = cone_directions(n_in, cfg.friction, cfg.samples_per_point, rng)
        p1 = np.repeat(pts, cfg.samples_per_point, axis=0)
        t, _ = caster.first_hits(p1 + v * 1e-5, v)
        ok = np.isfinite(t) & (t >= cfg.min_contact_distance_m) & (t <= width)
        if not ok.any():
            continue
        centers = p1[ok] + v[ok] * (t[ok, None] / 2.0)
        axes = v[ok]
        con = jaw_contacts(caster, centers, axes, width, contact_cfg)
        good = con.found & ~con.back_face
        good &= axis_in_cones(con.points[:, 0], con.normals[:, 0], con.points[:, 1], con.normals[:, 1], cfg.friction)
        good &= np.linalg.norm(con.points[:, 1] - con.points[:, 0], axis=1) >= cfg.min_contact_distance_m
        idx = rng.permutation(np.flatnonzero(good))
        _dedupe(centers[idx], axes[idx], kept_c, kept_a, cfg, cfg.max_grasps)
    if not kept_c:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.asarray(kept_c), np.asarray(kept_a)
