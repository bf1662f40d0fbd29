"""Training and frozen-conv fine-tuning of the GQ-CNN (Dex-Net 2.0 / 2.1 protocols).

``train(model, train_data, val_data, config, checkpoint_dir)`` trains ``model`` in place and
returns a ``TrainResult`` with the per-epoch validation curve (also written to
``checkpoint_dir/curve.json``).

Optimisation, as the 2017 gqcnn trainer: SGD with momentum 0.9 on the mean softmax cross-entropy,
L2 regularisation 5e-4 on every weight and bias (SGD weight decay: the gradient of
lambda * sum(w^2) / 2, which TF added to the loss), learning rate 0.01 decayed x0.95 in a staircase
every ``decay_epochs`` (0.66) epochs of samples: ``lr = 0.01 * 0.95 ** floor(step * batch /
(decay_epochs * n_train))``. Each epoch visits the training set in a fresh random order, in
``n_train // batch`` full batches (the remainder of the permutation is left out that epoch).
Online augmentation (``augment.py``) is applied to every training batch.

Normalisation: before training, the scalar image mean/std over all training pixels and the gripper
depth mean/std are computed and stored in the model (``normalization="from_data"``, the default
for full training). Frozen-conv fine-tuning keeps the base model's statistics by default
(``"keep"``): its conv filters were learnt on inputs normalised with them.

Frozen-conv fine-tuning (Dex-Net 2.1: conv layers from the 2.0 model, fc3, pc1, fc4, fc5 trained,
10 epochs, lr 0.01 x0.95 per epoch; ``fine_tune_config()``): the conv layers are frozen and their
output is computed **once** for the training set (bf16, 32 KiB per crop, in memory or in a
memmap file in ``checkpoint_dir``), so training touches only the head. Per-step augmentation is
then impossible; instead ``feature_copies`` K copies of the training set's features are cached,
each copy an independently augmented draw of every crop (when ``augment`` is set), and epoch e
trains on copy e mod K. K = 1 with augmentation = one fixed augmented draw; ``augment: null`` =
the raw crops (then K must be 1). ``feature_copies: "symmetries"``: the four symmetries of each
crop (after the augmentation's noise, if any), each row drawing one per step from ``[seed, 4,
step]``, which is online flipping exactly. Memory: K x 32 KiB per training crop.

Determinism: the weights come from the model passed in; the epoch order from
``SeedSequence([seed, 1, epoch])``, the augmentation of global step s from ``[seed, 2, s]``, the
cached copy k's augmentation from ``[seed, 3, k, chunk]``. No global random state is touched, and
no random state needs saving: a resumed run recomputes the same streams.

Precision and speed: ``bf16`` trains under ``torch.autocast`` (bf16 matrix products, fp32 master
weights, momentum and loss); ``channels_last`` uses oneDNN's preferred layout; ``compile`` wraps the
training forward in ``torch.compile`` (full training only; the first steps compile, tens of
seconds). Figures in ``bench/perf/bench_gqcnn.py``.

Checkpoints (``checkpoint.py``: safetensors + JSON, atomic): every ``checkpoint_every_s`` seconds
(after the step that crosses it; 0 = every step) and at each epoch end after validation (the
epoch's last step is saved there, not twice). They hold
the model, the momentum buffers, the step/epoch counters, the loss sums of the running epoch and
the curve. ``resume=True`` continues from the last checkpoint; the result equals the uninterrupted
run bit for bit (same seed, same thread count, fp32; bf16 too, on the same CPU). ``epochs`` and
``checkpoint_every_s`` may change between a run and its resumption; any other config change, or
different data, is refused.

The parts, a module each: ``train_config.py`` (TrainConfig, config_hash), ``train_loop.py`` (the
epoch loop: schedule, steps, validation), ``train_checkpoint.py`` (what a checkpoint holds, resuming),
``feature_cache.py`` (the frozen-conv features), ``train_result.py`` (EpochStats, TrainResult); their
public names are importable from here.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from benchbin.errors import InputError
from benchbin.learn.checkpoint import has_checkpoint
from benchbin.learn.data import ArrayData
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.infer import check_bf16_supported
from benchbin.learn.train_checkpoint import BEST
from benchbin.learn.train_config import RESUMABLE_CHANGES, TrainConfig, config_from_dict, config_hash, fine_tune_config
from benchbin.learn.train_loop import TrainingRun
from benchbin.learn.train_result import EpochStats, TrainResult

# the training API, importable from here as before the split
__all__ = [
    "BEST",
    "RESUMABLE_CHANGES",
    "EpochStats",
    "TrainConfig",
    "TrainResult",
    "config_from_dict",
    "config_hash",
    "data_statistics",
    "fine_tune_config",
    "train",
]


def data_statistics(data: ArrayData, chunk: int = 8192) -> dict[str, float]:
    """Image mean/std over every pixel and gripper-depth mean/std (float64, shifted sums, one pass)."""
    n = len(data)
    if n == 0:
        raise InputError(f"{data.name}: crops: no samples")
    shift = float(np.mean(data.crops[: min(n, 256)], dtype=np.float64))
    s1 = s2 = 0.0
    for start in range(0, n, chunk):
        c = np.asarray(data.crops[start : start + chunk], dtype=np.float64) - shift
        s1 += float(c.sum())
        s2 += float(np.square(c).sum())
    count = n * data.crops.shape[1] * data.crops.shape[2]
    im_mean = shift + s1 / count
    im_var = max(s2 / count - (s1 / count) ** 2, 0.0)
    d = np.asarray(data.depth_m, dtype=np.float64)
    stats = {"im_mean": im_mean, "im_std": math.sqrt(im_var), "pose_mean": float(d.mean()), "pose_std": float(d.std())}
    if not math.isfinite(im_mean) or not math.isfinite(im_var):
        raise InputError(f"{data.name}: crops: contain non-finite values (pixel mean {im_mean!r})")
    for key, fieldname in (("im_std", "crops"), ("pose_std", "depth_m")):
        if stats[key] <= 0:
            raise InputError(f"{data.name}: {fieldname}: constant over the training set (std 0): cannot normalise")
    return stats


def check_cuda_available() -> None:
    """InputError unless torch sees a CUDA device (``device: cuda``)."""
    if not torch.cuda.is_available():
        raise InputError(
            "train config: device: cuda, but torch sees no CUDA device (a CPU build of torch, or no GPU); "
            "use device: cpu"
        )


def train(
    model: GQCNN,
    train_data: ArrayData,
    val_data: ArrayData,
    config: TrainConfig,
    checkpoint_dir: str | Path,
    resume: bool = False,
    log: Callable[[dict], None] | None = None,
) -> TrainResult:
    """Train ``model`` in place (fp32 master weights; bf16 autocast when ``config.bf16``).

    ``checkpoint_dir`` must hold no checkpoint unless ``resume`` is True, and must hold one if it is.
    ``log`` receives event dicts: "step" (step, epoch, loss, lr, samples, time_s), "epoch" (an
    EpochStats as a dict), "checkpoint", "resume", "features_cached".
    """
    if not isinstance(model, GQCNN):
        raise InputError(f"train needs a GQCNN (got {type(model).__name__})")
    if not isinstance(config, TrainConfig):
        raise InputError(f"train needs a TrainConfig (got {type(config).__name__})")
    for label, data in (("train_data", train_data), ("val_data", val_data)):
        if not isinstance(data, ArrayData):
            raise InputError(f"{label} must be an ArrayData (got {type(data).__name__})")
    if len(val_data) == 0:
        raise InputError(f"{val_data.name}: the validation set is empty")
    if len(train_data) < config.batch_size:
        raise InputError(
            f"{train_data.name}: {len(train_data)} training samples, fewer than one batch "
            f"(batch_size {config.batch_size})"
        )
    bad = [name for name, p in model.named_parameters() if p.dtype != torch.float32]
    if bad:
        raise InputError(f"train needs an fp32 model (master weights); {bad[0]} is {model.get_parameter(bad[0]).dtype}")
    symmetries = config.feature_copies == "symmetries"
    if config.frozen_conv and config.augment is None and not symmetries and config.feature_copies > 1:
        raise InputError(
            f"train config: feature_copies: {config.feature_copies} identical copies without "
            f"augmentation; set augment or feature_copies: 1"
        )
    if config.frozen_conv and config.compile:
        raise InputError(
            "train config: compile: only implemented for full training, not for the "
            "frozen-conv head (got compile: true with frozen_conv: true)"
        )
    if not config.frozen_conv and config.feature_copies != 1:
        raise InputError(f"train config: feature_copies: only used with frozen_conv (got {config.feature_copies})")
    if config.device == "cuda":
        check_cuda_available()
    elif config.bf16:
        check_bf16_supported()
    checkpoint_dir = Path(checkpoint_dir)
    if resume and not has_checkpoint(checkpoint_dir):
        raise InputError(f"{checkpoint_dir}: no checkpoint to resume from (checkpoint.json missing)")
    if not resume and has_checkpoint(checkpoint_dir):
        raise InputError(
            f"{checkpoint_dir}: already holds a checkpoint; pass resume=True to continue it, or use an empty folder"
        )
    checkpoint_dir.mkdir(parents=True, exist_ok=True)
    log = log or (lambda event: None)

    frozen_before = {name: p.requires_grad for name, p in model.named_parameters()}
    if config.frozen_conv:
        for p in model.conv_parameters():
            p.requires_grad_(False)
    if config.channels_last:
        model.to(memory_format=torch.channels_last)
    model.to(config.device)
    run = TrainingRun(model, train_data, val_data, config, checkpoint_dir, log)
    try:
        if resume:
            run.restore()
        else:
            mode = config.normalization
            if mode == "auto":
                mode = "keep" if config.frozen_conv else "from_data"
            if mode == "from_data":
                model.set_normalization(**data_statistics(train_data))
        run.run()
        if config.keep_best and run.best_epoch is not None:
            run.restore_best()
    finally:
        run.close()
        model.to("cpu")
        if config.channels_last:
            model.to(memory_format=torch.contiguous_format)
        for name, p in model.named_parameters():
            p.requires_grad_(frozen_before[name])
    return TrainResult(
        curve=list(run.curve),
        steps=run.global_step,
        normalization=model.normalization(),
        checkpoint_dir=checkpoint_dir,
        config=config,
        best_epoch=run.best_epoch,
    )
