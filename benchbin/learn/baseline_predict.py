"""A fitted SVM or RF baseline as a predictor: what planning with a baseline card needs, and nothing of
the fitting (``baseline_fit.py``, which imports this).

``BaselineConfig`` says what a baseline was fitted with (its card stores it, ``baseline_card.py``);
``Tuning`` records the parameter sweep on a selection split of the training rows that chose the
settings the paper leaves unsaid (``baseline_fit.py``), ``FitInfo`` what it was fitted on;
``Baseline`` holds the fitted PCA and classifier with the ``FeatureExtractor`` its features come
from, and predicts q from crops (``predict``) or fc4 features (``predict_features``). ``evaluate``
scores anything with ``predict(crops, depth_m)`` (a baseline or a ``Scorer``) on an ``ArrayData``:
accuracy at q >= 0.5 (as ``train.py`` does) and scikit-learn's ``average_precision_score``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from benchbin.errors import InputError, first_validation_problem
from benchbin.learn.data import ArrayData
from benchbin.learn.features import FEATURE_WIDTH, FeatureExtractor, FeatureModelId

Kind = Literal["svm", "rf"]
KINDS = ("svm", "rf")


class BaselineConfig(BaseModel):
    """What a baseline is fitted with. ``n_components`` is the number asked for (see ``Baseline``
    for the number kept). ``max_samples`` (svm only): bootstrap rows per SVM, capped at the training
    set's size. ``svm_kernel``: "rbf" (``SVC``) or "linear" (``LinearSVC``). ``svm_gamma_scale``
    (rbf only): the RBF gamma is this times scikit-learn's "scale" value, 1 / (n_features *
    X.var()). ``max_depth``, ``rf_max_features`` ("sqrt" or a fraction of the components in (0, 1])
    and ``rf_min_samples_leaf`` (rf only). ``tune``: choose the settings the paper leaves unsaid by a
    sweep on a selection split of the training rows first (``baseline_fit.py``); the config of a
    fitted baseline holds the chosen values."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Kind
    n_components: int = Field(100, ge=1)
    seed: int = Field(0, ge=0)
    n_estimators: int = Field(50, ge=1)
    max_depth: int = Field(10, ge=1)
    max_samples: int = Field(1000, ge=6)
    svm_c: float = Field(1.0, gt=0)
    svm_kernel: Literal["rbf", "linear"] = "rbf"
    calibration_cv: int = Field(3, ge=2)
    tune: bool = True
    svm_gamma_scale: float = Field(1.0, gt=0, allow_inf_nan=False)
    rf_max_features: Literal["sqrt"] | float = "sqrt"
    rf_min_samples_leaf: int = Field(1, ge=1)

    @field_validator("rf_max_features", mode="before")
    @classmethod
    def _max_features(cls, v):
        if v == "sqrt" or (isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v <= 1):
            return v
        raise ValueError("must be 'sqrt' or a fraction of the components in (0, 1]")


def check_features(features, name: str | None = None) -> np.ndarray:
    """``features`` as an (n, 1024) finite array, or InputError saying what is wrong."""
    prefix = f"{name}: " if name else ""
    features = np.asarray(features)
    if features.ndim != 2 or features.shape[1] != FEATURE_WIDTH:
        raise InputError(f"{prefix}features must have shape (n, {FEATURE_WIDTH}) (got {features.shape})")
    if not np.all(np.isfinite(features)):
        i = int(np.flatnonzero(~np.isfinite(features).all(axis=1))[0])
        raise InputError(f"{prefix}features must be finite (row {i} is not)")
    return features


def baseline_config(source: str = "baseline config", **values) -> BaselineConfig:
    """A validated config; ``InputError`` naming ``source``, the field and the value."""
    try:
        return BaselineConfig.model_validate(values)
    except ValidationError as e:
        raise InputError(f"{source}: {first_validation_problem(e)}") from None


def config_hash(config: BaselineConfig) -> str:
    return hashlib.sha256(json.dumps(config.model_dump(mode="json"), sort_keys=True).encode()).hexdigest()


SweptValue = int | float | str


