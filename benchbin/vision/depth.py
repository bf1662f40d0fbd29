"""Checking and repairing depth images from simulators and real sensors.

Conventions: metres, 0 = no return. NaN is read as "no return" too (PhoXi-class sensors write NaN
for holes); infinities, negative values and millimetre images are errors.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy import ndimage

from ..errors import DepthImageError
from ..types import CameraIntrinsics, intrinsics_problem

MAX_DEPTH_M = 20.0


def check_depth(depth, intrinsics: CameraIntrinsics | None = None, source: str = "depth image") -> np.ndarray:
    """A float32 (H, W) copy with holes as 0, or DepthImageError saying what is wrong."""
    arr = np.asarray(depth)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim != 2:
        raise DepthImageError(f"{source}: expected an H x W (or H x W x 1) array, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise DepthImageError(f"{source}: expected numbers, got dtype {arr.dtype}")
    if intrinsics is not None and arr.shape != (intrinsics.height, intrinsics.width):
        raise DepthImageError(
            f"{source}: shape {arr.shape[0]}x{arr.shape[1]} (HxW) does not match the intrinsics' "
            f"{intrinsics.height}x{intrinsics.width}"
        )
    d = arr.astype(np.float32)
    if np.isinf(d).any():
        raise DepthImageError(f"{source}: {int(np.isinf(d).sum())} pixels are infinite")
    d[np.isnan(d)] = 0.0
    if (d < 0).any():
        raise DepthImageError(f"{source}: {int((d < 0).sum())} pixels are negative (min {float(d.min()):.4g})")
    valid = d > 0
    if not valid.any():
        raise DepthImageError(f"{source}: no valid pixels (all zero or NaN)")
    # the units check needs a typical depth, not the exact median: every 4th pixel each way is 16 x
    # faster (a plan checks its image every time), the whole image when that grid has no valid pixel
    grid = d[::4, ::4]
    sub = grid[grid > 0]
    med = float(np.median(sub if sub.size else d[valid]))
    if med > MAX_DEPTH_M:
        raise DepthImageError(f"{source}: median depth {med:.4g} is not in metres (millimetres? divide by 1000)")
    if valid.mean() < 0.05:
        raise DepthImageError(f"{source}: only {100 * valid.mean():.1f}% of pixels have depth")
    return d


def fill_holes(depth: np.ndarray) -> np.ndarray:
    """Holes (0) take the value of the nearest valid pixel."""
    holes = depth <= 0
    if not holes.any():
        return depth
    idx = ndimage.distance_transform_edt(holes, return_distances=False, return_indices=True)
    return depth[tuple(idx)]


def load_intrinsics(path: str | Path) -> CameraIntrinsics:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise DepthImageError(f"{path}: file not found") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise DepthImageError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise DepthImageError(f"{path}: expected a JSON object with fx, fy, cx, cy, width, height")
    if "fx" not in data and "_fx" in data:  # autolab_core's .intr files (gqcnn's calib/): "_fx", "_cx", ...
        data = {k[1:]: v for k, v in data.items() if k.startswith("_")}
    missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height") if k not in data]
    if missing:
        raise DepthImageError(f"{path}: missing {', '.join(missing)}")
    try:
        vals = {k: float(data[k]) for k in ("fx", "fy", "cx", "cy")}
        w, h = int(data["width"]), int(data["height"])
    except (TypeError, ValueError) as exc:
        raise DepthImageError(f"{path}: intrinsics must be numbers: {exc}") from None
    problem = intrinsics_problem(vals["fx"], vals["fy"], vals["cx"], vals["cy"], w, h)
    if problem:  # the one rule of benchbin.types.CameraIntrinsics, as a typed error naming the file
        raise DepthImageError(f"{path}: {problem}")
    return CameraIntrinsics(vals["fx"], vals["fy"], vals["cx"], vals["cy"], w, h)


def load_depth(path: str | Path, intrinsics: CameraIntrinsics | None = None) -> np.ndarray:
    path = Path(path)
    try:
        arr = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise DepthImageError(f"{path}: file not found") from None
    except (OSError, ValueError) as exc:
        raise DepthImageError(f"{path}: not a .npy array: {exc}") from None
    return check_depth(arr, intrinsics, str(path))


def load_segmask(path: str | Path, shape: tuple[int, int]) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        img = np.asarray(Image.open(path))
    except FileNotFoundError:
        raise DepthImageError(f"{path}: file not found") from None
    except (OSError, UnidentifiedImageError) as exc:
        raise DepthImageError(f"{path}: cannot read image: {exc}") from None
    if img.ndim == 3:
        img = img[..., :3].max(axis=2) if img.shape[2] >= 3 else img[..., 0]
    if img.shape != shape:
        raise DepthImageError(f"{path}: segmask is {img.shape[0]}x{img.shape[1]}, depth is {shape[0]}x{shape[1]}")
    mask = img > 0
    if not mask.any():
        raise DepthImageError(f"{path}: segmask is empty")
    return mask
