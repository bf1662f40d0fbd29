"""What a training run gives back: the per-epoch validation curve and the model's normalisation."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from benchbin.learn.train_config import TrainConfig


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
