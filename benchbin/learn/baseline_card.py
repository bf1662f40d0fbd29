"""A fitted baseline on disk: ``<name>.skops`` (PCA + classifier) + ``<name>.json`` (its card).

    {"format": "benchbin-baseline-card", "format_version": 1, "name": ..., "kind": "svm" | "rf",
     "config": {"kind": ..., "n_components": 100, "seed": 0, "n_estimators": 50, ...},
     "config_hash": ...,
     "pca": {"n_components": <kept>, "explained_variance_ratio": <sum over the kept components>},
     "feature_model": {"card": "<model card file>" | null, "weights_sha256": ... | null,
                       "parameters_sha256": ..., "dtype": "fp32" | "bf16"},
     "training": {"protocol", "protocol_hash", "dataset_manifest_hash", "data", "samples",
                  "positive_fraction", "max_samples_used",
                  "tuning": {"grid", "candidates": [{"values", "selection_ap"}, ...], "chosen",
                             "fit_rows", "selection_rows", "sweep_estimators"} | null},
     "validation": {"accuracy": ..., "ap": ...},
     "parameters": {"file": "<name>.skops", "format": "skops", "sha256": ..., "sklearn_version": ...,
                    "skops_version": ...},
     "created": ..., "benchbin_version": ...}

The fitted scikit-learn objects are stored with skops, never pickle, and loaded with an explicit
list of trusted types (``TRUSTED_TYPES``, on top of skops' own defaults: scikit-learn estimators,
numpy and builtins); a file holding any other type is refused before anything in it is built.
``load_baseline`` checks the card, the sha256 of the parameter file, the scikit-learn version (same
major.minor: a fitted estimator's internals are not stable across versions), the loaded objects'
types and shapes, and that the feature model is the one recorded: the model card's weights sha256
when the feature model comes from a card, and the sha256 of its parameters always. Every mismatch
raises ``ModelError`` naming the file and what differs. Files are written atomically, the
parameters first.

Cards written before the parameter sweep existed still load: their config lacks ``tune``,
``svm_gamma_scale``, ``rf_max_features`` and ``rf_min_samples_leaf`` and their training lacks
``tuning``. ``config_hash`` is checked against the config as the card stores it (the fields it
holds), and a config without ``tune`` is read with ``tune`` false (it was fitted untuned); the other
new fields' defaults are the values those fits used.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import zipfile
from datetime import datetime, timezone
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from ..versions import __version__
from benchbin.errors import InputError, ModelError
from benchbin.learn.baseline_predict import Baseline, BaselineConfig, FitInfo, Tuning, config_hash
from benchbin.learn.card import read_card, sha256_file, write_atomic
from benchbin.learn.card_file import CardFormat, read_card_file
from benchbin.learn.features import FEATURE_WIDTH, FeatureExtractor, parameters_sha256
from benchbin.learn.gqcnn import GQCNN

BASELINE_CARD_FORMAT = "benchbin-baseline-card"
BASELINE_CARD_FORMAT_VERSION = 1
# the types a baseline file may hold beyond skops' defaults (found with skops.io.get_untrusted_types)
TRUSTED_TYPES = [
    "sklearn.calibration._CalibratedClassifier",
    "sklearn.calibration._SigmoidCalibration",
    "sklearn.tree._tree.Tree",
]
_NAME = re.compile(r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-]*$")
_SHA = r"^[0-9a-f]{64}$"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PcaInfo(_Strict):
    n_components: int = Field(ge=1)
    explained_variance_ratio: float


class FeatureModelInfo(_Strict):
    card: str | None
    weights_sha256: str | None = Field(pattern=_SHA)
    parameters_sha256: str = Field(pattern=_SHA)
    dtype: Literal["fp32", "bf16"]


class BaselineTraining(_Strict):
    protocol: str | None = None
    protocol_hash: str | None = None
    dataset_manifest_hash: str | None = None
    data: str
    samples: int = Field(ge=1)
    positive_fraction: float = Field(ge=0, le=1)
    max_samples_used: int | None
    tuning: Tuning | None = None  # the parameter sweep; None: fitted untuned, or a card from before the sweep


class BaselineValidation(_Strict):
    accuracy: float | None = None
    ap: float | None = None


class ParametersInfo(_Strict):
    file: str
    format: Literal["skops"]
    sha256: str = Field(pattern=_SHA)
    sklearn_version: str
    skops_version: str


class BaselineCard(_Strict):
    format: Literal["benchbin-baseline-card"]
    format_version: int
    name: str
    kind: Literal["svm", "rf"]
    config: BaselineConfig
    config_hash: str = Field(pattern=_SHA)
    pca: PcaInfo
    feature_model: FeatureModelInfo
    training: BaselineTraining
    validation: BaselineValidation = BaselineValidation()
    parameters: ParametersInfo
    created: str
    benchbin_version: str


def _hint(protocol: str | None) -> str:
    return f"; refit it with the protocol {protocol!r}" if protocol else "; refit it"


def save_baseline(
    baseline: Baseline,
    folder: str | Path,
    name: str,
    *,
    protocol: str | None = None,
    protocol_hash: str | None = None,
    dataset_manifest_hash: str | None = None,
    val_accuracy: float | None = None,
    val_ap: float | None = None,
) -> Path:
    """Write ``<folder>/<name>.skops`` and ``<folder>/<name>.json``; return the card's path."""
    import sklearn
    import skops
    import skops.io as sio

    if not isinstance(baseline, Baseline):
        raise ModelError(f"save_baseline needs a Baseline (got {type(baseline).__name__})")
    if not isinstance(name, str) or not _NAME.match(name):
        raise ModelError(f"baseline name must be letters, digits, - _ . and not start with '.' (got {name!r})")
    for label, v in (("val_accuracy", val_accuracy), ("val_ap", val_ap)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= 1.0):
            raise ModelError(f"{label} must be in [0, 1] (got {v!r})")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    # deflated: the SVMs' support vectors are float32 PCA values held as float64, half zero bits
    # (the shipped 50-SVM baseline: 10.6 MB instead of 21.6)
    blob = sio.dumps(
        {"pca": baseline.pca, "classifier": baseline.classifier}, compression=zipfile.ZIP_DEFLATED, compresslevel=6
    )
    params_path = folder / f"{name}.skops"
    write_atomic(params_path, blob)
    ident, info = baseline.feature_model, baseline.fit_info
    card = BaselineCard(
        format=BASELINE_CARD_FORMAT,
        format_version=BASELINE_CARD_FORMAT_VERSION,
        name=name,
        kind=baseline.kind,
        config=baseline.config,
        config_hash=config_hash(baseline.config),
        pca=PcaInfo(
            n_components=baseline.n_components,
            explained_variance_ratio=float(baseline.pca.explained_variance_ratio_.sum()),
        ),
        feature_model=FeatureModelInfo(
            card=ident.card,
            weights_sha256=ident.weights_sha256,
            parameters_sha256=ident.parameters_sha256,
            dtype=baseline.extractor.dtype,
        ),
        training=BaselineTraining(
            protocol=protocol,
            protocol_hash=protocol_hash,
            dataset_manifest_hash=dataset_manifest_hash,
            data=info.data,
            samples=info.samples,
            positive_fraction=info.positive_fraction,
            max_samples_used=info.max_samples_used,
            tuning=info.tuning,
        ),
        validation=BaselineValidation(accuracy=val_accuracy, ap=val_ap),
        parameters=ParametersInfo(
            file=params_path.name,
            format="skops",
            sha256=hashlib.sha256(blob).hexdigest(),
            sklearn_version=sklearn.__version__,
            skops_version=skops.__version__,
        ),
        created=datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        benchbin_version=__version__,
    )
    card_path = folder / f"{name}.json"
    write_atomic(card_path, (json.dumps(card.model_dump(mode="json"), indent=2) + "\n").encode())
    return card_path


