"""Where a parallel jaw grasp touches a mesh.

The jaws start ``width`` apart, centred on the grasp centre, and close along the grasp axis. Each
jaw's pad is a square of half-size ``pad_half_m`` (the finger radius) sampled by a grid of parallel
rays; the jaw's contact is the earliest hit of its pad, with that triangle's normal. A grasp has
contacts only if both jaws touch before they meet. Everything is vectorised over grasps.

The square is centred on the grasp centre, so it reaches ``pad_half_m`` (10 mm) past it along the
approach: exactly to the simulated YuMi fingertips at the default ``gripper.finger_tip_beyond_m``
(10 mm), beyond them with shorter fingers (5 mm, protocol version 1's default), where the model
can then hold an object by a part no finger touches. ``pad_tip_m`` (off by default, the paper's
model) ends the pad there when the approach is known (judging a grasp; the 4-DOF planar sampler).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .raycast import Raycaster
from .wrench import tangent_basis


class ContactConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    pad_half_m: float = Field(0.01, ge=0, description="half-size of the jaw pad (YuMi finger radius 0.01 m)")
    pad_grid: int = Field(3, ge=1, description="rays per pad side")
    patch_tol_m: float = Field(2e-4, ge=0, description="pad rays this close to the first touch share the contact")
    pad_tip_m: float | None = Field(
        None,
        ge=0,
        description="where the pad ends past the grasp centre along the approach (None: pad_half_m, the "
        "symmetric pad; the gripper's finger_tip_beyond_m keeps the pad on the finger)",
    )


@dataclass
class Contacts:
    points: np.ndarray  # (b, 2, 3) jaw 0 then jaw 1
    normals: np.ndarray  # (b, 2, 3) unit inward normals
    found: np.ndarray  # (b,) both jaws touch
    travel: np.ndarray  # (b, 2) how far each jaw moved before touching (inf: nothing between the jaws)
    back_face: np.ndarray  # (b,) a jaw's first hit faces away: it started inside a closed mesh
    # with ``patches=True``: every pad ray's hit (b, 2, k, 3), inward normal (b, 2, k, 3) and distance
    # travelled (b, 2, k; inf when it hits nothing between the jaws)
    ray_points: np.ndarray | None = None
    ray_normals: np.ndarray | None = None
    ray_travel: np.ndarray | None = None

    def patch(self, tol_m: float) -> np.ndarray:
        """(b, 2, k) bool: the pad rays within ``tol_m`` of their jaw's first touch (``patches=True``)."""
        return np.isfinite(self.ray_travel) & (self.ray_travel <= self.travel[..., None] + tol_m)


def pad_offsets(cfg: ContactConfig, along_approach: bool = False) -> np.ndarray:
    """Pad ray offsets (k, 2): across the jaw (y), then along the approach (z; toward the fingertips
    when ``along_approach``, where ``pad_tip_m`` ends the pad)."""
    if cfg.pad_grid == 1 or cfg.pad_half_m == 0:
        return np.zeros((1, 2))
    s = np.linspace(-cfg.pad_half_m, cfg.pad_half_m, cfg.pad_grid)
    tip = cfg.pad_half_m if cfg.pad_tip_m is None or not along_approach else min(cfg.pad_half_m, cfg.pad_tip_m)
    sz = np.linspace(-cfg.pad_half_m, tip, cfg.pad_grid)
    g = np.stack(np.meshgrid(s, sz, indexing="ij"), axis=-1).reshape(-1, 2)
    return g


def jaw_contacts(
    caster: Raycaster,
    centers: np.ndarray,
    axes: np.ndarray,
    width: float,
    cfg: ContactConfig,
    approach: np.ndarray | None = None,
    patches: bool = False,
) -> Contacts:
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = len(centers)
    if approach is not None:
        z = np.asarray(approach, dtype=float).reshape(-1, 3)
        z = z - np.einsum("ij,ij->i", z, a)[:, None] * a
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        y = np.cross(z, a)
    else:
        y, z = tangent_basis(a)
    off = pad_offsets(cfg, along_approach=approach is not None)  # (k, 2)
    pad = off[None, :, 0, None] * y[:, None, :] + off[None, :, 1, None] * z[:, None, :]  # (b, k, 3)
    points = np.zeros((b, 2, 3))
    normals = np.zeros((b, 2, 3))
    dist = np.zeros((b, 2))
    back = np.zeros(b, dtype=bool)
    if patches:
        k = len(off)
        r_pts, r_nrm, r_t = np.zeros((b, 2, k, 3)), np.zeros((b, 2, k, 3)), np.full((b, 2, k), np.inf)
    for j, sign in enumerate((1.0, -1.0)):
        d = sign * a
        start = centers - d * (width / 2.0)
        origins = start[:, None, :] + pad
        t, tri = caster.first_hits(origins, np.broadcast_to(d[:, None, :], origins.shape))
        # a first hit that faces away (on a closed mesh): this jaw starts inside the object
        raw_first = np.argmin(t, axis=1)
        raw_tri = tri[np.arange(b), raw_first]
        raw_hit = np.isfinite(t[np.arange(b), raw_first])
        raw_facing = np.einsum("ij,ij->i", caster.face_normals[np.where(raw_hit, raw_tri, 0)], d)
        back |= raw_hit & (raw_facing > 0) & bool(caster.mesh.is_watertight)
        t = np.where(t <= width, t, np.inf)  # beyond the other jaw's start: not between the jaws
        tb = t.min(axis=1)
        dist[:, j] = tb
        # the contact patch: every pad ray that lands within `patch_tol_m` of the first touch
        # (a flat face touches all at once); its centroid and mean outward normal
        inpatch = np.isfinite(t) & (t <= tb[:, None] + cfg.patch_tol_m)
        w = inpatch.astype(float)
        nw = np.maximum(w.sum(axis=1, keepdims=True), 1.0)
        hits = origins + d[:, None, :] * np.where(np.isfinite(t), t, 0.0)[..., None]
        points[:, j] = (hits * w[..., None]).sum(axis=1) / nw
        fn = caster.face_normals[np.where(tri >= 0, tri, 0)]  # (b, k, 3)
        facing = np.einsum("ikj,ij->ik", fn, d)
        n_out = np.where((facing > 0)[..., None], -fn, fn)
        n_mean = (n_out * w[..., None]).sum(axis=1)
        n_norm = np.linalg.norm(n_mean, axis=1, keepdims=True)
        normals[:, j] = -n_mean / np.where(n_norm > 0, n_norm, 1.0)
        if patches:
            r_pts[:, j], r_nrm[:, j], r_t[:, j] = hits, -n_out, t
    found = np.isfinite(dist).all(axis=1) & (dist.sum(axis=1) <= width + 1e-9)
    if patches:
        return Contacts(points, normals, found, dist, back, r_pts, r_nrm, r_t)
    return Contacts(points, normals, found, dist, back)
