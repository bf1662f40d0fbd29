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
the raw crops (then K must be 1). Memory: K x 32 KiB per training crop.

Determinism: the weights come from the model passed in; the epoch order from
``SeedSequence([seed, 1, epoch])``, the augmentation of global step s from ``[seed, 2, s]``, the
cached copy k's augmentation from ``[seed, 3, k, chunk]``. No global random state is touched, and
no random state needs saving: a resumed run recomputes the same streams.

Precision and speed: ``bf16`` trains under ``torch.autocast`` (bf16 matrix products, fp32 master
weights, momentum and loss); ``channels_last`` uses oneDNN's preferred layout; ``compile`` wraps the
training forward in ``torch.compile`` (full training only; the first steps compile, tens of
seconds). Figures in ``bench/bench_gqcnn.py``.

Checkpoints (``checkpoint.py``: safetensors + JSON, atomic): every ``checkpoint_every_s`` seconds
(after the step that crosses it; 0 = every step) and at each epoch end after validation (the
epoch's last step is saved there, not twice). They hold
the model, the momentum buffers, the step/epoch counters, the loss sums of the running epoch and
the curve. ``resume=True`` continues from the last checkpoint; the result equals the uninterrupted
run bit for bit (same seed, same thread count, fp32; bf16 too, on the same CPU). ``epochs`` and
``checkpoint_every_s`` may change between a run and its resumption; any other config change, or
different data, is refused.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from torch.nn import functional as F

from benchbin.errors import InputError, first_validation_problem
from benchbin.learn.augment import AugmentConfig, augment_crops
from benchbin.learn.checkpoint import has_checkpoint, load_checkpoint, save_checkpoint
from benchbin.learn.data import ArrayData
from benchbin.learn.gqcnn import CONV_FEATURES, GQCNN
from benchbin.learn.card import write_atomic

# config fields that may differ between a run and its resumption (they do not change the trajectory)
BEST = "best.safetensors"  # keep_best: the best epoch's model weights, in the checkpoint folder
RESUMABLE_CHANGES = frozenset({"epochs", "checkpoint_every_s", "feature_cache", "eval_batch_size"})


class TrainConfig(BaseModel):
    """GQ-CNN training parameters; the defaults are the Dex-Net 2.0 training run's (batch 64)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    epochs: int = Field(25, ge=1)
    batch_size: int = Field(64, ge=1)
    lr: float = Field(0.01, gt=0)
    momentum: float = Field(0.9, ge=0, lt=1)
    weight_decay: float = Field(5e-4, ge=0)
    decay_rate: float = Field(0.95, gt=0, le=1)
    decay_epochs: float = Field(0.66, gt=0, description="epochs of samples between learning-rate decays")
    frozen_conv: bool = False
    feature_copies: int = Field(1, ge=1, description="augmented copies of the cached conv features")
    feature_cache: Literal["memory", "disk"] = "memory"
    augment: AugmentConfig | None = AugmentConfig()
    normalization: Literal["auto", "from_data", "keep"] = "auto"
    bf16: bool = False
    channels_last: bool = False
    compile: bool = Field(False, description="torch.compile the training forward (full training only)")
    seed: int = 0
    checkpoint_every_s: float = Field(180.0, ge=0)
    eval_batch_size: int = Field(256, ge=1)
    keep_best: Literal["val_ap", "val_loss"] | None = Field(
        None,
        description="end with the weights of the epoch with the best validation AP (or loss) instead of "
        "the last epoch's; unset: the last epoch's, as the papers train",
    )


def fine_tune_config(**overrides: Any) -> TrainConfig:
    """Dex-Net 2.1's fine-tuning: frozen conv layers, 10 epochs, lr 0.01 x0.95 per epoch."""
    return config_from_dict({"frozen_conv": True, "epochs": 10, "decay_epochs": 1.0, **overrides})


def config_from_dict(values: dict[str, Any], source: str = "train config") -> TrainConfig:
    """A TrainConfig from plain values; InputError naming ``source``, the field and the value."""
    try:
        return TrainConfig.model_validate(values)
    except ValidationError as e:
        raise InputError(f"{source}: {first_validation_problem(e)}") from None


def config_hash(config: TrainConfig) -> str:
    # unset, keep_best stays out, as in checkpoints written before it existed, so they still resume
    unset = {"keep_best"} if config.keep_best is None else set()
    values = config.model_dump(mode="json", exclude=set(RESUMABLE_CHANGES) | unset)
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class EpochStats:
    epoch: int  # 1-based
    steps: int  # global steps done at the end of the epoch
    lr: float  # learning rate of the epoch's last step
    train_loss: float  # mean over the epoch's steps (augmented batches, without the L2 term)
    val_loss: float
    val_accuracy: float  # threshold 0.5 on P(success)
    val_ap: float | None  # None when the validation set has no positive
    elapsed_s: float  # wall time of the epoch in the run that finished it


@dataclass
class TrainResult:
    curve: list[EpochStats]
    steps: int
    normalization: dict[str, float]
    checkpoint_dir: Path
    config: TrainConfig = field(repr=False)
    best_epoch: int | None = None  # with keep_best: the epoch whose weights the model ends with

    @property
    def final(self) -> EpochStats:
        return self.curve[-1]

    @property
    def chosen(self) -> EpochStats:
        """The epoch whose weights the model holds: the best one with keep_best, else the last."""
        return self.curve[self.best_epoch - 1] if self.best_epoch else self.curve[-1]


def _seeded(*key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(k) for k in key]))


