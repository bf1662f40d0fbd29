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


def grasp_crops(
    depth: np.ndarray, centers_px: np.ndarray, angles_rad: np.ndarray, out_px: int = OUT_PX, crop_px: int = CROP_PX
) -> np.ndarray:
    """(n, out_px, out_px) float32 crops of ``depth`` (H, W) centred on ``centers_px`` ((n, 2) as
    (u, v)) with each grasp axis (image angle, radians) along the middle row.

    (A plan crops hundreds of grasps: the sample coordinates are outer sums of a row and a column
    term per crop, and the arithmetic runs in place.)"""
    d = np.asarray(depth, dtype=np.float32)
    h, w = d.shape
    centers = np.asarray(centers_px, dtype=np.float64).reshape(-1, 2)
    angles = np.asarray(angles_rad, dtype=np.float64).reshape(-1)
    if len(angles) != len(centers):
        raise ValueError(f"{len(centers)} centres but {len(angles)} angles")
    n = len(centers)
    if n == 0:
        return np.zeros((0, out_px, out_px), np.float32)
    r = (np.arange(out_px) - (out_px - 1) / 2.0) * (crop_px / out_px)
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    # output pixel (i, j) of crop k: u = cu_k + (c_k r_j - s_k r_i), v = cv_k + (s_k r_j + c_k r_i)
    u = centers[:, 0, None, None] + ((c * r)[:, None, :] - (s * r)[:, :, None])
    v = centers[:, 1, None, None] + ((s * r)[:, None, :] + (c * r)[:, :, None])
    np.clip(u, 0, w - 1, out=u)
    np.clip(v, 0, h - 1, out=v)
    u0 = np.floor(u)
    v0 = np.floor(v)
    np.minimum(u0, w - 2 if w > 1 else 0, out=u0)
    np.minimum(v0, h - 2 if h > 1 else 0, out=v0)
    fu = (u - u0).astype(np.float32)
    fv = (v - v0).astype(np.float32)
    i00 = v0.astype(np.intp)
    i00 *= w
    i00 += u0.astype(np.intp)
    du, dv = (1 if w > 1 else 0), (w if h > 1 else 0)  # the neighbour's offset (none on a 1-pixel side)
    flat = d.reshape(-1)
    top, b = flat[i00], flat[i00 + du]
    bot, e = flat[i00 + dv], flat[i00 + (du + dv)]
    b -= top
    b *= fu
    top += b  # top = a + (b - a) fu
    e -= bot
    e *= fu
    bot += e
    bot -= top
    bot *= fv
    top += bot
    return top
