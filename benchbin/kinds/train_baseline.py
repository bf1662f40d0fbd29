"""``benchbin run`` of a training protocol with ``train.kind: svm`` or ``rf``: fit the baseline on the
fc4 features of the GQ-CNN ``train.init`` for the protocol's training split, score it on the
validation split, and write its card + skops parameters (``benchbin.learn.baseline_card``).

The split is the one GQ-CNN training protocols use (``split_rows``, seeded by the protocol seed), so
a baseline fitted on a Dex-Net 2.1 dataset is scored on the rows the fine-tuned GQ-CNN was validated
on. ``train.baseline`` holds ``BaselineConfig`` fields (``seed`` defaults to the protocol seed) and
``feature_dtype`` (``baselines.fit_params`` checks them; fp32 or bf16: the features it is fitted on
and, recorded in the card, the ones the policy predicts with). With ``tune`` on (version 4's
default) the fit sweeps the settings the paper leaves unsaid on a selection split of the training
rows first (``baseline_fit``); the chosen values are printed, and recorded in the card
(``training.tuning``) and ``train.json``. A fit takes minutes and is deterministic, so there are no
checkpoints: ``--resume`` fits again. The run folder (``--out``) gets ``train.json``: what was
fitted on what, the sweep, and the validation accuracy and AP.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..errors import InputError
from ..learn.baseline_card import save_baseline
from ..learn.baselines import evaluate, fit_baseline, fit_params
from ..protocol.resolve import protocol_hash
from .train_inputs import data_summary, load_split, manifest_sha256, protocol_label, resolve_path


def run_baseline_fit(
    protocol,
    source: str,
    out_dir: Path,
    workers: int = 1,
    resume: bool = False,
    progress: bool = True,
    executor: str = "local",
) -> Path:
    """Fit the protocol's baseline; returns the baseline card's path."""
    spec = protocol.train
    base = Path(source).resolve().parent
    out_dir = Path(out_dir)
    if not resume and (out_dir / "train.json").exists():
        raise InputError(f"{out_dir}: holds a fitted baseline already; fit again with --resume or pick another --out")
    params = fit_params(spec.kind, spec.baseline, protocol.seed, f"{source}: train.baseline")
    feature_card = resolve_path(base, spec.init)
    ds_path, tr, va = load_split(protocol, base, workers, executor, progress)
    t0 = time.perf_counter()
    baseline = fit_baseline(spec.kind, feature_card, tr, **params)
    fit_s = time.perf_counter() - t0
    tuning = baseline.fit_info.tuning
    if progress and tuning is not None:
        print(f"{spec.kind}: {tuning.summary()}", file=sys.stderr, flush=True)
    scores = evaluate(baseline, va)
    if progress:
        print(
            f"{spec.kind} fitted on {len(tr)} datapoints in {fit_s:.0f} s: validation accuracy "
            f"{scores['accuracy']:.4f}, AP {scores['ap']}",
            file=sys.stderr,
            flush=True,
        )
    manifest_hash = manifest_sha256(ds_path)
    card = save_baseline(
        baseline,
        resolve_path(base, spec.out_dir),
        spec.model_name,
        protocol=protocol_label(source),
        protocol_hash=protocol_hash(protocol),
        dataset_manifest_hash=manifest_hash,
        val_accuracy=scores["accuracy"],
        val_ap=scores["ap"],
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = {
        "model_card": str(card),
        "kind": spec.kind,
        "feature_model": str(feature_card),
        **data_summary(ds_path, manifest_hash, spec, tr, va),
        "config": baseline.config.model_dump(mode="json"),
        "feature_dtype": baseline.extractor.dtype,
        "tuning": None if tuning is None else tuning.model_dump(mode="json"),
        "fit_s": fit_s,
        "validation": {"val_accuracy": scores["accuracy"], "val_ap": scores["ap"]},
    }
    (out_dir / "train.json").write_text(json.dumps(summary, indent=2) + "\n")
    return card
