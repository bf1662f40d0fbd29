"""The depth crop a GQ-CNN sees for a grasp: the one function both the dataset generators and the
policies call, so training and planning see identical inputs.

Dex-Net 2.0's generator translates the image so the grasp centre is at the centre, rotates it so
the grasp axis lies along the middle row, crops 96 x 96 and resizes to 32 x 32 bilinearly. The
same map is computed here directly for every output pixel: output pixel (i, j) (row, column) of
an ``out_px`` crop samples the image at

    centre + R(angle) @ (scale * (j - (out_px - 1) / 2), scale * (i - (out_px - 1) / 2)),

with ``scale = crop_px / out_px`` (= 3), by bilinear interpolation. For a zero angle this is
exactly OpenCV's bilinear resize of the 96 x 96 crop (its sample points for a 1/3 downscale fall
on pixel centres), and rotation happens before resampling, so there is one interpolation, not two.
Samples outside the image take the nearest border pixel. Holes (0) should be filled first
(``benchbin.vision.depth.fill_holes``); this function does not look at values.
"""

from __future__ import annotations

import numpy as np

CROP_PX = 96
OUT_PX = 32


def crop_grid(angles_rad: np.ndarray, out_px: int = OUT_PX, crop_px: int = CROP_PX) -> tuple[np.ndarray, np.ndarray]:
    """Offsets (n, out, out) in u and v (pixels) of every output pixel from the grasp centre."""
    s = crop_px / out_px
    r = (np.arange(out_px) - (out_px - 1) / 2.0) * s
    jj, ii = np.meshgrid(r, r)  # jj varies along columns (the grasp axis), ii along rows
    c = np.cos(angles_rad)[:, None, None]
    n = np.sin(angles_rad)[:, None, None]
    du = c * jj - n * ii
    dv = n * jj + c * ii
    return du, dv


def grasp_crops(depth: np.ndarray, centers_px: np.ndarray, angles_rad: np.ndarray, out_px: int = OUT_PX,
                crop_px: int = CROP_PX) -> np.ndarray:
    """(n, out_px, out_px) float32 crops of ``depth`` (H, W) centred on ``centers_px`` ((n, 2) as
    (u, v)) with each grasp axis (image angle, radians) along the middle row."""
    d = np.asarray(depth, dtype=np.float32)
    h, w = d.shape
    centers = np.asarray(centers_px, dtype=np.float64).reshape(-1, 2)
    angles = np.asarray(angles_rad, dtype=np.float64).reshape(-1)
    if len(angles) != len(centers):
        raise ValueError(f"{len(centers)} centres but {len(angles)} angles")
    if len(centers) == 0:
        return np.zeros((0, out_px, out_px), np.float32)
    du, dv = crop_grid(angles, out_px, crop_px)
    u = np.clip(centers[:, 0, None, None] + du, 0, w - 1)
    v = np.clip(centers[:, 1, None, None] + dv, 0, h - 1)
    u0 = np.minimum(np.floor(u).astype(np.int64), w - 2 if w > 1 else 0)
    v0 = np.minimum(np.floor(v).astype(np.int64), h - 2 if h > 1 else 0)
    fu = (u - u0).astype(np.float32)
    fv = (v - v0).astype(np.float32)
    u1 = np.minimum(u0 + 1, w - 1)
    v1 = np.minimum(v0 + 1, h - 1)
    flat = d.reshape(-1)
    a = flat[v0 * w + u0]
    b = flat[v0 * w + u1]
    c = flat[v1 * w + u0]
    e = flat[v1 * w + u1]
    top = a + (b - a) * fu
    bot = c + (e - c) * fu
    return (top + (bot - top) * fv).astype(np.float32)
