"""Antipodal grasp candidates from a depth image (Dex-Net 2.0's depth-image sampler).

Edges are pixels where the depth gradient of the smoothed, downsampled image exceeds a threshold;
the in-plane surface normal at an edge is the gradient direction (pointing away from the nearer
surface). A pair (p1, p2) is a candidate when the line between them lies inside both friction cones
(half-angle arctan mu) and its metric width fits the gripper. Vectorised over pairs.
"""

from __future__ import annotations

import itertools

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy import ndimage
from scipy.spatial import cKDTree

from ..types import CameraIntrinsics, Grasp2D


class AntipodalConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    friction: float = Field(0.8, gt=0, description="mu of the friction-cone test")
    smoothing_sigma_px: float = Field(1.0, ge=0)
    downsample: int = Field(2, ge=1)
    gradient_threshold_m: float = Field(0.0025, gt=0, description="per downsampled pixel")
    border_px: int = Field(45, ge=0, description="grasp centres at least this far from the image border")
    depth_offset_m: list[float] = Field([0.005, 0.04], description="grasp depth below the centre pixel")
    min_width_px: float = Field(2.0, ge=0)
    max_anchors: int = Field(1500, gt=0, description="edge pixels used as first contacts")
    max_pairs: int = Field(200000, gt=0)


@dataclass
class Candidates:
    p1: np.ndarray  # (n, 2) pixel (u, v)
    p2: np.ndarray
    center: np.ndarray  # (n, 2)
    angle: np.ndarray  # (n,)
    width_m: np.ndarray  # (n,) contact distance in metres
    antipodality: np.ndarray  # (n,) in [0, 1]: 1 = axis along both normals

    def __len__(self) -> int:
        return len(self.angle)

    def take(self, idx) -> "Candidates":
        return Candidates(*(getattr(self, f)[idx] for f in ("p1", "p2", "center", "angle", "width_m", "antipodality")))


def edges(depth: np.ndarray, cfg: AntipodalConfig) -> tuple[np.ndarray, np.ndarray]:
    """Edge pixels (n, 2) as (u, v) at full resolution and their unit in-plane normals (n, 2)."""
    sm = ndimage.gaussian_filter(depth, cfg.smoothing_sigma_px) if cfg.smoothing_sigma_px > 0 else depth
    k = cfg.downsample
    ds = sm[::k, ::k]
    gy, gx = np.gradient(ds)
    mag = np.hypot(gx, gy)
    vv, uu = np.nonzero(mag > cfg.gradient_threshold_m)
    normals = np.stack([gx[vv, uu], gy[vv, uu]], axis=1) / mag[vv, uu, None]
    return np.stack([uu * k, vv * k], axis=1).astype(np.float64), normals


def _window(region: np.ndarray, cfg: AntipodalConfig) -> tuple[int, int, int, int]:
    """Rows r0:r1 and columns c0:c1 of the image around ``region`` within which ``edges`` of the
    window equal ``edges`` of the whole image at every pixel of the region: widened by the smoothing
    kernel's radius and two downsampled pixels (the gradient's neighbours), starting on the
    downsampling grid."""
    k = cfg.downsample
    radius = int(4.0 * cfg.smoothing_sigma_px + 0.5) if cfg.smoothing_sigma_px > 0 else 0  # scipy's truncate 4
    margin = radius + 2 * k
    rows, cols = np.flatnonzero(region.any(axis=1)), np.flatnonzero(region.any(axis=0))
    r0 = max(0, rows[0] - margin) // k * k
    c0 = max(0, cols[0] - margin) // k * k
    return r0, rows[-1] + margin + 1, c0, cols[-1] + margin + 1


