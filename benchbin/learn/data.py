"""What GQ-CNN training reads: three aligned arrays (numpy arrays or memmaps), nothing else.

Any dataset store can be adapted to ``ArrayData``; training never imports a storage module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchbin.errors import InputError
from benchbin.learn.gqcnn import IM_SIZE


@dataclass(frozen=True)
class ArrayData:
    """``crops`` (n, 32, 32) float32 depth (m), ``depth_m`` (n,) gripper depth (m), ``label`` (n,)
    uint8 in {0, 1}. ``name`` labels error messages (e.g. the dataset folder and split). ``noisy``:
    the crops' depth already holds the sensor noise (a dataset rendered with it); training's
    ``depth_noise: if_clean`` then adds none. Arrays made by hand are clean unless they say so."""

    crops: np.ndarray
    depth_m: np.ndarray
    label: np.ndarray
    name: str = "data"
    noisy: bool = False

    def __post_init__(self):
        c, d, y = self.crops, self.depth_m, self.label
        if not isinstance(self.noisy, bool):
            raise InputError(f"{self.name}: noisy: must be true or false (got {self.noisy!r})")
        for field, arr in (("crops", c), ("depth_m", d), ("label", y)):
            if not isinstance(arr, np.ndarray):
                raise InputError(f"{self.name}: {field}: must be a numpy array or memmap (got {type(arr).__name__})")
        if c.ndim != 3 or c.shape[1:] != (IM_SIZE, IM_SIZE):
            raise InputError(f"{self.name}: crops: must have shape (n, {IM_SIZE}, {IM_SIZE}) (got {c.shape})")
        if c.dtype != np.float32:
            raise InputError(f"{self.name}: crops: must be float32 metres (got {c.dtype})")
        n = c.shape[0]
        if d.shape != (n,) or not np.issubdtype(d.dtype, np.floating):
            raise InputError(f"{self.name}: depth_m: must be a float array of shape ({n},) (got {d.dtype} {d.shape})")
        if y.shape != (n,) or y.dtype != np.uint8:
            raise InputError(f"{self.name}: label: must be uint8 of shape ({n},) (got {y.dtype} {y.shape})")
        bad = np.flatnonzero(y > 1)
        if bad.size:
            raise InputError(f"{self.name}: label: must be 0 or 1 (got {int(y[bad[0]])} at index {int(bad[0])})")
        if not np.all(np.isfinite(d)):
            i = int(np.flatnonzero(~np.isfinite(d))[0])
            raise InputError(f"{self.name}: depth_m: must be finite (got {d[i]!r} at index {i})")

    def __len__(self) -> int:
        return int(self.crops.shape[0])
