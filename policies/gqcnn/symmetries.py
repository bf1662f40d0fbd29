"""q averaged over a grasp's symmetries: the crop, its 180-degree rotation and its two mirror images.

A parallel-jaw grasp's crop has the grasp axis along its middle row and the centre at its centre
(``benchbin.vision.crop``), so the crop rotated by 180 degrees is the crop of the same grasp with
the jaws swapped, and each mirror image (rows or columns reversed) is the crop of the mirrored
scene, whose grasp quality is the same (the gripper is mirror-symmetric and physics is mirror
invariant). The GQ-CNN is trained with these flips as augmentation, so it should be invariant to
them, but it is not exactly (fine-tuning on cached conv features sees only ``feature_copies``
augmented draws of each crop): the mean of its probabilities over the four views is a four-member
ensemble that costs four passes. The
order of views is fixed, so results are deterministic.
"""

from __future__ import annotations

import numpy as np


def symmetric_views(crops: np.ndarray, n: int) -> np.ndarray:
    """(n * len(crops), H, W): the crops as given, then (n >= 2) rotated by 180 degrees, then (n = 4)
    with rows reversed and with columns reversed."""
    if n not in (1, 2, 4):
        raise ValueError(f"symmetries must be 1, 2 or 4, not {n!r}")
    views = [crops, crops[:, ::-1, ::-1], crops[:, ::-1, :], crops[:, :, ::-1]][:n]
    return np.ascontiguousarray(np.concatenate(views, axis=0)) if n > 1 else crops


def symmetric_q(scorer, crops: np.ndarray, depth_m: np.ndarray, n: int) -> np.ndarray:
    """(len(crops),) mean predicted probability over ``n`` symmetric views, in one ``predict`` call."""
    if n == 1:
        return scorer.predict(crops, depth_m)
    q = scorer.predict(symmetric_views(crops, n), np.tile(depth_m, n))
    return q.reshape(n, len(crops)).mean(axis=0, dtype=np.float64).astype(np.float32)
