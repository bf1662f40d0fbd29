"""The train kind: a GQ-CNN trained or fine-tuned on the protocol's dataset, with checkpoints in
the run folder, written as a model card + weights; or, with ``train.kind: svm`` / ``rf``, a feature
baseline fitted (``train_baseline.py``).

The run folder (``--out``) holds ``checkpoints/`` (resumable with ``--resume``), ``curve.json``
(per-epoch validation loss, accuracy and AP) and ``train.json`` (what was trained on what). The
model goes to ``train.out_dir/<model_name>.json`` + ``.safetensors``, its card naming the training
protocol (path relative to the repository when it lies inside it) and its hash, the dataset
manifest's sha256, and the validation accuracy and AP of the epoch it holds (the last, or with
``keep_best`` the best, whose number ``train.json`` records as ``best_epoch``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..errors import InputError, ProtocolError
from ..learn.baselines import fit_params
from ..learn.train import config_from_dict
from ..protocol.resolve import protocol_hash
from .base import RunResult, ProtocolKind, RunOptions
from .train_baseline import run_baseline_fit
from .train_inputs import data_summary, load_split, manifest_sha256, protocol_label, resolve_path


class TrainKind(ProtocolKind):
    name = "train"
    section = "train"

    def check(self, protocol, file: str, base_dir: Path) -> dict:
        t = protocol.train
        config_from_dict(t.config, f"{file}: train.config")
        if t.kind is not None:
            fit_params(t.kind, t.baseline, protocol.seed, f"{file}: train.baseline")
        ref = t.dataset
        ds = base_dir / ref.path
        if not (ds / "manifest.json").exists() and ref.protocol is None:
            raise ProtocolError(file, "train.dataset", f"{ds} is not a dataset and no 'protocol' builds it")
        if ref.protocol is not None and not (base_dir / ref.protocol).is_file():
            raise ProtocolError(file, "train.dataset.protocol", "file not found", ref.protocol)
        if t.init is not None and not (base_dir / t.init).is_file():
            raise ProtocolError(file, "train.init", "model card not found (train it first)", t.init)
        return {}

    def describe(self, protocol, summary: dict) -> list[str]:
        t = protocol.train
        if t.kind is not None:
            return [
                f"  name: {summary['name']}, fits the {t.kind} baseline {t.model_name!r} (into {t.out_dir}) on the "
                f"fc4 features of {t.init} for the dataset {t.dataset.path}, seed {protocol.seed}"
            ]
        return [
            f"  name: {summary['name']}, trains model {t.model_name!r} (into {t.out_dir}) on the dataset "
            f"{t.dataset.path}{' from ' + t.init if t.init else ' from scratch'}, seed {protocol.seed}"
        ]

    def run(self, protocol, source: str, out: Path, opts: RunOptions) -> RunResult:
        t0 = time.perf_counter()
        card = run_training(
            protocol,
            source,
            out,
            workers=opts.workers,
            resume=opts.resume,
            progress=opts.progress,
            executor=opts.executor,
        )
        summary = json.loads((Path(out) / "train.json").read_text())
        best = summary.get("best_epoch")  # keep_best: the epoch whose weights the card holds
        final = (
            summary["validation"] if "validation" in summary else summary["curve"][(best or len(summary["curve"])) - 1]
        )
        which = f"epoch {best} of {len(summary['curve'])} (keep_best), " if best else ""
        line = (
            f"model written to {card} in {time.perf_counter() - t0:.1f} s (run {out}): {which}validation "
            f"accuracy {final['val_accuracy']:.4f}, AP {final['val_ap']}"
        )
        return RunResult(path=card, lines=[line], payload={"model_card": str(card), "run_dir": str(out), **final})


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
    import torch  # here: the trials and dataset kinds never pay for importing it

    from ..learn.card import load_model, save_model
    from ..learn.gqcnn import GQCNN
    from ..learn.train import config_from_dict, train

    spec = protocol.train
    if spec.kind is not None:  # an SVM/RF baseline on a GQ-CNN's features
        return run_baseline_fit(
            protocol, source, out_dir, workers=workers, resume=resume, progress=progress, executor=executor
        )
    base = Path(source).resolve().parent
    out_dir = Path(out_dir)
    ckpt = out_dir / "checkpoints"
    if not resume and ckpt.exists() and any(ckpt.iterdir()):
        raise InputError(f"{out_dir}: holds a training run already; continue it with --resume or pick another --out")
    config = config_from_dict({"seed": protocol.seed, **spec.config}, f"{source}: train.config")
    ds_path, tr, va = load_split(
        protocol, base, workers, executor, progress, config.depth_noise == "if_clean", pack_dir=out_dir
    )
    if spec.init is not None:
        model = load_model(resolve_path(base, spec.init))
    else:
        model = GQCNN(torch.Generator().manual_seed(int(protocol.seed)), fc5_bias=config.fc5_bias)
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

    manifest_hash = manifest_sha256(ds_path)
    summary_of_data = data_summary(ds_path, manifest_hash, spec, tr, va)
    try:
        result = train(model, tr, va, config, ckpt, resume=resume, log=report)
    finally:  # a split packed to disk (train_inputs.array_data) is remade from the dataset if needed
        del tr, va
        for packed in out_dir.glob("crops-*.npy"):
            packed.unlink()
    final = result.chosen  # the epoch whose weights are saved: the last, or the best with keep_best
    card = save_model(
        model,
        resolve_path(base, spec.out_dir),
        spec.model_name,
        weights_dtype=spec.weights_dtype,
        protocol=protocol_label(source),
        protocol_hash=protocol_hash(protocol),
        dataset_manifest_hash=manifest_hash,
        val_accuracy=float(final.val_accuracy),
        val_ap=None if final.val_ap is None else float(final.val_ap),
    )
    summary = {
        "model_card": str(card),
        **summary_of_data,
        "config": json.loads(config.model_dump_json()),
        "steps": result.steps,
        "curve": [e.__dict__ for e in result.curve],
        **({"best_epoch": result.best_epoch} if result.best_epoch else {}),
    }
    (out_dir / "train.json").write_text(json.dumps(summary, indent=2) + "\n")
    return card
