"""``benchbin run`` of a training protocol: read (or first build) its dataset, split it, train or
fine-tune a GQ-CNN with checkpoints in the run folder, and write the final model card + weights.

The run folder (``--out``) holds ``checkpoints/`` (resumable with ``--resume``), ``curve.json``
(per-epoch validation loss, accuracy and AP) and ``train.json`` (what was trained on what). The
model goes to ``train.out_dir/<model_name>.json`` + ``.safetensors``, its card naming the training
protocol (path relative to the repository when it lies inside it) and its hash, the dataset
manifest's sha256, and the validation accuracy and AP of the epoch it holds (the last, or with
``keep_best`` the best, whose number ``train.json`` records as ``best_epoch``).
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import DatasetError, InputError

log = logging.getLogger("benchbin.learn")


def _resolve(base: Path, rel: str) -> Path:
    p = Path(rel)
    return p if p.is_absolute() else (base / p).resolve()


def _protocol_label(source: str) -> str:
    """The protocol's path relative to the repository root when inside it (cards are portable)."""
    path = Path(source).resolve()
    root = Path(__file__).resolve().parents[2]
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


def ensure_dataset(spec, base: Path, workers: int, executor: str, progress: bool) -> Path:
    """The dataset folder; built by its dataset protocol when it does not exist yet, and finished
    (its generation resumed, the protocol hash checked) when a killed build left it incomplete:
    a model is never trained on part of a dataset."""
    from ..dataset.store import MANIFEST, read_manifest

    path = _resolve(base, spec.dataset.path)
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
    from ..dataset.generate import generate_dataset
    from ..protocol import load_protocol
    from ..protocol.check import check_protocol

    src = _resolve(base, spec.dataset.protocol)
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


def array_data(ds, rows: np.ndarray, name: str):
    from .data import ArrayData

    v = ds.view(rows)
    return ArrayData(
        np.ascontiguousarray(v.crops, dtype=np.float32),
        np.asarray(v.depth_m, dtype=np.float32),
        np.asarray(v.label, dtype=np.uint8),
        name,
    )


def load_split(protocol, base: Path, workers: int, executor: str, progress: bool):
    """(dataset folder, training ArrayData, validation ArrayData) of a training protocol: the
    dataset (built first when missing) split by ``split_rows``; an empty side is a DatasetError."""
    from ..dataset.reader import Dataset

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
    tr = array_data(ds, train_rows, f"{ds_path} (train)")
    va = array_data(ds, val_rows, f"{ds_path} (validation)")
    log.info("loaded %d training and %d validation datapoints in %.1f s", len(tr), len(va), time.perf_counter() - t0)
    return ds_path, tr, va


def run_training(
    protocol,
    source: str,
    out_dir: Path,
    workers: int = 1,
    resume: bool = False,
    progress: bool = True,
    executor: str = "local",
) -> Path:
    """Train the protocol's model (or fit its baseline, ``train.kind``); returns the card's path."""
    import torch

    from ..protocol.resolve import protocol_hash
    from .card import load_model, save_model
    from .gqcnn import GQCNN
    from .train import config_from_dict, train

    spec = protocol.train
    if spec.kind is not None:  # an SVM/RF baseline on a GQ-CNN's features
        from .baseline_protocol import run_baseline_fit

        return run_baseline_fit(
            protocol, source, out_dir, workers=workers, resume=resume, progress=progress, executor=executor
        )
    base = Path(source).resolve().parent
    out_dir = Path(out_dir)
    ckpt = out_dir / "checkpoints"
    if not resume and ckpt.exists() and any(ckpt.iterdir()):
        raise InputError(f"{out_dir}: holds a training run already; continue it with --resume or pick another --out")
    config = config_from_dict({"seed": protocol.seed, **spec.config}, f"{source}: train.config")
    ds_path, tr, va = load_split(protocol, base, workers, executor, progress)
    if spec.init is not None:
        model = load_model(_resolve(base, spec.init))
    else:
        model = GQCNN(torch.Generator().manual_seed(int(protocol.seed)))
    ckpt.mkdir(parents=True, exist_ok=True)

    last = {"t": time.perf_counter(), "step": 0}

    def report(event: dict) -> None:
        if not progress:
            return
        if event.get("event") == "step":
            now = time.perf_counter()
            if now - last["t"] >= 60:
                rate = (event["step"] - last["step"]) * config.batch_size / (now - last["t"])
                print(
                    f"epoch {event['epoch']} step {event['step']}: loss {event['loss']:.4f}, lr {event['lr']:.5f}, "
                    f"{rate:.0f} crops/s",
                    file=sys.stderr,
                    flush=True,
                )
                last.update(t=now, step=event["step"])
        elif event.get("event") == "epoch":
            ap = event.get("val_ap")
            print(
                f"epoch {event['epoch']}: train loss {event['train_loss']:.4f}, val loss {event['val_loss']:.4f}, "
                f"accuracy {event['val_accuracy']:.4f}, AP {'n/a' if ap is None else f'{ap:.4f}'} "
                f"({event['elapsed_s']:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
        elif event.get("event") in ("checkpoint", "resume", "features_cached"):
            print(
                f"{event['event']}: " + ", ".join(f"{k} {v}" for k, v in event.items() if k != "event"),
                file=sys.stderr,
                flush=True,
            )

    result = train(model, tr, va, config, ckpt, resume=resume, log=report)
    final = result.chosen  # the epoch whose weights are saved: the last, or the best with keep_best
    manifest_hash = hashlib.sha256((ds_path / "manifest.json").read_bytes()).hexdigest()
    card = save_model(
        model,
        _resolve(base, spec.out_dir),
        spec.model_name,
        weights_dtype=spec.weights_dtype,
        protocol=_protocol_label(source),
        protocol_hash=protocol_hash(protocol),
        dataset_manifest_hash=manifest_hash,
        val_accuracy=float(final.val_accuracy),
        val_ap=None if final.val_ap is None else float(final.val_ap),
    )
    summary = {
        "model_card": str(card),
        "dataset": str(ds_path),
        "dataset_manifest_sha256": manifest_hash,
        "split": spec.split,
        "train_datapoints": int(len(tr)),
        "val_datapoints": int(len(va)),
        "train_positive_rate": float(tr.label.mean()),
        "val_positive_rate": float(va.label.mean()),
        "config": json.loads(config.model_dump_json()),
        "steps": result.steps,
        "curve": [e.__dict__ for e in result.curve],
        **({"best_epoch": result.best_epoch} if result.best_epoch else {}),
    }
    (out_dir / "train.json").write_text(json.dumps(summary, indent=2) + "\n")
    return card