def sample_antipodal(
    depth: np.ndarray,
    mask: np.ndarray,
    intr: CameraIntrinsics,
    max_width_m: float,
    cfg: AntipodalConfig,
    rng: np.random.Generator,
) -> Candidates:
    """All candidate pairs found from up to ``max_anchors`` random edge pixels (hole-free depth).

    Edges are found in a window around the region (the same edges as on the whole image, in the
    time of the window), and the pair tests run on 1-D component arrays (tens of thousands of pairs
    per image)."""
    H, W = depth.shape
    empty = Candidates(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0))
    if not mask.any():
        return empty
    # keep edges near the heap: within the mask dilated by three pixels
    near = ndimage.binary_dilation(mask, iterations=3)
    r0, r1, c0, c1 = _window(near, cfg)
    pts, nrm = edges(depth[r0:r1, c0:c1], cfg)
    if len(pts) < 2:
        return empty
    pts += (c0, r0)
    keep = near[pts[:, 1].astype(int), pts[:, 0].astype(int)]
    pts, nrm = pts[keep], nrm[keep]
    if len(pts) < 2:
        return empty
    zmin = float(depth[mask].min())
    max_px = max_width_m * intr.fx / max(zmin, 1e-6)
    tree = cKDTree(pts)
    n_anchor = min(cfg.max_anchors, len(pts))
    anchors = rng.choice(len(pts), size=n_anchor, replace=False)
    neigh = tree.query_ball_point(pts[anchors], r=max_px)
    counts = np.fromiter((len(x) for x in neigh), dtype=np.int64, count=n_anchor)
    if counts.sum() == 0:
        return empty
    i = np.repeat(anchors, counts)
    j = np.fromiter(itertools.chain.from_iterable(neigh), dtype=np.int64, count=int(counts.sum()))
    if len(i) > cfg.max_pairs:
        sel = rng.choice(len(i), size=cfg.max_pairs, replace=False)
        i, j = i[sel], j[sel]
    pu, pv, nu, nv = pts[:, 0], pts[:, 1], nrm[:, 0], nrm[:, 1]
    du, dv = pu[j] - pu[i], pv[j] - pv[i]
    dist = np.hypot(du, dv)
    ok = dist >= max(cfg.min_width_px, 1e-9)
    i, j, du, dv, dist = i[ok], j[ok], du[ok], dv[ok], dist[ok]
    vu, vv = du / dist, dv / dist
    cos_a = 1.0 / np.sqrt(1.0 + cfg.friction**2)  # cos(arctan mu)
    c1 = -(vu * nu[i] + vv * nv[i])  # force at p1 along +v vs inward normal -n1
    ok = c1 >= cos_a
    i, j, vu, vv, dist, c1 = i[ok], j[ok], vu[ok], vv[ok], dist[ok], c1[ok]
    c2 = vu * nu[j] + vv * nv[j]  # force at p2 along -v vs inward normal -n2
    ok = c2 >= cos_a
    i, j, vu, vv, dist, c1, c2 = i[ok], j[ok], vu[ok], vv[ok], dist[ok], c1[ok], c2[ok]
    cen_u, cen_v = (pu[i] + pu[j]) / 2.0, (pv[i] + pv[j]) / 2.0
    cu, cv = np.round(cen_u).astype(int), np.round(cen_v).astype(int)
    b = cfg.border_px
    ok = (cu >= b) & (cu < W - b) & (cv >= b) & (cv < H - b)
    cu_c, cv_c = np.clip(cu, 0, W - 1), np.clip(cv, 0, H - 1)
    ok &= mask[cv_c, cu_c]
    width_m = dist * depth[cv_c, cu_c] / intr.fx
    ok &= width_m <= max_width_m
    idx = np.flatnonzero(ok)
    angle = np.mod(np.arctan2(vv[idx], vu[idx]), np.pi)
    anti = (np.minimum(c1[idx], c2[idx]) - cos_a) / (1.0 - cos_a)
    center = np.stack([cen_u[idx], cen_v[idx]], axis=1)
    return Candidates(pts[i[idx]], pts[j[idx]], center, angle, width_m[idx], np.clip(anti, 0.0, 1.0))


def to_grasp(
    c: Candidates, k: int, depth: np.ndarray, opening_m: float, cfg: AntipodalConfig, rng: np.random.Generator
) -> Grasp2D:
    u, v = c.center[k]
    z = float(depth[int(round(v)), int(round(u))]) + rng.uniform(*cfg.depth_offset_m)
    return Grasp2D((float(u), float(v)), float(c.angle[k]), z, opening_m)