BASELINE_CARD = CardFormat(
    format=BASELINE_CARD_FORMAT,
    version=BASELINE_CARD_FORMAT_VERSION,
    schema=BaselineCard,
    what="baseline card",
    companion_field="parameters",
    companion_what="parameter",
    hint=_hint,
)


def read_baseline_card(card_path: str | Path, *, kind: str | None = None, companion: bool = False) -> BaselineCard:
    """Parse and validate a baseline card (``card_file.read_card_file``: JSON only), and check that
    its config is the one its kind and hash say; ``kind``: it must be a card of that kind (``svm``,
    ``rf``); ``companion``: its parameter file must be found (it is not read)."""
    return _read(card_path, kind, companion).card


def _read(card_path: str | Path, kind: str | None, companion: bool):
    read = read_card_file(card_path, BASELINE_CARD, companion=companion)
    card_path, card, hint = read.path, read.card, read.hint
    if kind is not None and card.kind != kind:
        raise ModelError(f"{card_path}: kind: a {card.kind} baseline card; the {kind} policy needs a {kind} one")
    if card.config.kind != card.kind:
        raise ModelError(f"{card_path}: config.kind: {card.config.kind!r} differs from kind {card.kind!r}{hint}")
    stored = _stored_config_hash(card.config)
    if stored != card.config_hash:
        raise ModelError(f"{card_path}: config_hash: {card.config_hash} is not the hash of config ({stored}){hint}")
    if "tune" not in card.config.model_fields_set:  # a card from before the sweep: fitted untuned
        card = card.model_copy(update={"config": card.config.model_copy(update={"tune": False})})
        read = dataclasses.replace(read, card=card)
    return read


