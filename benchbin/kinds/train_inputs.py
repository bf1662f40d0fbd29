"""What a training or classification protocol learns from: its dataset (built first by the
dataset protocol it names when missing, finished when a killed build left it incomplete), split
image- or object-wise by the protocol seed, as arrays.

The split is the one every training protocol uses (``split_rows``), so a classification protocol
with the same seed, split and fraction scores on the rows a trained model was validated on.
"""

from __future__ import annotations

import hashlib
import logging
import time
from pathlib import Path

import numpy as np

from ..dataset.generate import generate_dataset
from ..dataset.reader import Dataset
from ..dataset.store import MANIFEST, read_manifest
from ..errors import DatasetError
from ..learn.data import ArrayData
from ..protocol import load_protocol
from .check import check_protocol

log = logging.getLogger("benchbin.learn")


def resolve_path(base: Path, rel: str) -> Path:
    p = Path(rel)
    return p if p.is_absolute() else (base / p).resolve()


def protocol_label(source: str) -> str:
    """The protocol's path relative to the repository root when inside it (cards are portable)."""
    path = Path(source).resolve()
    root = Path(__file__).resolve().parents[2]  # the checkout: benchbin/kinds/ is two below it
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


def ensure_dataset(spec, base: Path, workers: int, executor: str, progress: bool) -> Path:
    """The dataset folder; built by its dataset protocol when it does not exist yet, and finished
    (its generation resumed, the protocol hash checked) when a killed build left it incomplete:
    a model is never trained on part of a dataset."""
    path = resolve_path(base, spec.dataset.path)
    incomplete = (path / MANIFEST).exists() and not read_manifest(path).get("complete")
    if (path / MANIFEST).exists() and not incomplete:
        return path
    if spec.dataset.protocol is None:
        if incomplete:
            raise DatasetError(
                f"train.dataset.path: {path} is an incomplete dataset (its generation was killed "
                "or is still running) and train.dataset.protocol names no protocol to finish it: "
                f"resume it with `benchbin run DATASET_PROTOCOL --out {path} --resume`"
            )
        raise DatasetError(
            f"train.dataset.path: {path} is not a dataset and train.dataset.protocol names no protocol to build it"
        )
    src = resolve_path(base, spec.dataset.protocol)
    dp = load_protocol(src, spec.dataset.set)
    check_protocol(dp, str(src))  # as `benchbin run` checks it: its plugins and params, before any job
    log.warning("%s the dataset %s with %s first", "finishing the incomplete" if incomplete else "building", path, src)
    generate_dataset(
        dp,
        str(src),
        path,
        workers=workers,
        resume=incomplete,
        progress=progress,
        executor=executor,
        overrides=spec.dataset.set,
    )
    return path


def split_rows(ds, spec, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The seeded split of the training protocols (a classification protocol with the same seed,
    split and fraction scores on the same validation rows)."""
    train, val = ds.split(by=spec.split, val_fraction=spec.val_fraction, seed=seed)
    if getattr(spec, "max_datapoints", None) is not None:
        train, val = train[train < spec.max_datapoints], val[val < spec.max_datapoints]
    return np.sort(train), np.sort(val)


def rendered_with_noise(ds) -> bool:
    """Did the dataset's generation add the sensor's depth noise to its images? (Its manifest's
    resolved protocol says: ``noise.enabled``.) DatasetError when the manifest does not say."""
    meta = ds.manifest.get("meta") or {}
    noise = (meta.get("protocol") or {}).get("noise") if meta.get("protocol_resolved") else None
    if not isinstance(noise, dict) or not isinstance(noise.get("enabled"), bool):
        raise DatasetError(
            f"{ds.path}: manifest.json: meta.protocol.noise.enabled: not recorded, so whether the images hold "
            "depth noise is unknown; set train.config.depth_noise to always or never"
        )
    return noise["enabled"]


# a split whose crops exceed this is read from a memmap file (Dataset.pack) instead of memory: the
# paper's 6.7 million Dex-Net 2.0 crops are 27 GB; the numbers trained on are the same either way
STREAM_ABOVE_BYTES = 4 * 2**30


def array_data(ds, rows: np.ndarray, name: str, noisy: bool = False, pack_to: Path | None = None):
    """The rows as ArrayData: in memory, or with ``pack_to`` set and the crops over
    ``STREAM_ABOVE_BYTES``, their crops in the memmap file ``pack_to`` (written chunk by chunk)."""
    h, w = ds.crop_shape or (0, 0)
    if pack_to is not None and len(rows) * h * w * 4 > STREAM_ABOVE_BYTES:
        log.warning(
            "%s: %d crops (%.1f GB) read from %s, not memory", name, len(rows), len(rows) * h * w * 4e-9, pack_to
        )
        crops = ds.pack(rows, pack_to)
        small = ds.arrays(rows, ("depth_m", "label"))
        depth, label = small["depth_m"], small["label"]
    else:
        v = ds.view(rows)
        crops, depth, label = np.ascontiguousarray(v.crops, dtype=np.float32), v.depth_m, v.label
    return ArrayData(crops, np.asarray(depth, dtype=np.float32), np.asarray(label, dtype=np.uint8), name, noisy=noisy)


def load_split(
    protocol,
    base: Path,
    workers: int,
    executor: str,
    progress: bool,
    noise_flag: bool = False,
    pack_dir: Path | None = None,
):
    """(dataset folder, training ArrayData, validation ArrayData) of a training protocol: the
    dataset (built first when missing) split by ``split_rows``; an empty side is a DatasetError.
    ``noise_flag``: mark the arrays ``noisy`` as the manifest says (``rendered_with_noise``);
    ``pack_dir``: where a split too large for memory is written (``array_data``)."""
    spec = protocol.train
    ds_path = ensure_dataset(spec, base, workers, executor, progress)
    ds = Dataset.open(ds_path)
    train_rows, val_rows = split_rows(ds, spec, protocol.seed)
    if len(val_rows) == 0 or len(train_rows) == 0:
        raise DatasetError(
            f"{ds_path}: the {spec.split}-wise split leaves an empty side "
            f"({len(train_rows)} train, {len(val_rows)} validation)"
        )
    t0 = time.perf_counter()
    noisy = rendered_with_noise(ds) if noise_flag else False
    packs = (None, None) if pack_dir is None else (Path(pack_dir) / "crops-train.npy", Path(pack_dir) / "crops-val.npy")
    tr = array_data(ds, train_rows, f"{ds_path} (train)", noisy, packs[0])
    va = array_data(ds, val_rows, f"{ds_path} (validation)", noisy, packs[1])
    log.info("loaded %d training and %d validation datapoints in %.1f s", len(tr), len(va), time.perf_counter() - t0)
    return ds_path, tr, va


def manifest_sha256(ds_path: Path) -> str:
    """The dataset manifest's sha256, which cards and train.json record."""
    return hashlib.sha256((ds_path / "manifest.json").read_bytes()).hexdigest()


def data_summary(ds_path: Path, manifest_hash: str, spec, tr, va) -> dict:
    """What train.json says of the data a model or baseline learned from: the dataset, its
    manifest's hash, the split and both sides' sizes and positive rates."""
    return {
        "dataset": str(ds_path),
        "dataset_manifest_sha256": manifest_hash,
        "split": spec.split,
        "train_datapoints": int(len(tr)),
        "val_datapoints": int(len(va)),
        "train_positive_rate": float(tr.label.mean()),
        "val_positive_rate": float(va.label.mean()),
    }
