"""The params of the GQ-CNN policies (``gqcnn``, ``dexnet-2.0``, ``dexnet-2.1``) and of the feature
baselines that plan as they do (``svm``, ``rf``): the candidate sampler's and the cross-entropy
method's (``benchbin.planning``), the failed-grasp memory's, the inference dtype and the model card,
which is checked when the params are validated (``benchbin validate`` reports a missing model).
The policies are ``policy.py``; what each is and how it was trained, ``README.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, Literal

from pydantic import Field, PrivateAttr, field_validator, model_validator

from benchbin.errors import InputError
from benchbin.planning.candidates import CandidateConfig
from benchbin.planning.cem import CEMConfig

from .memory import FailedGraspMemoryConfig
from .models import baseline, check_eps, dexnet20, dexnet21

Dtype = Literal["auto", "fp32", "bf16", "int8", "bf16-or-fp32"]


def _bf16_supported() -> bool:
    # torch (benchbin.learn.infer) is imported when a dtype is checked, not when the policies are listed
    from benchbin.learn.infer import check_bf16_supported

    try:
        check_bf16_supported()
    except InputError:
        return False
    return True


def dtype_runs_here(v: str | None) -> str | None:
    """``v``, or ValueError when it is bf16 and this CPU has no native bf16 (a params validator)."""
    if v == "bf16" and not _bf16_supported():
        raise ValueError("bf16 needs a CPU with native bf16 (AVX512-BF16 / AMX); use dtype fp32")
    return v


class GQCNNBaseConfig(CEMConfig, CandidateConfig, FailedGraspMemoryConfig):
    """The sampler's and the cross-entropy method's params, and the inference dtype."""

    dtype: Dtype = Field(
        "auto",
        description="inference precision: auto (protocol version 5: bf16 where the CPU runs it natively, "
        "else int8 where the model's int8 calibration meets its bound, else fp32; bf16 compiled where a "
        "C++ compiler is found), fp32, bf16, int8 (needs <card stem>.int8.json: benchbin quantize), or "
        "bf16-or-fp32 (version 4's default: bf16 where native, else fp32); resolved when the params are "
        "validated, so run.json records what ran",
    )
    compile: bool | None = Field(
        None,
        description="torch.compile the network (inductor, frozen weights): faster "
        "plans after a one-off compilation of seconds per batch shape, on the first plan; "
        "default: as dtype auto decides, false with any other dtype",
    )
    # why dtype and compile are what they are (set when the params are validated; run.json's
    # plugins.<label>.inference records it, beside the resolved params)
    _dtype_reason: str | None = PrivateAttr(None)
    device: Literal["cpu", "cuda"] = Field(
        "cpu",
        description="where the network runs: cpu, or cuda (a GPU torch sees; refused without one); "
        "the sampler and the CEM stay on the CPU",
    )
    symmetries: Literal[1, 2, 4] = Field(
        1,
        description="q is the mean over this many of the grasp's symmetries "
        "of the crop: 1 the crop as is, 2 and its 180-degree rotation (the jaws "
        "swapped: the same grasp), 4 and both mirror images (the flips training "
        "augments with); costs that many times the network",
    )

    @field_validator("dtype")
    @classmethod
    def _dtype_runs_here(cls, v: str) -> str:
        return dtype_runs_here(v)

    @model_validator(mode="after")
    def _resolve_dtype(self):
        """dtype auto and bf16-or-fp32 become what runs here; an int8 calibration is checked."""
        if self.dtype == "auto":
            if self.device != "cpu":
                self.dtype, reason = "bf16", f"auto on {self.device}: bf16"
                self.compile = bool(self.compile)
            else:
                # torch (benchbin.learn) is imported when a dtype is resolved, not when the policies are listed
                from benchbin.learn.auto_dtype import auto_dtype

                choice = auto_dtype(self.card())
                self.dtype, reason = choice.dtype, f"auto: {choice.reason}"
                if self.compile is None:
                    self.compile = choice.compile
        elif self.dtype == "bf16-or-fp32":
            self.dtype = "bf16" if _bf16_supported() else "fp32"
            reason = f"bf16-or-fp32: {'native' if self.dtype == 'bf16' else 'no native'} bf16"
        else:
            reason = "as given"
        if self.dtype == "int8":
            if self.device != "cpu":
                raise ValueError("dtype int8 runs on the CPU only (device cpu)")
            if self.compile:
                picked = f" ({reason})" if reason != "as given" else ""
                raise ValueError(
                    f"dtype int8{picked} runs eager: set compile false (or dtype fp32 to compile); compiled, "
                    "int8 aborted the process on an AVX-512 CPU (docs/findings/plan-time.md)"
                )
            from benchbin.learn.int8 import check_int8_supported
            from benchbin.learn.int8_calibration import read_calibration

            try:
                check_int8_supported()
                read_calibration(self.card())
            except InputError as e:
                raise ValueError(str(e)) from None
        self.compile = bool(self.compile)
        self._dtype_reason = reason
        return self

    def inference(self) -> dict:
        """What the network runs in here and why (run.json's ``plugins.<label>.inference``)."""
        return {"dtype": self.dtype, "compile": self.compile, "device": self.device, "reason": self._dtype_reason}

    def card(self) -> Path:
        raise NotImplementedError


def check_card(card_path: Path) -> Path:
    """``card_path`` when it is a readable model card whose weights file is found; ModelError naming
    the file and field otherwise. The weights are read (checksum, shapes) when the model is loaded."""
    # torch (benchbin.learn.card) is imported when a card is checked, not when the policies are listed
    from benchbin.learn.card import read_card

    read_card(card_path, companion=True)
    return card_path


class GQCNNConfig(GQCNNBaseConfig):
    model: Path = Field(description="model card (.json) of a trained GQ-CNN; relative to the current directory")

    @field_validator("model")
    @classmethod
    def _card_exists(cls, v: Path) -> Path:
        return check_card(Path.cwd() / Path(v).expanduser())

    def card(self) -> Path:
        return self.model


class DexNet20Config(GQCNNBaseConfig):
    @model_validator(mode="after")
    def _shipped(self):
        check_card(dexnet20().resolve())
        return self

    def card(self) -> Path:
        return dexnet20().resolve()


class DexNet21Config(GQCNNBaseConfig):
    eps: float = Field(0.9, description="noise level of the training rollouts: 0.1, 0.5 or 0.9")

    @field_validator("eps")
    @classmethod
    def _shipped_eps(cls, v: float) -> float:
        return check_eps(v)

    @model_validator(mode="after")
    def _shipped(self):
        check_card(dexnet21(self.eps).resolve())
        return self

    def card(self) -> Path:
        return dexnet21(self.eps).resolve()


class BaselinePolicyConfig(CEMConfig, CandidateConfig, FailedGraspMemoryConfig):
    """The sampler's and the cross-entropy method's params, and the baseline card."""

    KIND: ClassVar[str] = ""
    model: Path | None = Field(
        None,
        description="baseline card (.json) of this kind, relative to the current "
        "directory; default the shipped models/<kind>.json",
    )
    symmetries: Literal[1, 2, 4] = Field(
        1, description="q is the mean over this many of the grasp's symmetric crops (as for the GQ-CNN policies)"
    )
    dtype: Literal["fp32", "bf16"] | None = Field(
        None,
        description="dtype of the fc4 features; default the one the card was fitted with where this CPU runs "
        "it natively, else fp32 (the features then differ from the fit's by bf16's rounding)",
    )

    @field_validator("model")
    @classmethod
    def _absolute(cls, v: Path | None) -> Path | None:
        return None if v is None else Path.cwd() / Path(v).expanduser()

    @model_validator(mode="after")
    def _card_checks(self):
        # torch (benchbin.learn.baseline_card) is imported when a card is checked, not when the
        # policies are listed
        from benchbin.learn.baseline_card import read_baseline_card

        card = read_baseline_card(self.card(), kind=self.KIND, companion=True)
        dtype_runs_here(self.dtype)
        if self.dtype is None:  # resolved here, so run.json records what the features are computed in
            fitted = card.feature_model.dtype
            self.dtype = fitted if fitted == "fp32" or _bf16_supported() else "fp32"
        return self

    def card(self) -> Path:
        return baseline(self.KIND).resolve() if self.model is None else self.model


class SVMConfig(BaselinePolicyConfig):
    KIND: ClassVar[str] = "svm"


class RFConfig(BaselinePolicyConfig):
    KIND: ClassVar[str] = "rf"
