"""The Dex-Net 2.0 depth noise model.

1. Multiplicative: the whole image times one Gamma(shape, scale) sample (mean 1 for 1000 x 0.001).
2. Correlated: with probability ``gp_prob``, a grid of N(0, gp_sigma_m) values, one per
   ``gp_grid_px`` pixels, upsampled bicubically to the image and added to pixels > 0.

The upsampling is a precomputed separable operator ``A @ g @ B.T``, exactly what
``scipy.ndimage.zoom(order=3)`` gives, in well under a millisecond.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy import ndimage


@lru_cache(maxsize=16)
def upsample_operator(n_out: int, n_in: int) -> np.ndarray:
    """(n_out, n_in) matrix M with M @ x == scipy.ndimage.zoom(x, n_out / n_in, order=3)."""
    eye = np.eye(n_in)
    cols = [ndimage.zoom(eye[j], n_out / n_in, order=3, mode="reflect") for j in range(n_in)]
    M = np.stack(cols, axis=1)
    assert M.shape[0] == n_out, (M.shape, n_out)
    return np.ascontiguousarray(M.astype(np.float32))


def grid_shape(height: int, width: int, spacing: int) -> tuple[int, int]:
    return max(2, math.ceil(height / spacing)), max(2, math.ceil(width / spacing))


def gp_field(height: int, width: int, spacing: int, sigma: float, rng: np.random.Generator) -> np.ndarray:
    gh, gw = grid_shape(height, width, spacing)
    g = rng.normal(0.0, sigma, size=(gh, gw)).astype(np.float32)
    return upsample_operator(height, gh) @ g @ upsample_operator(width, gw).T


def apply_noise(depth: np.ndarray, spec, rng: np.random.Generator) -> np.ndarray:
    """A noisy copy of ``depth`` (metres, 0 = no return stays 0)."""
    if not spec.enabled:
        return depth.copy()
    out = depth * np.float32(rng.gamma(spec.gamma_shape, spec.gamma_scale))
    if spec.gp_sigma_m > 0 and rng.random() < spec.gp_prob:
        valid = out > 0
        field = gp_field(depth.shape[0], depth.shape[1], spec.gp_grid_px, spec.gp_sigma_m, rng)
        out = np.where(valid, out + field, 0.0)
        out[out < 0] = 0.0
    return out.astype(np.float32)
