"""Online augmentation of GQ-CNN training crops (Dex-Net 2.0's ``_distort``, vectorised).

In this order, each crop independently:

1. multiplicative noise: the crop times one Gamma(shape 1000, scale 0.001) sample (mean 1, std
   0.032), always applied (as the gqcnn code does; the gripper depth z is not scaled), unless
   ``gamma_shape`` is None;
2. Gaussian-process noise, with probability 0.5: an 8 x 8 grid of N(0, 0.005 m) values upsampled to
   32 x 32 bicubically (the same operator as the simulator's depth noise, ``benchbin.sim.noise``),
   added to the pixels > 0;
3. symmetries, each with probability 0.5: a 180-degree rotation, a left-right flip, an up-down flip.
   The crop's grasp axis is its middle row, centred (``benchbin.vision.crop``): every one of these
   maps the jaw contacts onto jaw contacts of the same grasp, so the label is kept.

All random numbers come from the ``numpy.random.Generator`` passed in, drawn in a fixed order and
amount whatever the coin flips say, so a batch's augmentation depends only on that generator.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from benchbin.errors import InputError
from benchbin.sim.noise import upsample_operator


class AugmentConfig(BaseModel):
    """Online augmentation parameters (the Dex-Net 2.0 training defaults)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    gamma_shape: float | None = Field(1000.0, gt=0, description="None: no multiplicative noise")
    gamma_scale: float = Field(0.001, gt=0)
    gp_grid: int = Field(8, ge=2, le=32, description="GP grid points per side before upsampling")
    gp_sigma_m: float = Field(0.005, ge=0)
    gp_prob: float = Field(0.5, ge=0, le=1)
    rotate180_prob: float = Field(0.5, ge=0, le=1)
    flip_lr_prob: float = Field(0.5, ge=0, le=1)
    flip_ud_prob: float = Field(0.5, ge=0, le=1)


SYMMETRIES = 4  # the crop, its left-right and up-down flips, and both (the 180-degree rotation)


def without_noise(config: AugmentConfig) -> AugmentConfig:
    """``config`` with its Gamma and Gaussian-process depth noise off (the symmetries kept)."""
    return config.model_copy(update={"gamma_shape": None, "gp_prob": 0.0})


def without_symmetries(config: AugmentConfig) -> AugmentConfig:
    """``config`` with its flips and rotation off (the noise kept)."""
    return config.model_copy(update={"rotate180_prob": 0.0, "flip_lr_prob": 0.0, "flip_ud_prob": 0.0})


def symmetry(crops: np.ndarray, k: int) -> np.ndarray:
    """Symmetry ``k`` of (n, H, W) crops: 0 as they are, 1 left-right flipped, 2 up-down flipped,
    3 both (rotated 180 degrees). Each maps a grasp's crop onto a crop of the same grasp."""
    if k not in range(SYMMETRIES):
        raise InputError(f"symmetry: k must be 0-{SYMMETRIES - 1} (got {k!r})")
    out = crops
    if k & 1:
        out = out[:, :, ::-1]
    if k & 2:
        out = out[:, ::-1, :]
    return np.ascontiguousarray(out)


def augment_crops(crops: np.ndarray, config: AugmentConfig, rng: np.random.Generator) -> np.ndarray:
    """An augmented float32 copy of ``crops`` (n, H, W), in metres."""
    crops = np.asarray(crops)
    if crops.ndim != 3:
        raise InputError(f"augment_crops needs crops of shape (n, H, W) (got {crops.shape})")
    n, h, w = crops.shape
    gamma = rng.gamma(config.gamma_shape or 1.0, config.gamma_scale, size=n).astype(np.float32)
    gp_on = rng.random(n) < config.gp_prob
    grid = rng.normal(0.0, config.gp_sigma_m, size=(n, config.gp_grid, config.gp_grid)).astype(np.float32)
    rot = rng.random(n) < config.rotate180_prob
    lr = rng.random(n) < config.flip_lr_prob
    ud = rng.random(n) < config.flip_ud_prob

    out = crops.astype(np.float32, copy=True)
    if config.gamma_shape is not None:
        out *= gamma[:, None, None]
    if gp_on.any() and config.gp_sigma_m > 0:
        A = upsample_operator(h, config.gp_grid)
        B = upsample_operator(w, config.gp_grid)
        field = np.einsum("ij,njk,lk->nil", A, grid[gp_on], B, optimize=True).astype(np.float32)
        sel = out[gp_on]
        out[gp_on] = np.where(sel > 0, sel + field, sel)
    # a 180-degree rotation is both flips; compose the three into one flip per axis
    flip_cols = rot ^ lr
    flip_rows = rot ^ ud
    out[flip_cols] = out[flip_cols, :, ::-1]
    out[flip_rows] = out[flip_rows, ::-1, :]
    return out
