"""Fitting the two learned baselines of Dex-Net 2.1's Table 1, on GQ-CNN features.

Both take the fc4 activations (1024) of the Dex-Net 2.0 GQ-CNN (``features.FeatureExtractor``),
project them on their first 100 principal components (scikit-learn ``PCA`` fitted on the training
features; ``min(100, 1024, n_samples)`` are kept, with a warning when that is fewer than asked), and
classify grasp success:

* ``"svm"``: a bagging classifier of 50 SVMs (``BaggingClassifier``, bootstrap samples). Each SVM is
  an RBF-kernel ``SVC`` (C = ``svm_c``, gamma = ``svm_gamma_scale`` times scikit-learn's "scale",
  1 / (n_features * X.var()); the paper does not give its kernel) whose probability is Platt's
  sigmoid fitted on 3-fold out-of-fold decision values
  (``CalibratedClassifierCV(method="sigmoid", cv=3, ensemble=False)``: one SVC refitted on the whole
  bootstrap sample, as libsvm's ``probability=True`` does; that flag is deprecated in scikit-learn
  1.9). q is the mean of the 50 calibrated probabilities. At ``svm_gamma_scale`` 1 each SVC computes
  "scale" on the rows it is fitted on (as before the sweep existed: scikit-learn takes no factor);
  at any other value gamma is computed once from the classifier's training projection, the same for
  every SVM. The two references differ by the sampling noise of a variance: 2 to 8 % between
  bootstraps of the tests' 160 rows, against the factor 3 between the sweep's values.
  Why RBF by default: the paper does not say, and the kernel SVM is what "SVM" means in
  scikit-learn (its default kernel) and the nonlinear model a baseline on fixed features needs.
  ``svm_kernel="linear"`` (a calibrated ``LinearSVC``, same bagging) is the fast alternative: on
  10k features of synthetic crops through a random GQ-CNN it fit in 2.5 s against 5 s and predicted
  about 5,000 rows/s against 500, and was as accurate (fc4 is trained for a linear read-out, fc5).
  Why ``max_samples`` (1000 or 4000 rows per SVM, not the whole 80k training set): kernel SVM
  training is quadratic to cubic in the rows and its prediction cost linear in the support vectors,
  so 50 SVMs on 80k rows would take hours; 1000 bootstrap rows each (50k draws in all, about half
  the set) fit in seconds and predict about 500 rows/s on 2 busy cores
  (``bench/perf/bench_baselines.py``). Each SVM sees only its own rows: the bagging runs with
  scikit-learn's metadata routing on, so rows are drawn by indexing (see ``_fit_classifier``).
* ``"rf"``: a random forest of 50 trees of maximum depth 10 (``RandomForestClassifier``: Gini,
  ``rf_max_features`` features tried per split, ``rf_min_samples_leaf`` rows per leaf, bootstrap).
  q = ``predict_proba``'s positive column.

The parameter sweep (``tune``, on by default; the paper: "the parameters of each model were set
based on performance on a randomized validation set. We swept over model parameters and data
featurizations for the SVM and RF"). What the paper reports stays fixed: 100 components, 50
estimators, depth 10. What it leaves unsaid is swept (``sweep_grid``), because each of these moves
a baseline's AP on fixed features and none has a value the paper or the fc4 features imply:

* svm, rbf: ``svm_c`` in {0.1, 1, 10} (the margin's softness: fc4 classes overlap) x
  ``svm_gamma_scale`` in {0.3, 1, 3} (the kernel's width around scikit-learn's heuristic) x
  ``max_samples`` in {1000, 4000} (rows per SVM: more rows, a better SVM, a slower fit and
  prediction); 18 candidates. svm, linear: ``svm_c`` alone (3). Cost, on 20k synthetic rows of
  overlapping classes on 2 busy cores: a bag of 10 SVMs of 1000 rows fits in 6 s and scores 5,000
  selection rows in 3 s, one of 4000 rows in 22 s and 10 s, so the rbf sweep takes about 6 minutes
  at full scale, and a 4000-row winner predicts about 3 times slower in the policy.
* rf: ``rf_max_features`` in {"sqrt" (10 of 100), 0.3 (30)} (how greedy each split is) x
  ``rf_min_samples_leaf`` in {1, 5} (how much a depth-10 tree may fit noise); 4 candidates.

The training rows are split, stratified by label and seeded by ``seed``: a selection part of
``SELECTION_FRACTION`` (20 %) of them, at most ``SELECTION_CAP`` (5,000) rows to keep scoring fast,
and a fit part of the rest. PCA is fitted on the fit part; each candidate is fitted on its
projection and scored by average precision (``benchbin.report.average_precision``) on the selection
rows. The SVM candidates are bags of ``SWEEP_SVMS`` (10) SVMs, not 50, to make the sweep's 18
fits about five times cheaper (the winner is refitted with 50); the forest candidates have their
configured trees. The best AP wins (the first in grid order on a tie); the baseline is then
fitted with it on all the training rows, and ``FitInfo.tuning`` (a ``Tuning``, stored in the card)
records the grid, every candidate's AP, the choice and the split. With ``tune`` off the configured
values are fitted as they are, with nothing swept (protocol versions before 4 read ``tune: false``).
The sweep only replaces values: with ``tune`` on, setting a swept field is refused (``fit_params``,
``fit_baseline``) rather than silently overridden.

Everything random takes ``seed`` (``random_state``); the same seed, data and feature model give the
same sweep and the same predictions. The fitted baseline (``Baseline``), its config and
``evaluate``: ``baseline_predict.py``, which plans and evaluates without importing this module.
Storage: ``baseline_card.py``.
"""

