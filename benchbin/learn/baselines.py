"""The SVM and RF baselines of Dex-Net 2.1's Table 1: the documented import path for both halves.

``baseline_predict`` holds the fitted baseline (``BaselineConfig``, ``Baseline``, ``evaluate``),
which planning with a baseline card needs; ``baseline_fit`` the fitting (``fit_baseline``,
``fit_baseline_on_features``, ``fit_params``), whose docstring explains the classifiers. Code that
only predicts imports ``baseline_predict``; this module imports both, for the protocols' fitting
steps and for users of ``benchbin.learn.baselines``.
"""

from __future__ import annotations

from benchbin.learn.baseline_fit import as_extractor, fit_baseline, fit_baseline_on_features, fit_params, sweep_grid
from benchbin.learn.baseline_predict import (
    KINDS,
    Baseline,
    BaselineConfig,
    FitInfo,
    Kind,
    Predictor,
    Tuning,
    TuningCandidate,
    baseline_config,
    check_features,
    config_hash,
    evaluate,
    prediction_scores,
    predictions,
)

__all__ = [
    "KINDS",
    "Baseline",
    "BaselineConfig",
    "FitInfo",
    "Kind",
    "Predictor",
    "Tuning",
    "TuningCandidate",
    "as_extractor",
    "baseline_config",
    "check_features",
    "config_hash",
    "evaluate",
    "fit_baseline",
    "fit_baseline_on_features",
    "fit_params",
    "prediction_scores",
    "predictions",
    "sweep_grid",
]