def _stored_config_hash(config: BaselineConfig) -> str:
    """``config_hash`` of the config as the card holds it: the fields it stores (all of them in a card
    written now, the older fields only in one written before the sweep)."""
    stored = config.model_dump(mode="json", exclude_unset=True)
    return hashlib.sha256(json.dumps(stored, sort_keys=True).encode()).hexdigest()


def _feature_extractor(card_path: Path, card: BaselineCard, feature_model, dtype: str, hint: str) -> FeatureExtractor:
    """The extractor to use, after checking that it is the feature model the card records."""
    rec = card.feature_model
    if feature_model is None:
        if rec.card is None:
            raise ModelError(
                f"{card_path}: feature_model.card: the baseline was fitted on a feature model "
                f"without a model card; pass the same GQ-CNN as feature_model"
            )
        if Path(rec.card).name != rec.card:
            raise ModelError(f"{card_path}: feature_model.card must be a file name next to the card (got {rec.card!r})")
        feature_model = card_path.parent / rec.card
    if isinstance(feature_model, (str, Path)):
        model_card_path = Path(feature_model)
        model_card = read_card(model_card_path)
        if rec.weights_sha256 is not None and model_card.weights.sha256 != rec.weights_sha256:
            raise ModelError(
                f"{card_path}: feature model {model_card_path} has weights sha256 "
                f"{model_card.weights.sha256}, the baseline was fitted on feature_model.weights_sha256 "
                f"{rec.weights_sha256} ({rec.card}){hint}"
            )
        extractor = FeatureExtractor.from_card(model_card_path, dtype=dtype)
    elif isinstance(feature_model, GQCNN):
        digest = parameters_sha256(feature_model)
        if digest != rec.parameters_sha256:
            raise ModelError(
                f"{card_path}: the given feature model's parameters sha256 {digest} differs from "
                f"feature_model.parameters_sha256 {rec.parameters_sha256} "
                f"({rec.card or 'a model without a card'}){hint}"
            )
        extractor = FeatureExtractor(feature_model, dtype=dtype)
    elif isinstance(feature_model, FeatureExtractor):
        extractor = feature_model
        if extractor.dtype != dtype:
            raise ModelError(
                f"{card_path}: the given feature extractor computes {extractor.dtype} features, "
                f"the baseline wants {dtype} (feature_model.dtype {rec.dtype})"
            )
    else:
        raise ModelError(
            f"{card_path}: feature_model must be a model card path, a GQCNN or a FeatureExtractor "
            f"(got {type(feature_model).__name__})"
        )
    if extractor.identity.parameters_sha256 != rec.parameters_sha256:
        raise ModelError(
            f"{card_path}: the feature model's parameters sha256 {extractor.identity.parameters_sha256} "
            f"differs from feature_model.parameters_sha256 {rec.parameters_sha256} "
            f"({rec.card or 'a model without a card'}){hint}"
        )
    return extractor


