"""``benchbin quantize``'s data: which rows of a dataset calibrate a GQ-CNN's int8 path and which
measure its cost (``benchbin.learn.int8_calibration`` does the rest).

The dataset is split image-wise with the seed (``Dataset.split``, a fifth of the images to
validation, as the training protocols' default); ``rows`` training rows calibrate and ``val_rows``
validation rows measure, each taken evenly spaced over its side (no randomness beyond the split).
When the dataset was rendered without depth noise (its manifest says so), the training's Gamma and
Gaussian-process noise is added to both, drawn from the seed, so the crops look like what the
model sees in a plan.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchbin.dataset.reader import Dataset
from benchbin.errors import InputError
from benchbin.kinds.train_inputs import manifest_sha256, rendered_with_noise
from benchbin.learn.augment import AugmentConfig, augment_crops, without_symmetries
from benchbin.learn.card import load_model
from benchbin.learn.int8_calibration import Int8Calibration, calibrate

VAL_FRACTION = 0.2


def _evenly(rows: np.ndarray, n: int) -> np.ndarray:
    if len(rows) <= n:
        return rows
    return rows[np.linspace(0, len(rows) - 1, n).round().astype(int)]


def _arrays(ds: Dataset, rows: np.ndarray, noise: bool, rng: np.random.Generator):
    v = ds.view(rows)
    x = np.ascontiguousarray(v.crops, dtype=np.float32)
    if noise:
        x = augment_crops(x, without_symmetries(AugmentConfig()), rng)
    return x, np.asarray(v.depth_m, dtype=np.float32), np.asarray(v.label, dtype=np.uint8)


def dataset_rows(dataset: str | Path, rows: int, val_rows: int, seed: int = 0):
    """((crops, depths) to calibrate on, (crops, depths, labels) to measure on, the source's
    fields) of ``dataset`` (see the module docstring)."""
    if rows < 1 or val_rows < 1:
        raise InputError(f"quantize: rows and val_rows must be >= 1 (got {rows}, {val_rows})")
    ds_path = Path(dataset)
    if not (ds_path / "manifest.json").is_file():
        raise InputError(f"{ds_path}: not a dataset (no manifest.json)")
    ds = Dataset.open(ds_path)
    if ds.crop_shape != (32, 32):
        raise InputError(f"{ds_path}: crops are {ds.crop_shape}, the GQ-CNN takes 32 x 32")
    noise = not rendered_with_noise(ds)
    train, val = ds.split(by="image", val_fraction=VAL_FRACTION, seed=seed)
    train, val = _evenly(np.sort(train), rows), _evenly(np.sort(val), val_rows)
    rng = np.random.default_rng(seed)
    cx, cz, _ = _arrays(ds, train, noise, rng)
    vx, vz, vy = _arrays(ds, val, noise, rng)
    source = {
        "dataset": str(ds_path),
        "dataset_manifest_sha256": manifest_sha256(ds_path),
        "rows": len(train),
        "depth_noise": noise,
        "seed": seed,
    }
    return (cx, cz), (vx, vz, vy), source


def quantize_from_dataset(
    card_path: str | Path, dataset: str | Path, *, rows: int = 2000, val_rows: int = 20000, seed: int = 0
) -> Int8Calibration:
    """The int8 calibration of the card's model from ``dataset``'s rows (see the module docstring)."""
    calib, val, source = dataset_rows(dataset, rows, val_rows, seed)
    return calibrate(card_path, load_model(card_path), calib, val, source)
