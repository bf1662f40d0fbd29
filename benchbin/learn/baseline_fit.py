"""Fitting the two learned baselines of Dex-Net 2.1's Table 1, on GQ-CNN features.

Both take the fc4 activations (1024) of the Dex-Net 2.0 GQ-CNN (``features.FeatureExtractor``),
project them on their first 100 principal components (scikit-learn ``PCA`` fitted on the training
features; ``min(100, 1024, n_samples)`` are kept, with a warning when that is fewer than asked), and
classify grasp success:

* ``"svm"``: a bagging classifier of 50 SVMs (``BaggingClassifier``, bootstrap samples). Each SVM is
  an RBF-kernel ``SVC`` (C = 1, gamma = "scale", the scikit-learn defaults; the paper does not give
  its kernel) whose probability is Platt's sigmoid fitted on 3-fold out-of-fold decision values
  (``CalibratedClassifierCV(method="sigmoid", cv=3, ensemble=False)``: one SVC refitted on the whole
  bootstrap sample, as libsvm's ``probability=True`` does; that flag is deprecated in scikit-learn
  1.9). q is the mean of the 50 calibrated probabilities.
  Why RBF by default: the paper does not say, and the kernel SVM is what "SVM" means in
  scikit-learn (its default kernel) and the nonlinear model a baseline on fixed features needs.
  ``svm_kernel="linear"`` (a calibrated ``LinearSVC``, same bagging) is the fast alternative: on
  10k features of synthetic crops through a random GQ-CNN it fit in 2.5 s against 5 s and predicted
  about 5,000 rows/s against 500, and was as accurate (fc4 is trained for a linear read-out, fc5), so
  a Table 1 protocol can sweep both, as the paper swept its baselines' parameters. Why ``max_samples`` = 1000 rows
  per SVM (not the whole 80k training
  set): kernel SVM training is quadratic to cubic in the rows and its prediction cost linear in the
  support vectors, so 50 SVMs on 80k rows would take hours; 1000 bootstrap rows each (50k draws in
  all, about half the set) fit in seconds and predict about 500 rows/s on 2 busy cores
  (``bench/perf/bench_baselines.py``). Each SVM sees only its own rows: the bagging runs with
  scikit-learn's metadata routing on, so rows are drawn by indexing (see ``fit_baseline_on_features``).
* ``"rf"``: a random forest of 50 trees of maximum depth 10 (``RandomForestClassifier``, other
  parameters at scikit-learn's defaults: Gini, sqrt(100) = 10 features per split, bootstrap).
  q = ``predict_proba``'s positive column.

Everything random takes ``seed`` (``random_state``); the same seed, data and feature model give the
same predictions. The fitted baseline (``Baseline``), its config and ``evaluate``:
``baseline_predict.py``, which plans and evaluates without importing this module. Storage:
``baseline_card.py``.
"""

from __future__ import annotations

import inspect
import warnings
from pathlib import Path

import numpy as np

from benchbin.errors import InputError
from benchbin.learn.baseline_predict import Baseline, BaselineConfig, FitInfo, Kind, baseline_config, check_features
from benchbin.learn.data import ArrayData
from benchbin.learn.features import FEATURE_WIDTH, FeatureExtractor
from benchbin.learn.gqcnn import GQCNN


def as_extractor(model: GQCNN | FeatureExtractor | str | Path, *, dtype: str = "fp32") -> FeatureExtractor:
    """A feature extractor from a GQCNN, a model card path, or an extractor (returned as it is)."""
    if isinstance(model, FeatureExtractor):
        return model
    if isinstance(model, GQCNN):
        return FeatureExtractor(model, dtype=dtype)
    if isinstance(model, (str, Path)):
        return FeatureExtractor.from_card(model, dtype=dtype)
    raise InputError(
        f"the feature model must be a GQCNN, a model card path or a FeatureExtractor (got {type(model).__name__})"
    )


def _check_labels(labels: np.ndarray, n: int, name: str, min_per_class: int) -> np.ndarray:
    labels = np.asarray(labels)
    if labels.shape != (n,):
        raise InputError(f"{name}: label: must have shape ({n},), one per feature row (got {labels.shape})")
    if not np.issubdtype(labels.dtype, np.integer) and labels.dtype != bool:
        raise InputError(f"{name}: label: must be integers 0 or 1 (got {labels.dtype})")
    bad = np.flatnonzero((labels != 0) & (labels != 1))
    if bad.size:
        raise InputError(f"{name}: label: must be 0 or 1 (got {labels[bad[0]].item()!r} at index {int(bad[0])})")
    labels = labels.astype(np.int64)
    counts = np.bincount(labels, minlength=2)
    if counts.min() < min_per_class:
        raise InputError(
            f"{name}: label: each class needs at least {min_per_class} samples to fit a baseline "
            f"(got {int(counts[0])} negatives, {int(counts[1])} positives)"
        )
    return labels


def _make_classifier(config: BaselineConfig, n: int, n_jobs: int):
    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.ensemble import BaggingClassifier, RandomForestClassifier
    from sklearn.svm import SVC, LinearSVC

    if config.kind == "rf":
        return RandomForestClassifier(
            n_estimators=config.n_estimators, max_depth=config.max_depth, random_state=config.seed, n_jobs=n_jobs
        ), None
    rows = min(config.max_samples, n)
    base = (
        SVC(kernel="rbf", C=config.svm_c, gamma="scale")
        if config.svm_kernel == "rbf"
        else LinearSVC(C=config.svm_c, random_state=config.seed)
    )
    svm = CalibratedClassifierCV(base, method="sigmoid", cv=config.calibration_cv, ensemble=False)
    return BaggingClassifier(
        svm, n_estimators=config.n_estimators, max_samples=rows, bootstrap=True, random_state=config.seed, n_jobs=n_jobs
    ), rows


