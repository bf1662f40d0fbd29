"""Which pixels are above the table, for images without a segmask (real sensors, tilted views).

The table is the dominant plane of the point cloud (RANSAC, seeded), refined by least squares on its
inliers; a pixel is "above the table" when it is nearer the camera than the plane by more than a
threshold.
"""

from __future__ import annotations

import numpy as np

from ..types import CameraIntrinsics


def fit_table_plane(
    points: np.ndarray, rng: np.random.Generator, iterations: int = 200, inlier_m: float = 0.004
) -> tuple[np.ndarray, float]:
    """Plane (unit normal n, offset d) with n·x + d = 0, normal pointing toward the camera (d > 0)."""
    best, best_count = None, -1
    n_pts = len(points)
    for _ in range(iterations):
        a, b, c = points[rng.choice(n_pts, 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n = n / norm
        d = -n @ a
        count = int((np.abs(points @ n + d) < inlier_m).sum())
        if count > best_count:
            best, best_count = (n, d), count
    n, d = best
    inliers = points[np.abs(points @ n + d) < inlier_m]
    centroid = inliers.mean(axis=0)
    _, _, vt = np.linalg.svd(inliers - centroid, full_matrices=False)
    n = vt[2]
    d = -n @ centroid
    if d < 0:  # camera (origin) on the positive side
        n, d = -n, -d
    return n, float(d)


def above_table_mask(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    rng: np.random.Generator,
    threshold_m: float = 0.01,
    max_points: int = 4000,
) -> np.ndarray:
    valid = depth > 0
    pts = intrinsics.deproject(depth)
    vv, uu = np.nonzero(valid)
    pick = rng.choice(len(vv), size=min(max_points, len(vv)), replace=False)
    n, d = fit_table_plane(pts[vv[pick], uu[pick]], rng)
    height = pts @ n + d  # signed distance toward the camera
    return valid & (height > threshold_m)


def heap_mask(depth: np.ndarray, intrinsics: CameraIntrinsics, segmask, rng: np.random.Generator) -> np.ndarray:
    """The observation's segmask if it has one, else the pixels above the fitted table plane."""
    if segmask is not None:
        return np.asarray(segmask, dtype=bool) & (depth > 0)
    return above_table_mask(depth, intrinsics, rng)
