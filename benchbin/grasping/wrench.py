"""Soft-finger contact wrenches and the Ferrari-Canny epsilon metric (Ferrari & Canny 1992).

Each contact contributes the edges of its Coulomb friction cone, discretised into ``cone_edges``
faces (forces n + mu (cos t t1 + sin t t2) with unit inward normal n), their torques about the object
origin (the centre of mass) times the torque scaling, and for soft fingers the two torsional wrenches
(0, +-pi r^2 mu n x torque scaling). Epsilon is the radius of the largest origin-centred ball inside
the convex hull of all wrenches: the smallest facet distance when the origin is interior, else 0.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.spatial import ConvexHull, QhullError


class MetricConfig(BaseModel):
    """Wrench-space model (Dex-Net's example config; the supplement's values where they agree)."""

    model_config = ConfigDict(extra="forbid")
    cone_edges: int = Field(8, ge=3)
    soft_fingers: bool = True
    contact_radius_m: float = Field(0.005, ge=0, description="soft-finger torsion patch radius")
    torque_scaling: float = Field(1000.0, gt=0, description="Dex-Net 2.0: 1000")
    threshold: float = Field(0.002, ge=0, description="delta: robust epsilon above this = success")


def tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents orthogonal to each (unit) normal in ``n`` (..., 3)."""
    ref = np.where(np.abs(n[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = np.cross(n, ref)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return t1, np.cross(n, t1)


def grasp_wrenches(points: np.ndarray, normals: np.ndarray, mu: np.ndarray, cfg: MetricConfig) -> np.ndarray:
    """Wrench sets for a batch of grasps.

    points, normals: (b, c, 3) contact points and unit inward normals (object frame); mu: (b,).
    Returns (b, c * (cone_edges + 2 if soft), 6).
    """
    b, c, _ = points.shape
    k = cfg.cone_edges
    theta = 2 * np.pi * np.arange(k) / k
    t1, t2 = tangent_basis(normals)
    m = np.asarray(mu, dtype=float).reshape(b, 1, 1, 1)
    tang = (
        np.cos(theta)[None, None, :, None] * t1[:, :, None, :] + np.sin(theta)[None, None, :, None] * t2[:, :, None, :]
    )
    forces = normals[:, :, None, :] + m * tang  # (b, c, k, 3)
    torques = np.cross(points[:, :, None, :], forces) * cfg.torque_scaling
    w = np.concatenate([forces, torques], axis=-1).reshape(b, c * k, 6)
    if cfg.soft_fingers:
        tors = np.pi * cfg.contact_radius_m**2 * m[:, :, 0] * normals * cfg.torque_scaling  # (b, c, 3)
        z = np.zeros_like(tors)
        soft = np.concatenate([np.concatenate([z, tors], -1), np.concatenate([z, -tors], -1)], axis=1)
        w = np.concatenate([w, soft], axis=1)
    return w


try:  # scipy's Qhull wrapper without ConvexHull's bookkeeping: ~100 us less per hull
    from scipy.spatial._qhull import _Qhull
except ImportError:  # pragma: no cover - a scipy without the private class: same result, slower
    _Qhull = None


def _facet_offsets(w: np.ndarray, options: str) -> np.ndarray:
    """Offsets of the hull's facet planes (unit normal . x + offset <= 0 inside)."""
    if _Qhull is None:
        return ConvexHull(w, qhull_options=options).equations[:, -1]
    q = _Qhull(b"i", np.ascontiguousarray(w, dtype=np.float64), options.encode(), required_options=b"Qt")
    try:
        return q.get_simplex_facet_array()[2][:, -1]
    finally:
        q.close()


def epsilon_of_wrenches(w: np.ndarray) -> float:
    """Ferrari-Canny epsilon of one wrench set (n, 6): 0 when the origin is not strictly inside."""
    try:
        offsets = _facet_offsets(w, "Q0 Qt")
    except QhullError:
        sv = np.linalg.svd(w, compute_uv=False)
        if sv[-1] <= 1e-9 * sv[0]:
            return 0.0  # the wrenches span fewer than 6 dimensions: no 6-D ball fits
        try:
            offsets = _facet_offsets(w, "QJ")  # full-dimensional but nearly degenerate: joggle
        except QhullError:
            return 0.0
    d = -offsets.max()
    return float(d) if d > 0 else 0.0


def axis_in_cones(p1, n1, p2, n2, mu) -> np.ndarray:
    """Exact necessary condition for two-contact force closure: the line between the contacts lies
    inside both (circular) friction cones. Vectorised; inward normals."""
    v = p2 - p1
    norm = np.linalg.norm(v, axis=-1)
    v = v / np.where(norm > 0, norm, 1.0)[..., None]
    cos_a = 1.0 / np.sqrt(1.0 + np.square(mu))
    return (
        (np.einsum("...i,...i", v, n1) >= cos_a - 1e-9) & (np.einsum("...i,...i", -v, n2) >= cos_a - 1e-9) & (norm > 0)
    )


def epsilon(points: np.ndarray, normals: np.ndarray, mu: np.ndarray, cfg: MetricConfig) -> np.ndarray:
    """Epsilon for a batch of two-contact grasps: points, normals (b, 2, 3), mu (b,)."""
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (points.shape[0],))
    out = np.zeros(points.shape[0])
    ok = (mu > 0) & np.isfinite(points).all(axis=(1, 2))
    ok &= axis_in_cones(points[:, 0], normals[:, 0], points[:, 1], normals[:, 1], mu) if points.shape[1] == 2 else ok
    idx = np.flatnonzero(ok)
    if idx.size:
        ws = grasp_wrenches(points[idx], normals[idx], mu[idx], cfg)
        for i, w in zip(idx, ws):
            out[i] = epsilon_of_wrenches(w)
    return out
