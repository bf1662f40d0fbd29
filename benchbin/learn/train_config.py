"""The GQ-CNN training settings (``TrainConfig``), Dex-Net 2.1's fine-tuning settings, and the
hash of the settings that a checkpoint must match to be resumed."""

from __future__ import annotations

import hashlib
import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from benchbin.errors import InputError, first_validation_problem
from benchbin.learn.augment import AugmentConfig

# config fields that may differ between a run and its resumption (they do not change the trajectory)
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
    feature_copies: int | Literal["symmetries"] = Field(
        1,
        description="frozen conv: copies of the cached conv features, each an augmented draw of every "
        "crop; 'symmetries': the crop and its three flips (180-degree rotation, left-right, up-down), "
        "each training row drawing one of the four at random every epoch, as online augmentation does",
    )
    feature_cache: Literal["memory", "disk"] = "memory"
    augment: AugmentConfig | None = AugmentConfig()
    depth_noise: Literal["if_clean", "always", "never"] = Field(
        "if_clean",
        description="augment's Gamma and GP depth noise: if_clean only when the training images were "
        "rendered without noise (ArrayData.noisy; a dataset's manifest says), so the network sees "
        "the sensor noise once, as at plan time; always / never whatever the data",
    )
    fc5_bias: Literal["zero", "truncated_normal"] = Field(
        "zero",
        description="fc5's initial bias (a network trained from scratch): zero as gqcnn, or drawn as the weights",
    )
    normalization: Literal["auto", "from_data", "keep"] = "auto"
    bf16: bool = False
    device: Literal["cpu", "cuda"] = Field(
        "cpu",
        description="where the network trains: cpu (bit-exact resumption), or cuda, a GPU torch sees "
        "(refused without one; bf16 autocast runs there whatever the CPU)",
    )
    channels_last: bool = False
    compile: bool = Field(False, description="torch.compile the training forward (full training only)")
    seed: int = 0
    checkpoint_every_s: float = Field(180.0, ge=0)
    eval_batch_size: int = Field(256, ge=1)
    keep_best: Literal["val_ap", "val_loss"] | None = Field(
        "val_ap",
        description="end with the weights of the epoch with the best validation AP (or loss), the model "
        "selection the papers did by sweeping on validation; null: the last epoch's",
    )


def fine_tune_config(**overrides: Any) -> TrainConfig:
    """Dex-Net 2.1's fine-tuning: frozen conv layers, 10 epochs, lr 0.01 x0.95 per epoch, the four
    symmetries of each crop cached (gqcnn's fine-tuning config keeps its flips and turns its noise
    off: with depth_noise if_clean, a dataset rendered with noise gets none)."""
    return config_from_dict(
        {"frozen_conv": True, "epochs": 10, "decay_epochs": 1.0, "feature_copies": "symmetries", **overrides}
    )


def config_from_dict(values: dict[str, Any], source: str = "train config") -> TrainConfig:
    """A TrainConfig from plain values; InputError naming ``source``, the field and the value."""
    try:
        return TrainConfig.model_validate(values)
    except ValidationError as e:
        raise InputError(f"{source}: {first_validation_problem(e)}") from None


def config_hash(config: TrainConfig) -> str:
    # fields added later stay out at their old meaning (keep_best unset, device cpu), as in the
    # checkpoints written before they existed, so those still resume
    unset = ({"keep_best"} if config.keep_best is None else set()) | ({"device"} if config.device == "cpu" else set())
    values = config.model_dump(mode="json", exclude=set(RESUMABLE_CHANGES) | unset)
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()
