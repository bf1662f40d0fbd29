"""The paper's feature baselines as grasping policies: ``svm`` and ``rf``.

They plan exactly as the GQ-CNN policies do (``GQCNNPolicy.plan``: the same antipodal candidates
from the depth image, jaw-room test, segmask constraint and cross-entropy method, with the same
params and defaults); only the scorer differs. q is the baseline's ``predict_proba`` on the first
100 principal components of the Dex-Net 2.0 GQ-CNN's fc4 activations for the grasp's crop and depth
(``benchbin.learn.baselines``): a bagging classifier of 50 RBF SVMs (``svm``) or a random forest of
50 trees of depth 10 (``rf``).

The shipped baselines are ``models/svm.json`` and ``models/rf.json`` (baseline cards, with skops
parameter files next to them, never unpickled; ``benchbin.learn.baseline_card`` checks the
checksum, the scikit-learn version, the stored types and that ``models/dexnet-2.0`` is the feature
model they were fitted on), fitted by ``protocols/train-svm.yaml`` and ``train-rf.yaml`` on the
Dex-Net 2.1 eps = 0.9 dataset the shipped ``dexnet-2.1`` model fine-tunes on. ``params: {model:
path/to/card.json}`` plans with a baseline card of your own (relative to the current directory; it
must be of the policy's kind). The features are computed in the dtype the card records (bf16 for
the shipped cards) where this CPU runs it natively, else in fp32 (``dtype``; the resolved value is
what run.json records).
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, Literal

from pydantic import Field, field_validator, model_validator

from benchbin.planning.candidates import CandidateConfig
from benchbin.planning.cem import CEMConfig

from .memory import FailedGraspMemoryConfig
from . import GQCNNPolicy, _bf16_supported, dtype_runs_here
from .models import baseline

__all__ = ["SVMPolicy", "RFPolicy"]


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


class _BaselinePolicy(GQCNNPolicy):
    def make_scorer(self):
        from benchbin.learn.baseline_card import load_baseline

        scorer = load_baseline(self.card_path, dtype=self.config.dtype)
        return scorer, scorer.extractor.dtype


class SVMPolicy(_BaselinePolicy):
    """Dex-Net 2.0 fc4 features -> 100 principal components -> 50 bagged SVMs; CEM over candidates."""

    name = "svm"
    Config = SVMConfig


class RFPolicy(_BaselinePolicy):
    """Dex-Net 2.0 fc4 features -> 100 principal components -> a random forest; CEM over candidates."""

    name = "rf"
    Config = RFConfig