from __future__ import annotations

import inspect
import itertools
import warnings
from pathlib import Path

import numpy as np

from benchbin.errors import InputError
from benchbin.learn.baseline_predict import (
    Baseline,
    BaselineConfig,
    FitInfo,
    Kind,
    Tuning,
    TuningCandidate,
    baseline_config,
    check_features,
)
from benchbin.learn.data import ArrayData
from benchbin.learn.features import FEATURE_WIDTH, FeatureExtractor
from benchbin.learn.gqcnn import GQCNN

# The sweep (tune on) over what the paper leaves unsaid, in grid order (the first wins a tie)
SVM_RBF_GRID = {"svm_c": (0.1, 1.0, 10.0), "svm_gamma_scale": (0.3, 1.0, 3.0), "max_samples": (1000, 4000)}
SVM_LINEAR_GRID = {"svm_c": (0.1, 1.0, 10.0)}
RF_GRID = {"rf_max_features": ("sqrt", 0.3), "rf_min_samples_leaf": (1, 5)}
SWEEP_SVMS = 10  # SVMs per bag while sweeping (at most n_estimators); the final fit has n_estimators
SELECTION_FRACTION, SELECTION_CAP = 0.2, 5000  # of the training rows, scored; the rest fit the candidates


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


def sweep_grid(config: BaselineConfig) -> dict[str, tuple]:
    """The fields the sweep chooses for ``config``'s kind and kernel, and their values in grid order."""
    if config.kind == "rf":
        return RF_GRID
    return SVM_RBF_GRID if config.svm_kernel == "rbf" else SVM_LINEAR_GRID


def _rbf_gamma(config: BaselineConfig, z: np.ndarray) -> float | str:
    """scikit-learn's "scale" when ``svm_gamma_scale`` is 1 (each SVC computes it on the rows it is
    fitted on, as before the sweep existed); otherwise ``svm_gamma_scale`` times that value for the
    classifier's training projection ``z``, one gamma for every SVM of the bag (times 1 when ``z``
    has no variance, as scikit-learn's "scale" is then)."""
    if config.svm_gamma_scale == 1.0:
        return "scale"
    var = float(z.var())
    return config.svm_gamma_scale / (z.shape[1] * var) if var > 0 else config.svm_gamma_scale


def _make_classifier(config: BaselineConfig, z: np.ndarray, n_jobs: int):
    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.ensemble import BaggingClassifier, RandomForestClassifier
    from sklearn.svm import SVC, LinearSVC

    if config.kind == "rf":
        return RandomForestClassifier(
            n_estimators=config.n_estimators,
            max_depth=config.max_depth,
            max_features=config.rf_max_features,
            min_samples_leaf=config.rf_min_samples_leaf,
            random_state=config.seed,
            n_jobs=n_jobs,
        ), None
    rows = min(config.max_samples, z.shape[0])
    base = (
        SVC(kernel="rbf", C=config.svm_c, gamma=_rbf_gamma(config, z))
        if config.svm_kernel == "rbf"
        else LinearSVC(C=config.svm_c, random_state=config.seed)
    )
    svm = CalibratedClassifierCV(base, method="sigmoid", cv=config.calibration_cv, ensemble=False)
    return BaggingClassifier(
        svm, n_estimators=config.n_estimators, max_samples=rows, bootstrap=True, random_state=config.seed, n_jobs=n_jobs
    ), rows