def fit_baseline_on_features(
    config: BaselineConfig,
    features: np.ndarray,
    labels: np.ndarray,
    extractor: FeatureExtractor,
    *,
    name: str = "train",
    n_jobs: int = 1,
) -> Baseline:
    """Fit PCA + classifier on (n, 1024) features already extracted by ``extractor``."""
    import sklearn
    from sklearn.decomposition import PCA

    if not isinstance(config, BaselineConfig):
        raise InputError(f"config must be a BaselineConfig (got {type(config).__name__})")
    if not isinstance(extractor, FeatureExtractor):
        raise InputError(f"extractor must be a FeatureExtractor (got {type(extractor).__name__})")
    features = check_features(features, name)
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise InputError(f"n_jobs must be an integer >= 1 (got {n_jobs!r})")
    n = features.shape[0]
    min_per_class = config.calibration_cv if config.kind == "svm" else 1
    y = _check_labels(labels, n, name, min_per_class)

    keep = min(config.n_components, FEATURE_WIDTH, n)
    if keep < config.n_components:
        warnings.warn(
            f"{name}: PCA keeps {keep} components, not the {config.n_components} asked: "
            f"min({config.n_components}, {FEATURE_WIDTH} features, {n} samples)",
            UserWarning,
            stacklevel=2,
        )
    # exact and deterministic: eigendecomposition of the 1024 x 1024 covariance for tall data
    solver = "covariance_eigh" if n >= FEATURE_WIDTH else "full"
    pca = PCA(n_components=keep, svd_solver=solver, random_state=config.seed)
    z = pca.fit_transform(features.astype(np.float32, copy=False))
    classifier, rows = _make_classifier(config, n, n_jobs)
    try:
        # With metadata routing on, BaggingClassifier draws its rows by indexing. Off, it passes them to
        # an estimator that takes sample_weight (CalibratedClassifierCV does) as bootstrap counts over
        # all n rows: every SVM would then solve an n-row problem with zero weights (4x slower at n =
        # 10k, 18x at 50k) for the same model. The forest does not care.
        with sklearn.config_context(enable_metadata_routing=True):
            classifier.fit(z, y)
    except ValueError as e:  # e.g. a bootstrap sample with too few rows of one class for the calibration folds
        raise InputError(
            f"{name}: fitting the {config.kind} baseline failed on {n} samples ({e}); "
            f"use more training data or a larger max_samples"
        ) from None
    info = FitInfo(data=name, samples=n, positive_fraction=float(y.mean()), max_samples_used=rows)
    return Baseline(config, pca, classifier, extractor, info)


def fit_baseline(
    kind: Kind,
    model: GQCNN | FeatureExtractor | str | Path,
    train: ArrayData,
    seed: int = 0,
    n_components: int = 100,
    *,
    n_estimators: int = 50,
    max_depth: int = 10,
    max_samples: int = 1000,
    svm_c: float = 1.0,
    svm_kernel: str = "rbf",
    calibration_cv: int = 3,
    feature_dtype: str = "fp32",
    n_jobs: int = 1,
) -> Baseline:
    """Fit the ``kind`` ("svm" or "rf") baseline on the fc4 features of ``model`` for ``train``.

    ``model``: the feature GQ-CNN (in memory), the path of its model card (recorded in the baseline's
    card, so ``load_baseline`` finds it), or a ``FeatureExtractor``. ``feature_dtype`` applies when
    the extractor is made here."""
    config = baseline_config(
        kind=kind,
        seed=seed,
        n_components=n_components,
        n_estimators=n_estimators,
        max_depth=max_depth,
        max_samples=max_samples,
        svm_c=svm_c,
        svm_kernel=svm_kernel,
        calibration_cv=calibration_cv,
    )
    if not isinstance(train, ArrayData):
        raise InputError(f"train must be an ArrayData (got {type(train).__name__})")
    extractor = as_extractor(model, dtype=feature_dtype)
    features = extractor.of(train)
    return fit_baseline_on_features(config, features, train.label, extractor, name=train.name, n_jobs=n_jobs)


def fit_params(kind: Kind, values: dict | None, seed: int, where: str) -> dict:
    """``fit_baseline``'s keyword arguments from a protocol's baseline settings (``values``; seed:
    ``seed`` unless given), validated for ``kind``: ``InputError`` naming ``where``, the setting and
    the value. The settings are ``fit_baseline``'s own keyword parameters."""
    known = [
        n for n, p in inspect.signature(fit_baseline).parameters.items() if p.default is not inspect.Parameter.empty
    ]
    params = {"seed": seed, **(values or {})}
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise InputError(f"{where}: unknown setting {unknown[0]!r} (known: {', '.join(known)})")
    dtype = params.get("feature_dtype", "fp32")
    if dtype not in ("fp32", "bf16"):
        raise InputError(f"{where}.feature_dtype: must be fp32 or bf16 (got {dtype!r})")
    baseline_config(where, kind=kind, **{k: v for k, v in params.items() if k not in ("feature_dtype", "n_jobs")})
    return params