def _data_fingerprint(data: ArrayData) -> str:
    h = hashlib.sha256()
    h.update(str(len(data)).encode())
    h.update(np.ascontiguousarray(data.label).tobytes())
    h.update(np.ascontiguousarray(data.depth_m[:4096], dtype=np.float64).tobytes())
    for i in sorted({0, len(data) // 2, len(data) - 1}):
        h.update(np.ascontiguousarray(data.crops[i]).tobytes())
    return h.hexdigest()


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


class _FeatureCache:
    """Flattened bf16 conv features of a data set: K copies, in memory or in a memmap file."""

    def __init__(self, copies: int, n: int, path: Path | None):
        self.path = path
        if path is None:
            self._mem = torch.empty((copies, n, CONV_FEATURES), dtype=torch.bfloat16)
            self._map = None
        else:
            self._mem = None
            self._map = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint16, shape=(copies, n, CONV_FEATURES))

    def write(self, k: int, start: int, feats: torch.Tensor) -> None:
        if self._mem is not None:
            self._mem[k, start : start + feats.shape[0]] = feats
        else:
            self._map[k, start : start + feats.shape[0]] = feats.contiguous().view(torch.uint16).numpy()

    def read(self, k: int, idx: np.ndarray) -> torch.Tensor:
        if self._mem is not None:
            return self._mem[k].index_select(0, torch.from_numpy(idx))
        return torch.from_numpy(np.ascontiguousarray(self._map[k][idx])).view(torch.bfloat16)

    def close(self) -> None:
        self._mem = None
        if self._map is not None:
            self._map = None
            self.path.unlink(missing_ok=True)


class _Run:
    """One call of ``train``: the model, optimizer, data and counters."""

    def __init__(
        self,
        model: GQCNN,
        train_data: ArrayData,
        val_data: ArrayData,
        config: TrainConfig,
        checkpoint_dir: Path,
        log: Callable[[dict], None],
    ):
        self.model, self.train_data, self.val_data, self.cfg = model, train_data, val_data, config
        self.dir, self.log = checkpoint_dir, log
        self.n = len(train_data)
        self.steps_per_epoch = self.n // config.batch_size
        self.fmt = torch.channels_last if config.channels_last else torch.contiguous_format
        # compiled for training (grad mode, fixed batch shape); validation uses the eager model
        self.forward = torch.compile(model, dynamic=False) if config.compile else model
        self.params = model.head_parameters() if config.frozen_conv else list(model.parameters())
        self.param_names = {id(p): name for name, p in model.named_parameters()}
        self.opt = torch.optim.SGD(
            self.params, lr=config.lr, momentum=config.momentum, weight_decay=config.weight_decay, fused=True
        )
        self.train_cache: _FeatureCache | None = None
        self.val_cache: _FeatureCache | None = None
        self.global_step = 0
        self.epoch = 0
        self.step_in_epoch = 0
        self.loss_sum = 0.0
        self.curve: list[EpochStats] = []
        self.best_epoch: int | None = None
        self.fingerprints = {"train": _data_fingerprint(train_data), "val": _data_fingerprint(val_data)}

    # -- schedule and precision ----------------------------------------------------------------
    def lr_at(self, step: int) -> float:
        c = self.cfg
        return c.lr * c.decay_rate ** math.floor(step * c.batch_size / (c.decay_epochs * self.n))

    def autocast(self):
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.cfg.bf16)

    def _images(self, crops: np.ndarray) -> torch.Tensor:
        return (
            torch.from_numpy(np.ascontiguousarray(crops, dtype=np.float32))
            .unsqueeze(1)
            .contiguous(memory_format=self.fmt)
        )

    # -- checkpoints -----------------------------------------------------------------------------
    def _meta(self) -> dict[str, Any]:
        return {
            "global_step": self.global_step,
            "epoch": self.epoch,
            "step_in_epoch": self.step_in_epoch,
            "loss_sum": self.loss_sum,
            "curve": [asdict(e) for e in self.curve],
            "best_epoch": self.best_epoch,
            "config": self.cfg.model_dump(mode="json"),
            "config_hash": config_hash(self.cfg),
            "seed": self.cfg.seed,
            "n_train": self.n,
            "data": self.fingerprints,
            "rng": "numpy SeedSequence([seed, 1, epoch]) order, [seed, 2, step] augmentation, "
            "[seed, 3, copy, chunk] cached copies",
        }

    def save(self) -> None:
        tensors = {f"model.{k}": v for k, v in self.model.state_dict().items()}
        for p in self.params:
            buf = self.opt.state.get(p, {}).get("momentum_buffer")
            if buf is not None:
                tensors[f"momentum.{self.param_names[id(p)]}"] = buf
        save_checkpoint(self.dir, self.global_step, tensors, self._meta())
        self.log({"event": "checkpoint", "step": self.global_step, "path": str(self.dir)})

    def restore(self) -> None:
        tensors, meta = load_checkpoint(self.dir)
        where = self.dir / "checkpoint.json"
        if meta.get("config_hash") != config_hash(self.cfg):
            old = meta.get("config", {})
            new = self.cfg.model_dump(mode="json")
            diff = sorted(k for k in new if k not in RESUMABLE_CHANGES and old.get(k) != new[k])
            what = (
                f"{diff[0]}: {old.get(diff[0])!r} in the checkpoint, {new[diff[0]]!r} now" if diff else "hash differs"
            )
            raise InputError(f"{where}: the training config differs from the checkpoint's ({what})")
        for key, data in (("train", self.train_data), ("val", self.val_data)):
            if meta.get("data", {}).get(key) != self.fingerprints[key]:
                raise InputError(f"{where}: {data.name}: not the {key} data the checkpoint was trained on")
        state = {k[len("model.") :]: v for k, v in tensors.items() if k.startswith("model.")}
        try:
            self.model.load_state_dict(state)
        except RuntimeError as e:
            raise InputError(f"{where}: model tensors do not fit the GQ-CNN ({e})") from None
        for p in self.params:
            buf = tensors.get(f"momentum.{self.param_names[id(p)]}")
            if buf is not None:
                self.opt.state[p]["momentum_buffer"] = torch.empty_like(p).copy_(buf)  # p's memory format
        self.global_step = int(meta["global_step"])
        self.epoch = int(meta["epoch"])
        self.step_in_epoch = int(meta["step_in_epoch"])
        self.loss_sum = float(meta["loss_sum"])
        self.curve = [EpochStats(**e) for e in meta["curve"]]
        self.best_epoch = meta.get("best_epoch")
        if self.best_epoch is not None and not (self.dir / BEST).is_file():
            raise InputError(f"{where}: names best epoch {self.best_epoch} but {self.dir / BEST} is missing")
        self.log({"event": "resume", "step": self.global_step, "epoch": self.epoch + 1})

    # -- frozen-conv feature caches --------------------------------------------------------------
    def _fill_cache(self, data: ArrayData, copies: int, augment: AugmentConfig | None, tag: str) -> _FeatureCache:
        path = self.dir / f"conv_features_{tag}.npy" if self.cfg.feature_cache == "disk" else None
        cache = _FeatureCache(copies, len(data), path)
        chunk = self.cfg.eval_batch_size
        self.model.eval()
        with torch.inference_mode(), self.autocast():
            for k in range(copies):
                for ci, start in enumerate(range(0, len(data), chunk)):
                    crops = np.asarray(data.crops[start : start + chunk])
                    if augment is not None:
                        crops = augment_crops(crops, augment, _seeded(self.cfg.seed, 3, k, ci))
                    feats = self.model.flatten_conv(self.model.conv_features(self._images(crops)))
                    cache.write(k, start, feats.to(torch.bfloat16))
        self.log({"event": "features_cached", "data": data.name, "copies": copies, "samples": len(data)})
        return cache

    # -- steps and validation --------------------------------------------------------------------
    def step(self, idx: np.ndarray) -> float:
        cfg = self.cfg
        z = torch.from_numpy(np.asarray(self.train_data.depth_m[idx], dtype=np.float32))
        y = torch.from_numpy(np.asarray(self.train_data.label[idx]).astype(np.int64))
        self.model.train()
        with self.autocast():
            if cfg.frozen_conv:
                feats = self.train_cache.read(self.epoch % cfg.feature_copies, idx)
                logits = self.model.head(feats, z)
            else:
                crops = np.asarray(self.train_data.crops[idx])
                if cfg.augment is not None:
                    crops = augment_crops(crops, cfg.augment, _seeded(cfg.seed, 2, self.global_step))
                logits = self.forward(self._images(crops), z)
        loss = F.cross_entropy(logits.float(), y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        for group in self.opt.param_groups:
            group["lr"] = self.lr_at(self.global_step)
        self.opt.step()
        return float(loss.item())

    def validate(self) -> tuple[float, float, float | None]:
        from benchbin.report.metrics import average_precision

        data, bs = self.val_data, self.cfg.eval_batch_size
        logits = []
        self.model.eval()
        with torch.inference_mode(), self.autocast():
            for start in range(0, len(data), bs):
                z = torch.from_numpy(np.asarray(data.depth_m[start : start + bs], dtype=np.float32))
                if self.cfg.frozen_conv:
                    idx = np.arange(start, min(start + bs, len(data)))
                    out = self.model.head(self.val_cache.read(0, idx), z)
                else:
                    out = self.model(self._images(data.crops[start : start + bs]), z)
                logits.append(out.float())
        lg = torch.cat(logits)
        y = torch.from_numpy(np.asarray(data.label).astype(np.int64))
        loss = float(F.cross_entropy(lg, y).item())
        p = torch.softmax(lg, dim=1)[:, 1].numpy()
        labels = np.asarray(data.label)
        accuracy = float(np.mean((p >= 0.5) == (labels == 1)))
        return loss, accuracy, average_precision(p, labels)

    # -- the loop --------------------------------------------------------------------------------
    def run(self) -> None:
        cfg = self.cfg
        if cfg.frozen_conv:
            self.train_cache = self._fill_cache(self.train_data, cfg.feature_copies, cfg.augment, "train")
            self.val_cache = self._fill_cache(self.val_data, 1, None, "val")
        last_ckpt = time.monotonic()
        while self.epoch < cfg.epochs:
            t0 = time.monotonic()
            order = _seeded(cfg.seed, 1, self.epoch).permutation(self.n)
            while self.step_in_epoch < self.steps_per_epoch:
                s = self.step_in_epoch * cfg.batch_size
                loss = self.step(order[s : s + cfg.batch_size])
                self.global_step += 1
                self.step_in_epoch += 1
                self.loss_sum += loss
                # (the epoch's last step is checkpointed after validation, just below)
                if self.step_in_epoch < self.steps_per_epoch and time.monotonic() - last_ckpt >= cfg.checkpoint_every_s:
                    self.save()
                    last_ckpt = time.monotonic()
                self.log(
                    {
                        "event": "step",
                        "step": self.global_step,
                        "epoch": self.epoch + 1,
                        "loss": loss,
                        "lr": self.lr_at(self.global_step - 1),
                        "samples": cfg.batch_size,
                        "time_s": time.perf_counter(),
                    }
                )
            val_loss, val_acc, val_ap = self.validate()
            stats = EpochStats(
                epoch=self.epoch + 1,
                steps=self.global_step,
                lr=self.lr_at(self.global_step - 1),
                train_loss=self.loss_sum / self.steps_per_epoch,
                val_loss=val_loss,
                val_accuracy=val_acc,
                val_ap=val_ap,
                elapsed_s=time.monotonic() - t0,
            )
            self.curve.append(stats)
            if cfg.keep_best and self._improves(stats):
                self.best_epoch = stats.epoch
                self._save_best()
            self.epoch += 1
            self.step_in_epoch = 0
            self.loss_sum = 0.0
            self.save()
            last_ckpt = time.monotonic()
            curve = json.dumps([asdict(e) for e in self.curve], indent=1) + "\n"
            write_atomic(self.dir / "curve.json", curve.encode())
            self.log({"event": "epoch", **asdict(stats)})

    def _improves(self, stats: EpochStats) -> bool:
        """Is ``stats`` better than the best epoch so far (keep_best's metric; ties keep the earlier)?"""
        if self.best_epoch is None:
            return True
        best = self.curve[self.best_epoch - 1]
        if self.cfg.keep_best == "val_loss":
            return stats.val_loss < best.val_loss
        return (stats.val_ap or 0.0) > (best.val_ap or 0.0)

    def _save_best(self) -> None:
        from safetensors.torch import save

        tensors = {k: v.detach().contiguous() for k, v in self.model.state_dict().items()}
        write_atomic(self.dir / BEST, save(tensors))

    def restore_best(self) -> None:
        """Load the best epoch's weights into the model (keep_best, after the last epoch)."""
        from safetensors.torch import load_file

        state = load_file(str(self.dir / BEST))
        self.model.load_state_dict(state)

    def close(self) -> None:
        for cache in (self.train_cache, self.val_cache):
            if cache is not None:
                cache.close()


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
    if config.frozen_conv and config.augment is None and config.feature_copies > 1:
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
    if config.bf16:
        from benchbin.learn.infer import check_bf16_supported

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
    run = _Run(model, train_data, val_data, config, checkpoint_dir, log)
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