class TuningCandidate(BaseModel):
    """One setting of the sweep's grid and its average precision on the selection rows."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    values: dict[str, SweptValue]
    selection_ap: float = Field(ge=0, le=1)


class Tuning(BaseModel):
    """The sweep that chose a baseline's unreported settings (``baseline_fit.py``): the ``grid``
    (each swept field's values, in grid order), every ``candidates``' selection AP in that order, the
    ``chosen`` values (the best AP, the first on ties), and the split: ``fit_rows`` the candidates
    were fitted on (PCA included), ``selection_rows`` they were scored on, ``sweep_estimators`` per
    candidate (SVMs per bag, or trees)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    grid: dict[str, list[SweptValue]]
    candidates: list[TuningCandidate] = Field(min_length=1)
    chosen: dict[str, SweptValue]
    fit_rows: int = Field(ge=1)
    selection_rows: int = Field(ge=1)
    sweep_estimators: int = Field(ge=1)

    @model_validator(mode="after")
    def _chosen_is_a_candidate(self):
        if self.chosen not in [c.values for c in self.candidates]:
            raise ValueError(f"chosen {self.chosen} is none of the candidates")
        return self

    @property
    def chosen_ap(self) -> float:
        return next(c.selection_ap for c in self.candidates if c.values == self.chosen)

    def summary(self) -> str:
        """One line: what was swept on what, and what it chose."""
        chosen = ", ".join(f"{k}={v}" for k, v in self.chosen.items())
        return (
            f"swept {len(self.candidates)} settings ({self.sweep_estimators} estimators each) on {self.fit_rows} "
            f"rows, scored by AP on {self.selection_rows}: chose {chosen} (selection AP {self.chosen_ap:.4f})"
        )


@dataclass(frozen=True)
class FitInfo:
    """What the baseline was fitted on: the data's name, its size and positive fraction, the
    bootstrap rows per SVM actually used (None for the forest), and the sweep that chose its
    settings (None when fitted with ``tune`` off, or stored before the sweep existed)."""

    data: str
    samples: int
    positive_fraction: float
    max_samples_used: int | None
    tuning: Tuning | None = None


class Predictor(Protocol):
    def predict(self, crops: np.ndarray, depth_m: np.ndarray) -> np.ndarray: ...


class Baseline:
    """A fitted baseline: PCA + classifier, and the feature extractor its features come from.

    ``predict(crops, depth_m)``: (n,) float64 probability of success (features included).
    ``predict_features(features)``: the same from (n, 1024) fc4 features.
    """

    def __init__(self, config: BaselineConfig, pca, classifier, extractor: FeatureExtractor, fit_info: FitInfo):
        self.config, self.pca, self.classifier, self.extractor, self.fit_info = (
            config,
            pca,
            classifier,
            extractor,
            fit_info,
        )
        classes = list(getattr(classifier, "classes_", []))
        if classes != [0, 1]:
            raise InputError(f"a baseline classifier must have classes [0, 1] (got {classes})")

    @property
    def kind(self) -> str:
        return self.config.kind

    @property
    def n_components(self) -> int:
        """Principal components kept: min(config.n_components, 1024, training samples)."""
        return int(self.pca.n_components_)

    @property
    def feature_model(self) -> FeatureModelId:
        return self.extractor.identity

    def predict_features(self, features: np.ndarray) -> np.ndarray:
        features = check_features(features)
        if features.shape[0] == 0:
            return np.empty(0, dtype=np.float64)
        z = self.pca.transform(features.astype(np.float32, copy=False))
        return self.classifier.predict_proba(z)[:, 1].astype(np.float64)

    def predict(self, crops: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        return self.predict_features(self.extractor(crops, depth_m))


def evaluate(predictor: Predictor, data: ArrayData, *, chunk: int = 8192) -> dict[str, float | None]:
    """``{"accuracy", "ap"}`` of a baseline or a ``Scorer`` (anything with ``predict(crops, depth_m)``)
    on ``data``: accuracy at q >= 0.5; AP = ``sklearn.metrics.average_precision_score`` (None when the
    data has no positive). Rows are scored ``chunk`` at a time."""
    return prediction_scores(predictions(predictor, data, chunk=chunk), data.label)


def prediction_scores(q: np.ndarray, labels: np.ndarray) -> dict[str, float | None]:
    """``{"accuracy", "ap"}`` of probabilities ``q`` against 0/1 ``labels`` (as ``evaluate``)."""
    from sklearn.metrics import average_precision_score

    y = np.asarray(labels) == 1
    ap = float(average_precision_score(y, q)) if y.any() else None
    return {"accuracy": float(np.mean((q >= 0.5) == y)), "ap": ap}


def predictions(predictor: Predictor, data: ArrayData, *, chunk: int = 8192) -> np.ndarray:
    """(n,) float64 probabilities of ``predictor`` for ``data``'s rows, ``chunk`` at a time."""
    if not callable(getattr(predictor, "predict", None)):
        raise InputError(f"evaluate needs something with predict(crops, depth_m) (got {type(predictor).__name__})")
    if not isinstance(data, ArrayData):
        raise InputError(f"evaluate needs an ArrayData (got {type(data).__name__})")
    n = len(data)
    if n == 0:
        raise InputError(f"{data.name}: no rows to evaluate on")
    q = np.empty(n, dtype=np.float64)
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        p = np.asarray(predictor.predict(data.crops[start:stop], data.depth_m[start:stop]), dtype=np.float64)
        if p.shape != (stop - start,) or not np.all((p >= 0) & (p <= 1)):
            raise InputError(
                f"{type(predictor).__name__}.predict must return {stop - start} probabilities in "
                f"[0, 1] (got shape {p.shape})"
            )
        q[start:stop] = p
    return q
