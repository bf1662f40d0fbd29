"""Checkpoints of a training run (``checkpoint.py``: safetensors + JSON, atomic): what they hold (the
model, the momentum buffers, the step/epoch counters, the running epoch's loss sum and the curve),
the checks a resumption passes (the same config hash and data), and keep_best's best weights."""

from __future__ import annotations

import hashlib
from dataclasses import asdict
from typing import Any

import numpy as np
import torch
from safetensors.torch import load_file, save

from benchbin.errors import InputError
from benchbin.learn.card import write_atomic
from benchbin.learn.checkpoint import load_checkpoint, save_checkpoint
from benchbin.learn.data import ArrayData
from benchbin.learn.train_config import RESUMABLE_CHANGES, config_hash
from benchbin.learn.train_result import EpochStats

BEST = "best.safetensors"  # keep_best: the best epoch's model weights, in the checkpoint folder


def data_fingerprint(data: ArrayData) -> str:
    """What a resumption checks to be the same data: size, labels, depths and three crops."""
    h = hashlib.sha256()
    h.update(str(len(data)).encode())
    h.update(np.ascontiguousarray(data.label).tobytes())
    h.update(np.ascontiguousarray(data.depth_m[:4096], dtype=np.float64).tobytes())
    for i in sorted({0, len(data) // 2, len(data) - 1}):
        h.update(np.ascontiguousarray(data.crops[i]).tobytes())
    return h.hexdigest()


class RunCheckpoints:
    """The checkpoint half of ``train_loop.TrainingRun``, whose attributes it reads and sets: the
    model, optimiser and parameters, the folder ``dir``, the counters, the curve and ``log``."""

    def checkpoint_meta(self) -> dict[str, Any]:
        """The JSON half of a checkpoint: counters, curve, config and its hash, data fingerprints."""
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
        """Checkpoint the run now: the model, the momentum buffers and ``checkpoint_meta``."""
        tensors = {f"model.{k}": v for k, v in self.model.state_dict().items()}
        for p in self.params:
            buf = self.opt.state.get(p, {}).get("momentum_buffer")
            if buf is not None:
                tensors[f"momentum.{self.param_names[id(p)]}"] = buf
        save_checkpoint(self.dir, self.global_step, tensors, self.checkpoint_meta())
        self.log({"event": "checkpoint", "step": self.global_step, "path": str(self.dir)})

    def restore(self) -> None:
        """Continue the run from its folder's checkpoint; InputError when its config or data differ."""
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

    def save_best(self) -> None:
        """Keep the model's weights now as the best epoch's (keep_best)."""
        tensors = {k: v.detach().to("cpu").contiguous() for k, v in self.model.state_dict().items()}
        write_atomic(self.dir / BEST, save(tensors))

    def restore_best(self) -> None:
        """Load the best epoch's weights into the model (keep_best, after the last epoch)."""
        state = load_file(str(self.dir / BEST))
        self.model.load_state_dict(state)
