"""The protocol sections of training and classification protocols: the dataset they read, the model
a training protocol produces, and the classifiers a classification experiment scores."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from .heap_spec import Condition
from .strict import Strict


class TrainDatasetRef(Strict):
    """The dataset a training protocol reads, and the dataset protocol that builds it if missing."""

    path: str = Field(description="dataset folder, relative to the protocol file")
    protocol: str | None = Field(None, description="dataset protocol that builds it when the folder is missing")
    set: list[str] = Field(default_factory=list, description="--set overrides for that protocol")


class TrainSpec(Strict):
    """What a training protocol produces: a GQ-CNN model card + weights (``benchbin run`` then
    trains, checkpointing into ``--out`` and resuming with ``--resume``), or, with ``kind: svm`` or
    ``rf``, a baseline fitted on the fc4 features of the GQ-CNN ``init`` (card + skops parameters)."""

    model_name: str = Field(
        description="the card's name: <out_dir>/<model_name>.json + .safetensors (a baseline: + .skops)"
    )
    out_dir: str = Field("../models", description="where the model goes, relative to the protocol file")
    dataset: TrainDatasetRef
    init: str | None = Field(
        None,
        description="a model card to start from (fine-tuning), relative to the protocol "
        "file; with kind svm or rf the GQ-CNN whose fc4 features the baseline is fitted on",
    )
    split: Literal["image", "object"] = "image"
    val_fraction: float = Field(0.2, gt=0, lt=1)
    max_datapoints: int | None = Field(None, gt=0, description="use only the dataset's first N datapoints")
    config: dict[str, Any] = Field(default_factory=dict, description="benchbin.learn.train.TrainConfig fields")
    weights_dtype: Literal["fp16", "bf16"] = "bf16"
    kind: Literal["svm", "rf"] | None = Field(
        None,
        description="fit this baseline (PCA + bagged SVMs or a "
        "random forest on init's fc4 features) instead of training a GQ-CNN",
    )
    baseline: dict[str, Any] | None = Field(
        None,
        description="with kind: benchbin.learn.baselines.BaselineConfig "
        "fields (n_components 100, n_estimators 50, max_depth 10, ...)",
    )

    @field_validator("model_name")
    @classmethod
    def _slug(cls, v: str) -> str:
        return Condition._slug(v)

    @model_validator(mode="after")
    def _baseline_fields(self):
        if self.kind is None:
            if self.baseline is not None:
                raise ValueError("baseline: settings of an SVM/RF baseline, but kind is unset (svm or rf)")
            return self
        if self.init is None:
            raise ValueError(f"kind {self.kind}: init must name the GQ-CNN card whose fc4 features it is fitted on")
        if self.config:
            raise ValueError(
                f"kind {self.kind}: config holds GQ-CNN training settings ({', '.join(sorted(self.config))}); "
                "a baseline's settings go in 'baseline'"
            )
        return self


class ClassifierEntry(Strict):
    """One grasp classifier of a classification experiment (Table 1)."""

    label: str
    kind: Literal["gqcnn", "svm", "rf"] = Field(
        description="gqcnn: a trained GQ-CNN; svm/rf: fitted here on its features"
    )
    model: str = Field(description="gqcnn: its card; svm/rf: the card of the GQ-CNN whose fc4 features they use")
    build: str | None = Field(None, description="training protocol that builds 'model' when it is missing")


class ClassificationSpec(Strict):
    """Accuracy and AP of grasp classifiers on a dataset's validation split (the paper's Table 1)."""

    dataset: TrainDatasetRef
    split: Literal["image", "object"] = "image"
    val_fraction: float = Field(0.2, gt=0, lt=1)
    classifiers: list[ClassifierEntry] = Field(min_length=1)
    baseline: dict[str, Any] = Field(default_factory=dict, description="SVM/RF settings (benchbin.learn.baselines)")
    paper: Literal["table1"] | None = Field(None, description="set the paper's numbers beside ours")
