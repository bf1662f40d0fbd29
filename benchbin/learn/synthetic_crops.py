"""Synthetic separable GQ-CNN training crops, for the training tests and bench/gpu (here, beside
ArrayData, because benchbin.testing may not import learn): label 1 is an object (a bump 2-4 cm high)
on the table at ``centre``, label 0 the flat table."""

from __future__ import annotations

import numpy as np

from benchbin.learn.data import ArrayData


def bump_data(n: int, seed: int, name: str = "synthetic", centre=(15.5, 15.5), noisy: bool = False) -> ArrayData:
    """``n`` crops (half of each label, shuffled by ``seed``); an off-centre ``centre`` makes the
    flips change the crop."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:32, :32]
    label = (np.arange(n) % 2).astype(np.uint8)
    rng.shuffle(label)
    table = 0.7 + rng.normal(0, 0.01, n)
    h = rng.uniform(0.02, 0.04, n) * label
    blob = np.exp(-((yy - centre[0]) ** 2 + (xx - centre[1]) ** 2) / (2 * 4.0**2))
    crops = (table[:, None, None] - h[:, None, None] * blob).astype(np.float32)
    return ArrayData(crops, (table - 0.01).astype(np.float32), label, name=name, noisy=noisy)
