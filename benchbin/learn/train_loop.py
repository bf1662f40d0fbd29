"""One call of ``train``: the model, optimiser, data and counters, and the epoch loop (the learning-rate
schedule, the training steps, the frozen-conv feature caches, validation and keep_best's choice)."""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch.nn import functional as F

from benchbin.learn.augment import SYMMETRIES, AugmentConfig, augment_crops, symmetry, without_noise, without_symmetries
from benchbin.learn.card import write_atomic
from benchbin.learn.data import ArrayData
from benchbin.learn.feature_cache import FeatureCache
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.train_checkpoint import RunCheckpoints, data_fingerprint
from benchbin.learn.train_config import TrainConfig
from benchbin.learn.train_result import EpochStats
from benchbin.report.metrics import average_precision


def seeded(*key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(k) for k in key]))


def effective_augment(config: TrainConfig, data: ArrayData) -> AugmentConfig | None:
    """The augmentation training applies: ``config.augment`` less its depth noise where
    ``depth_noise`` says none (never; if_clean and the data rendered with noise)."""
    if config.augment is None:
        return None
    noise = config.depth_noise == "always" or (config.depth_noise == "if_clean" and not data.noisy)
    return config.augment if noise else without_noise(config.augment)


class TrainingRun(RunCheckpoints):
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
        self.device = torch.device(config.device)
        self.augment = effective_augment(config, train_data)
        self.symmetries = config.feature_copies == "symmetries"
        self.copies = SYMMETRIES if self.symmetries else int(config.feature_copies)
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
        self.train_cache: FeatureCache | None = None
        self.val_cache: FeatureCache | None = None
        self.global_step = 0
        self.epoch = 0
        self.step_in_epoch = 0
        self.loss_sum = 0.0
        self.curve: list[EpochStats] = []
        self.best_epoch: int | None = None
        self.fingerprints = {"train": data_fingerprint(train_data), "val": data_fingerprint(val_data)}

    # -- schedule and precision ----------------------------------------------------------------
    def lr_at(self, step: int) -> float:
        c = self.cfg
        return c.lr * c.decay_rate ** math.floor(step * c.batch_size / (c.decay_epochs * self.n))

    def autocast(self):
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.cfg.bf16)

    def _on(self, t: torch.Tensor) -> torch.Tensor:
        """``t`` on the training device (the data and the feature caches stay in host memory)."""
        return t if self.device.type == "cpu" else t.to(self.device, non_blocking=True)

    def _images(self, crops: np.ndarray) -> torch.Tensor:
        return self._on(
            torch.from_numpy(np.ascontiguousarray(crops, dtype=np.float32))
            .unsqueeze(1)
            .contiguous(memory_format=self.fmt)
        )

    # -- frozen-conv feature caches --------------------------------------------------------------
    def _fill_cache(
        self, data: ArrayData, copies: int, augment: AugmentConfig | None, tag: str, symmetries: bool = False
    ) -> FeatureCache:
        """``copies`` copies of ``data``'s conv features, each an augmented draw; with ``symmetries``
        copy k is symmetry k of every crop (after the augmentation's noise, its own flips off)."""
        path = self.dir / f"conv_features_{tag}.npy" if self.cfg.feature_cache == "disk" else None
        cache = FeatureCache(copies, len(data), path)
        chunk = self.cfg.eval_batch_size
        if symmetries and augment is not None:
            augment = without_symmetries(augment)
        self.model.eval()
        with torch.inference_mode(), self.autocast():
            for k in range(copies):
                for ci, start in enumerate(range(0, len(data), chunk)):
                    crops = np.asarray(data.crops[start : start + chunk])
                    if augment is not None:
                        crops = augment_crops(crops, augment, seeded(self.cfg.seed, 3, k, ci))
                    if symmetries:
                        crops = symmetry(crops, k)
                    feats = self.model.flatten_conv(self.model.conv_features(self._images(crops)))
                    cache.write(k, start, feats.to("cpu", torch.bfloat16))
        self.log({"event": "features_cached", "data": data.name, "copies": copies, "samples": len(data)})
        return cache

    # -- steps and validation --------------------------------------------------------------------
    def step(self, idx: np.ndarray) -> float:
        cfg = self.cfg
        z = self._on(torch.from_numpy(np.asarray(self.train_data.depth_m[idx], dtype=np.float32)))
        y = self._on(torch.from_numpy(np.asarray(self.train_data.label[idx]).astype(np.int64)))
        self.model.train()
        with self.autocast():
            if cfg.frozen_conv:
                if self.symmetries:  # each row one of its four symmetries, drawn afresh every step
                    ks = seeded(cfg.seed, 4, self.global_step).integers(0, SYMMETRIES, len(idx))
                    feats = self.train_cache.read_rows(ks, idx)
                else:
                    feats = self.train_cache.read(self.epoch % self.copies, idx)
                logits = self.model.head(self._on(feats), z)
            else:
                crops = np.asarray(self.train_data.crops[idx])
                if self.augment is not None:
                    crops = augment_crops(crops, self.augment, seeded(cfg.seed, 2, self.global_step))
                logits = self.forward(self._images(crops), z)
        loss = F.cross_entropy(logits.float(), y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        for group in self.opt.param_groups:
            group["lr"] = self.lr_at(self.global_step)
        self.opt.step()
        return float(loss.item())

    def validate(self) -> tuple[float, float, float | None]:
        data, bs = self.val_data, self.cfg.eval_batch_size
        logits = []
        self.model.eval()
        with torch.inference_mode(), self.autocast():
            for start in range(0, len(data), bs):
                z = self._on(torch.from_numpy(np.asarray(data.depth_m[start : start + bs], dtype=np.float32)))
                if self.cfg.frozen_conv:
                    idx = np.arange(start, min(start + bs, len(data)))
                    out = self.model.head(self._on(self.val_cache.read(0, idx)), z)
                else:
                    out = self.model(self._images(data.crops[start : start + bs]), z)
                logits.append(out.float().cpu())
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
            self.train_cache = self._fill_cache(self.train_data, self.copies, self.augment, "train", self.symmetries)
            self.val_cache = self._fill_cache(self.val_data, 1, None, "val")
        last_ckpt = time.monotonic()
        while self.epoch < cfg.epochs:
            t0 = time.monotonic()
            order = seeded(cfg.seed, 1, self.epoch).permutation(self.n)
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
                self.save_best()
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

    def close(self) -> None:
        for cache in (self.train_cache, self.val_cache):
            if cache is not None:
                cache.close()