def _check_objects(params_path: Path, card: BaselineCard, obj, hint: str):
    from sklearn.decomposition import PCA
    from sklearn.ensemble import BaggingClassifier, RandomForestClassifier

    if not isinstance(obj, dict) or set(obj) != {"pca", "classifier"}:
        got = sorted(obj) if isinstance(obj, dict) else type(obj).__name__
        raise ModelError(f"{params_path}: must hold a dict with 'pca' and 'classifier' (got {got}){hint}")
    pca, clf = obj["pca"], obj["classifier"]
    if (
        not isinstance(pca, PCA)
        or getattr(pca, "n_features_in_", None) != FEATURE_WIDTH
        or getattr(pca, "n_components_", None) != card.pca.n_components
    ):
        raise ModelError(
            f"{params_path}: pca must be a PCA of {FEATURE_WIDTH} features to {card.pca.n_components} "
            f"components (pca.n_components in the card){hint}"
        )
    want = BaggingClassifier if card.kind == "svm" else RandomForestClassifier
    if type(clf) is not want:
        raise ModelError(
            f"{params_path}: classifier is a {type(clf).__name__}, a {card.kind} baseline needs a {want.__name__}{hint}"
        )
    if getattr(clf, "n_features_in_", None) != card.pca.n_components:
        raise ModelError(
            f"{params_path}: classifier takes {getattr(clf, 'n_features_in_', None)} features, "
            f"pca.n_components is {card.pca.n_components}{hint}"
        )
    if len(getattr(clf, "estimators_", [])) != card.config.n_estimators:
        raise ModelError(
            f"{params_path}: classifier has {len(getattr(clf, 'estimators_', []))} estimators, "
            f"config.n_estimators is {card.config.n_estimators}{hint}"
        )
    if [int(c) for c in getattr(clf, "classes_", [])] != [0, 1]:
        raise ModelError(
            f"{params_path}: classifier classes are {list(getattr(clf, 'classes_', []))}, not [0, 1]{hint}"
        )
    return pca, clf


def load_baseline(
    card_path: str | Path,
    feature_model: GQCNN | FeatureExtractor | str | Path | None = None,
    *,
    dtype: Literal["fp32", "bf16"] | None = None,
) -> Baseline:
    """The baseline a card describes, after every check in the module docstring.

    ``feature_model``: None (the model card the baseline card names, next to it), a model card path,
    a GQCNN or a FeatureExtractor; it must be the feature model the baseline was fitted on.
    ``dtype``: the feature dtype (default: the one the baseline was fitted with)."""
    import sklearn
    import skops.io as sio

    card_path = Path(card_path)
    read = _read(card_path, None, companion=True)
    card, hint, params_path = read.card, read.hint, read.companion
    if dtype is None:
        dtype = card.feature_model.dtype
    if dtype not in ("fp32", "bf16"):
        raise InputError(f"dtype must be 'fp32' or 'bf16' (got {dtype!r})")
    digest = sha256_file(params_path)
    if digest != card.parameters.sha256:
        raise ModelError(
            f"{params_path}: sha256 {digest} does not match the card {card_path} "
            f"(parameters.sha256 {card.parameters.sha256}){hint}"
        )
    ours, theirs = sklearn.__version__.split(".")[:2], card.parameters.sklearn_version.split(".")[:2]
    if ours != theirs:
        raise ModelError(
            f"{card_path}: parameters.sklearn_version: fitted with scikit-learn "
            f"{card.parameters.sklearn_version}, this is {sklearn.__version__}{hint}"
        )
    extractor = _feature_extractor(card_path, card, feature_model, dtype, hint)
    try:
        untrusted = sio.get_untrusted_types(file=params_path)
        unknown = sorted(set(untrusted) - set(TRUSTED_TYPES))
        if unknown:
            raise ModelError(
                f"{params_path}: holds untrusted type {unknown[0]} ({len(unknown)} in all); refusing to load it{hint}"
            )
        obj = sio.load(params_path, trusted=TRUSTED_TYPES)
    except ModelError:
        raise
    except Exception as e:  # a corrupt archive or schema: skops raises many kinds
        raise ModelError(f"{params_path}: not a readable skops file ({type(e).__name__}: {e}){hint}") from None
    pca, clf = _check_objects(params_path, card, obj, hint)
    t = card.training
    info = FitInfo(
        data=t.data,
        samples=t.samples,
        positive_fraction=t.positive_fraction,
        max_samples_used=t.max_samples_used,
        tuning=t.tuning,
    )
    return Baseline(card.config, pca, clf, extractor, info)