def _fit_pca(config: BaselineConfig, features: np.ndarray, name: str, *, warn: bool):
    """PCA fitted on ``features`` and their projection; ``warn``: when it keeps fewer components than asked."""
    from sklearn.decomposition import PCA

    n = features.shape[0]
    keep = min(config.n_components, FEATURE_WIDTH, n)
    if warn and keep < config.n_components:
        warnings.warn(
            f"{name}: PCA keeps {keep} components, not the {config.n_components} asked: "
            f"min({config.n_components}, {FEATURE_WIDTH} features, {n} samples)",
            UserWarning,
            stacklevel=3,
        )
    # exact and deterministic: eigendecomposition of the 1024 x 1024 covariance for tall data
    solver = "covariance_eigh" if n >= FEATURE_WIDTH else "full"
    pca = PCA(n_components=keep, svd_solver=solver, random_state=config.seed)
    return pca, pca.fit_transform(features.astype(np.float32, copy=False))


def _fit_classifier(config: BaselineConfig, z: np.ndarray, y: np.ndarray, name: str, n_jobs: int):
    """The classifier of ``config`` fitted on the projection ``z``, and its bootstrap rows per SVM."""
    import sklearn

    classifier, rows = _make_classifier(config, z, n_jobs)
    try:
        # With metadata routing on, BaggingClassifier draws its rows by indexing. Off, it passes them to
        # an estimator that takes sample_weight (CalibratedClassifierCV does) as bootstrap counts over
        # all n rows: every SVM would then solve an n-row problem with zero weights (4x slower at n =
        # 10k, 18x at 50k) for the same model. The forest does not care.
        with sklearn.config_context(enable_metadata_routing=True):
            classifier.fit(z, y)
    except ValueError as e:  # e.g. a bootstrap sample with too few rows of one class for the calibration folds
        raise InputError(
            f"{name}: fitting the {config.kind} baseline failed on {z.shape[0]} samples ({e}); "
            f"use more training data or a larger max_samples"
        ) from None
    return classifier, rows


def selection_split(y: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The sweep's (fit, selection) row indices, each sorted: the selection is min(SELECTION_CAP,
    SELECTION_FRACTION of the rows), each label in proportion (stratified), drawn by numpy's
    generator seeded by ``seed``; the fit part is every other row."""
    n_sel = min(SELECTION_CAP, round(SELECTION_FRACTION * len(y)))
    rng = np.random.default_rng(seed)
    picked = []
    for c in (0, 1):
        rows = np.flatnonzero(y == c)
        picked.append(rng.permutation(rows)[: round(n_sel * len(rows) / len(y))])
    sel = np.sort(np.concatenate(picked))
    return np.setdiff1d(np.arange(len(y)), sel), sel


def _check_split(y_fit: np.ndarray, y_sel: np.ndarray, min_per_class: int, name: str) -> None:
    fit_counts, sel_counts = np.bincount(y_fit, minlength=2), np.bincount(y_sel, minlength=2)
    if sel_counts.min() < 1 or fit_counts.min() < min_per_class:
        raise InputError(
            f"{name}: tune: the sweep needs a negative and a positive among its {len(y_sel)} selection rows "
            f"and {min_per_class} of each among its {len(y_fit)} fit rows (got {int(sel_counts[0])} and "
            f"{int(sel_counts[1])}, {int(fit_counts[0])} and {int(fit_counts[1])}); use more training data "
            f"or tune: false"
        )


def _with(config: BaselineConfig, **values) -> BaselineConfig:
    return baseline_config(**{**config.model_dump(), **values})


def _tune(config: BaselineConfig, features: np.ndarray, y: np.ndarray, name: str, n_jobs: int):
    """The sweep of the module docstring: ``config`` with the chosen values, and its ``Tuning`` record."""
    from benchbin.report.average_precision import average_precision

    grid = sweep_grid(config)
    fit, sel = selection_split(y, config.seed)
    min_per_class = config.calibration_cv if config.kind == "svm" else 1
    _check_split(y[fit], y[sel], min_per_class, name)
    pca, z_fit = _fit_pca(config, features[fit], name, warn=False)
    z_sel = pca.transform(features[sel].astype(np.float32, copy=False))
    estimators = min(SWEEP_SVMS, config.n_estimators) if config.kind == "svm" else config.n_estimators
    candidates = []
    for combo in itertools.product(*grid.values()):
        values = dict(zip(grid, combo))
        trial = _with(config, n_estimators=estimators, **values)
        classifier, _ = _fit_classifier(trial, z_fit, y[fit], f"{name} (tuning {values})", n_jobs)
        ap = average_precision(classifier.predict_proba(z_sel)[:, 1], y[sel])
        candidates.append(TuningCandidate(values=values, selection_ap=ap))
    best = max(candidates, key=lambda c: c.selection_ap)  # max keeps the first of equals: grid order
    tuning = Tuning(
        grid={k: list(v) for k, v in grid.items()},
        candidates=candidates,
        chosen=best.values,
        fit_rows=len(fit),
        selection_rows=len(sel),
        sweep_estimators=estimators,
    )
    return _with(config, **best.values), tuning


def fit_baseline_on_features(
    config: BaselineConfig,
    features: np.ndarray,
    labels: np.ndarray,
    extractor: FeatureExtractor,
    *,
    name: str = "train",
    n_jobs: int = 1,
) -> Baseline:
    """Fit PCA + classifier on (n, 1024) features already extracted by ``extractor``; with
    ``config.tune``, sweep first (the swept fields' values in ``config`` are replaced by the chosen
    ones, which the returned baseline's config holds)."""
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
    tuning = None
    if config.tune:
        config, tuning = _tune(config, features, y, name, n_jobs)
    pca, z = _fit_pca(config, features, name, warn=True)
    classifier, rows = _fit_classifier(config, z, y, name, n_jobs)
    info = FitInfo(data=name, samples=n, positive_fraction=float(y.mean()), max_samples_used=rows, tuning=tuning)
    return Baseline(config, pca, classifier, extractor, info)


def _refuse_swept(config: BaselineConfig, given: dict, where: str, how: str) -> None:
    """InputError when the sweep would replace a value the caller set (``given``: field -> value)."""
    if not config.tune:
        return
    swept = [k for k in sweep_grid(config) if k in given]
    if swept:
        k = swept[0]
        raise InputError(
            f"{where}.{k}: chosen by the parameter sweep when tune is on (got {given[k]!r}); {how} to fix it"
        )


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
    tune: bool = True,
    svm_gamma_scale: float = 1.0,
    rf_max_features: str | float = "sqrt",
    rf_min_samples_leaf: int = 1,
    feature_dtype: str = "fp32",
    n_jobs: int = 1,
) -> Baseline:
    """Fit the ``kind`` ("svm" or "rf") baseline on the fc4 features of ``model`` for ``train``.

    ``model``: the feature GQ-CNN (in memory), the path of its model card (recorded in the baseline's
    card, so ``load_baseline`` finds it), or a ``FeatureExtractor``. ``feature_dtype`` applies when
    the extractor is made here. With ``tune`` on (the default) the sweep chooses the fields of
    ``sweep_grid``: giving one of them a value other than its default raises ``InputError``."""
    values = dict(
        kind=kind,
        seed=seed,
        n_components=n_components,
        n_estimators=n_estimators,
        max_depth=max_depth,
        max_samples=max_samples,
        svm_c=svm_c,
        svm_kernel=svm_kernel,
        calibration_cv=calibration_cv,
        tune=tune,
        svm_gamma_scale=svm_gamma_scale,
        rf_max_features=rf_max_features,
        rf_min_samples_leaf=rf_min_samples_leaf,
    )
    config = baseline_config("fit_baseline", **values)
    defaults = BaselineConfig.model_fields
    _refuse_swept(
        config, {k: v for k, v in values.items() if v != defaults[k].default}, "fit_baseline", "pass tune=False"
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
    config = baseline_config(
        where, kind=kind, **{k: v for k, v in params.items() if k not in ("feature_dtype", "n_jobs")}
    )
    _refuse_swept(config, values or {}, where, "set tune: false")
    return params
