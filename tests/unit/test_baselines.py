"""Table 1's SVM and random-forest baselines on GQ-CNN fc4 features, and their card + skops storage."""

import copy
import json
import warnings

import numpy as np
import pytest
import torch
from sklearn.metrics import average_precision_score

from benchbin.errors import InputError, ModelError
from benchbin.learn.baseline_card import load_baseline, read_baseline_card, save_baseline
from benchbin.learn.baseline_fit import fit_baseline, fit_baseline_on_features
from benchbin.learn.baseline_predict import baseline_config, evaluate
from benchbin.learn.card import load_model, read_card, save_model
from benchbin.learn.data import ArrayData
from benchbin.learn.features import FeatureExtractor, parameters_sha256
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.infer import Scorer
from conftest import one_blas_thread

torch.set_num_threads(2)
NORM = (0.69, 0.012, 0.68, 0.011)
FAST_SVM = dict(n_estimators=10, max_samples=100)  # the shape of the real thing, sized for a test


def separable(n: int, seed: int, name: str) -> ArrayData:
    """Depth crops of a table at ~0.7 m with one bump: tall (3-5 cm, label 1) or low (0-1.2 cm, label 0)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:32, :32]
    label = (np.arange(n) % 2).astype(np.uint8)
    rng.shuffle(label)
    h = np.where(label == 1, rng.uniform(0.03, 0.05, n), rng.uniform(0.0, 0.012, n))
    table = 0.7 + rng.normal(0, 0.005, n)
    cy, cx = rng.uniform(10, 22, (2, n))
    r = rng.uniform(3, 7, n)
    blob = np.exp(-((yy - cy[:, None, None]) ** 2 + (xx - cx[:, None, None]) ** 2) / (2 * r[:, None, None] ** 2))
    crops = (table[:, None, None] - h[:, None, None] * blob + rng.normal(0, 0.0005, (n, 32, 32))).astype(np.float32)
    depth = (table - h - rng.uniform(0.005, 0.02, n)).astype(np.float32)
    return ArrayData(crops, depth, label, name=name)


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    yield from one_blas_thread()


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A model card of GQCNN(seed 0) in a folder, the loaded model, its features for train / test."""
    folder = tmp_path_factory.mktemp("baselines")
    model = GQCNN(torch.Generator().manual_seed(0))
    model.set_normalization(*NORM)
    card = save_model(model, folder, "gq-random")
    loaded = load_model(card)  # what every baseline here uses: the card's (bf16-rounded) weights
    extractor = FeatureExtractor.from_card(card)
    train, test = separable(160, 1, "train"), separable(80, 2, "test")
    return dict(
        folder=folder,
        card=card,
        model=loaded,
        extractor=extractor,
        train=train,
        test=test,
        f_train=extractor.of(train),
        f_test=extractor.of(test),
    )


@pytest.fixture(scope="module")
def fitted(store):
    cfg = {
        "svm": baseline_config(kind="svm", **FAST_SVM),
        "rf": baseline_config(kind="rf"),
        "svm-linear": baseline_config(kind="svm", svm_kernel="linear", **FAST_SVM),
    }
    return {
        k: fit_baseline_on_features(c, store["f_train"], store["train"].label, store["extractor"])
        for k, c in cfg.items()
    }


# -- features -----------------------------------------------------------------------------------
def test_features_are_the_fc4_activations_in_any_chunking(store):
    crops, depth = store["test"].crops[:12], store["test"].depth_m[:12]
    with torch.no_grad():
        want = store["model"].features(torch.from_numpy(crops).unsqueeze(1), torch.from_numpy(depth)).numpy()
    small = FeatureExtractor(store["model"], micro_batch=5, chunk=7, channels_last=False)(crops, depth)
    assert small.shape == (12, 1024) and small.dtype == np.float32
    np.testing.assert_allclose(small, want, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(store["f_test"][:12], want, rtol=1e-4, atol=1e-5)
    assert (want > 0).mean() > 0.1  # ReLU features that are not all dead
    assert store["extractor"](crops[:0], depth[:0]).shape == (0, 1024)


def test_feature_extractor_rejects_bad_input(store):
    ex = store["extractor"]
    crops, depth = store["test"].crops[:4].copy(), store["test"].depth_m[:4].copy()
    with pytest.raises(InputError, match=r"crops must have shape \(n, 32, 32\) \(got \(4, 32, 31\)\)"):
        ex(crops[:, :, :31], depth)
    with pytest.raises(InputError, match=r"depth_m must have shape \(4,\)"):
        ex(crops, depth[:3])
    depth[2] = np.nan
    with pytest.raises(InputError, match=r"grasps.npz: crops/depth_m: row 2 gives non-finite"):
        ex(crops, depth, name="grasps.npz")
    with pytest.raises(InputError, match="FeatureExtractor needs a GQCNN"):
        FeatureExtractor("gq.json")


def test_parameters_sha256_identifies_the_weights(store):
    m = store["model"]
    assert store["extractor"].identity.parameters_sha256 == parameters_sha256(m)
    assert store["extractor"].identity.card == "gq-random.json"
    assert store["extractor"].identity.weights_sha256 == read_card(store["card"]).weights.sha256
    other = copy.deepcopy(m)
    assert parameters_sha256(other) == parameters_sha256(m)
    with torch.no_grad():
        other.conv2_1.weight[3, 2, 1, 1] += 1e-3
    assert parameters_sha256(other) != parameters_sha256(m)
    other.load_state_dict(m.state_dict())
    assert parameters_sha256(other) == parameters_sha256(m)
    other.set_normalization(0.7, *NORM[1:])
    assert parameters_sha256(other) != parameters_sha256(m)  # normalisation is part of the model


# -- fitting and predicting ---------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["svm", "rf", "svm-linear"])
def test_baselines_beat_chance_on_separable_data(store, fitted, kind):
    b = fitted[kind]
    q = b.predict_features(store["f_test"])
    y = store["test"].label
    assert q.shape == (80,) and q.dtype == np.float64 and np.all((q >= 0) & (q <= 1))
    accuracy = np.mean((q >= 0.5) == (y == 1))
    assert accuracy >= 0.9, accuracy  # chance is 0.5
    assert average_precision_score(y, q) >= 0.9
    assert b.n_components == 100 and b.pca.n_components_ == 100
    assert b.kind == kind.split("-")[0] and b.fit_info.samples == 160 and b.fit_info.positive_fraction == 0.5


def test_the_models_are_the_papers(fitted):
    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.ensemble import BaggingClassifier, RandomForestClassifier
    from sklearn.svm import SVC, LinearSVC

    rf = fitted["rf"].classifier
    assert isinstance(rf, RandomForestClassifier) and len(rf.estimators_) == 50
    assert max(t.get_depth() for t in rf.estimators_) <= 10
    svm = fitted["svm"].classifier
    assert isinstance(svm, BaggingClassifier) and len(svm.estimators_) == 10 and svm.max_samples == 100
    one = svm.estimators_[0]
    assert isinstance(one, CalibratedClassifierCV) and isinstance(one.estimator, SVC)
    assert one.estimator.kernel == "rbf" and one.method == "sigmoid" and one.cv == 3
    fitted_svc = one.calibrated_classifiers_[0].estimator
    assert fitted_svc.shape_fit_ == (100, 100)  # its 100 bootstrap rows (not all 160 with zero weights), 100 PCs
    linear = fitted["svm-linear"].classifier.estimators_[0].calibrated_classifiers_[0].estimator
    assert isinstance(linear, LinearSVC)
    assert baseline_config(kind="svm").svm_kernel == "rbf"
    assert baseline_config(kind="svm").n_estimators == 50 and baseline_config(kind="svm").max_samples == 1000
    assert baseline_config(kind="rf").max_depth == 10 and baseline_config(kind="rf").n_components == 100


@pytest.mark.parametrize("kind", ["svm", "rf"])
def test_same_seed_same_predictions_other_seed_other(store, fitted, kind):
    extra = FAST_SVM if kind == "svm" else {}
    args = (store["f_train"], store["train"].label, store["extractor"])
    again = fit_baseline_on_features(baseline_config(kind=kind, **extra), *args)
    other = fit_baseline_on_features(baseline_config(kind=kind, seed=1, **extra), *args)
    q = fitted[kind].predict_features(store["f_test"])
    np.testing.assert_array_equal(again.predict_features(store["f_test"]), q)
    assert not np.array_equal(other.predict_features(store["f_test"]), q)


def test_fit_baseline_from_a_model_card_end_to_end(store, fitted):
    b = fit_baseline("rf", store["card"], store["train"], seed=0)
    assert b.feature_model == store["extractor"].identity
    np.testing.assert_array_equal(b.predict_features(store["f_test"]), fitted["rf"].predict_features(store["f_test"]))
    q, y = fitted["rf"].predict_features(store["f_test"]), store["test"].label
    # evaluate() runs b.predict on the crops: features included
    assert evaluate(b, store["test"]) == pytest.approx(
        {"accuracy": np.mean((q >= 0.5) == (y == 1)), "ap": average_precision_score(y, q)}
    )


def test_pca_keeps_min_of_asked_features_and_samples(store):
    ex, f, y = store["extractor"], store["f_train"], store["train"].label
    with pytest.warns(
        UserWarning,
        match=r"sub: PCA keeps 40 components, not the 100 asked: "
        r"min\(100, 1024 features, 40 samples\)",
    ):
        b = fit_baseline_on_features(baseline_config(kind="rf", n_estimators=5), f[:40], y[:40], ex, name="sub")
    assert b.n_components == 40 and b.config.n_components == 100
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert (
            fit_baseline_on_features(baseline_config(kind="rf", n_components=7, n_estimators=5), f, y, ex).n_components
            == 7
        )
    rng = np.random.default_rng(0)
    wide = rng.random((1030, 1024), dtype=np.float32)
    with pytest.warns(UserWarning, match=r"PCA keeps 1024 components, not the 2000 asked"):
        b = fit_baseline_on_features(
            baseline_config(kind="rf", n_components=2000, n_estimators=2, max_depth=2),
            wide,
            (np.arange(1030) % 2).astype(np.uint8),
            ex,
        )
    assert b.n_components == 1024


def test_bad_fit_inputs_are_named(store):
    ex, f, y = store["extractor"], store["f_train"], store["train"].label
    with pytest.raises(InputError, match=r"baseline config: kind: .*'svm' or 'rf'.*\(got 'xgb'\)"):
        baseline_config(kind="xgb")
    with pytest.raises(InputError, match=r"n_components: .*greater than or equal to 1 \(got 0\)"):
        fit_baseline("rf", store["model"], store["train"], n_components=0)
    with pytest.raises(InputError, match=r"train: label: each class needs at least 3 samples .* 0 positives"):
        fit_baseline_on_features(baseline_config(kind="svm"), f, np.zeros(160, np.uint8), ex)
    with pytest.raises(InputError, match=r"train: label: must be 0 or 1 \(got 2 at index 0\)"):
        fit_baseline_on_features(baseline_config(kind="rf"), f, np.full(160, 2, np.uint8), ex)
    bad = f.copy()
    bad[5, 3] = np.inf
    with pytest.raises(InputError, match=r"train: features must be finite \(row 5 is not\)"):
        fit_baseline_on_features(baseline_config(kind="rf"), bad, y, ex)
    with pytest.raises(InputError, match="feature model must be a GQCNN, a model card path or a FeatureExtractor"):
        fit_baseline("rf", 42, store["train"])


def test_evaluate_scores_any_predictor(store):
    q = np.array([0.9, 0.8, 0.5, 0.1, 0.2, 0.3])
    data = ArrayData(store["test"].crops[:6], q.copy(), np.array([1, 0, 1, 0, 1, 0], np.uint8), name="six")

    class Fixed:  # its q is the row's depth_m
        def predict(self, crops, depth_m):
            return np.asarray(depth_m)

    scores = evaluate(Fixed(), data, chunk=4)
    assert scores["accuracy"] == pytest.approx(4 / 6)  # q >= 0.5 is a predicted success
    assert scores["ap"] == pytest.approx(average_precision_score(data.label, q))
    assert scores["ap"] == pytest.approx((1 + 2 / 3 + 3 / 5) / 3)
    neg = ArrayData(data.crops, data.depth_m, np.zeros(6, np.uint8), name="neg")
    assert evaluate(Fixed(), neg)["ap"] is None
    s = evaluate(Scorer(store["model"]), data)
    assert set(s) == {"accuracy", "ap"} and 0 <= s["accuracy"] <= 1

    class Broken:
        def predict(self, crops, depth_m):
            return np.full(len(crops), 1.5)

    with pytest.raises(InputError, match=r"Broken.predict must return 6 probabilities in \[0, 1\]"):
        evaluate(Broken(), data)


# -- the card and the parameter file --------------------------------------------------------------
@pytest.mark.parametrize("kind", ["svm", "rf"])
def test_save_load_round_trip_gives_identical_predictions(store, fitted, kind):
    b = fitted[kind]
    card_path = save_baseline(
        b,
        store["folder"],
        f"{kind}-base",
        protocol="protocols/baselines.yaml",
        protocol_hash="ab" * 32,
        dataset_manifest_hash="cd" * 32,
        val_accuracy=0.93,
        val_ap=0.91,
    )
    raw = json.loads(card_path.read_text())
    assert raw["kind"] == kind and raw["pca"]["n_components"] == 100 and raw["config"]["n_components"] == 100
    assert raw["feature_model"]["card"] == "gq-random.json"
    assert raw["feature_model"]["weights_sha256"] == read_card(store["card"]).weights.sha256
    assert raw["training"]["protocol"] == "protocols/baselines.yaml" and raw["training"]["samples"] == 160
    assert raw["training"]["dataset_manifest_hash"] == "cd" * 32
    assert raw["validation"] == {"accuracy": 0.93, "ap": 0.91}
    assert raw["parameters"]["file"] == f"{kind}-base.skops" and raw["parameters"]["format"] == "skops"
    loaded = load_baseline(card_path)  # finds gq-random.json next to the card
    assert loaded.feature_model == b.feature_model and loaded.kind == kind and loaded.n_components == 100
    np.testing.assert_array_equal(loaded.predict_features(store["f_test"]), b.predict_features(store["f_test"]))
    if kind == "rf":  # features recomputed by the loaded feature model, same shapes: same numbers
        q = loaded.predict(store["test"].crops, store["test"].depth_m)
        np.testing.assert_array_equal(q, b.predict_features(store["f_test"]))
    also = load_baseline(card_path, feature_model=store["model"])
    np.testing.assert_array_equal(also.predict_features(store["f_test"]), b.predict_features(store["f_test"]))


@pytest.fixture(scope="module")
def saved_rf(store, fitted):
    return save_baseline(fitted["rf"], store["folder"], "rf-check")


def test_a_tampered_parameter_file_is_refused(saved_rf):
    params = saved_rf.with_name("rf-check.skops")
    original = params.read_bytes()
    try:
        blob = bytearray(original)
        blob[len(blob) // 2] ^= 0xFF
        params.write_bytes(bytes(blob))
        with pytest.raises(ModelError, match=rf"{params}: sha256 [0-9a-f]{{64}} does not match the card {saved_rf}"):
            load_baseline(saved_rf)
        params.unlink()
        with pytest.raises(ModelError, match=rf"parameter file {params} not found"):
            load_baseline(saved_rf)
    finally:
        params.write_bytes(original)
    load_baseline(saved_rf)


def test_a_different_feature_model_is_refused(store, saved_rf, tmp_path):
    other = GQCNN(torch.Generator().manual_seed(1))  # another initialisation: other features
    other.set_normalization(*NORM)
    with pytest.raises(
        ModelError,
        match=rf"{saved_rf}: the given feature model's parameters sha256 [0-9a-f]{{64}} "
        r"differs from feature_model.parameters_sha256 .*\(gq-random.json\)",
    ):
        load_baseline(saved_rf, feature_model=other)
    # the same card name, other weights: the card's weights sha256 differs
    for suffix in (".json", ".skops"):
        (tmp_path / f"rf-check{suffix}").write_bytes(saved_rf.with_suffix(suffix).read_bytes())
    save_model(other, tmp_path, "gq-random")
    with pytest.raises(
        ModelError,
        match=r"feature model .*gq-random.json has weights sha256 [0-9a-f]{64}, the "
        r"baseline was fitted on feature_model.weights_sha256",
    ):
        load_baseline(tmp_path / "rf-check.json")
    with pytest.raises(ModelError, match="computes bf16 features, the baseline wants fp32"):
        ex = store["extractor"]
        ex.dtype = "bf16"  # a stand-in for a bf16 extractor (bf16 needs a CPU that has it)
        try:
            load_baseline(saved_rf, feature_model=ex)
        finally:
            ex.dtype = "fp32"


def test_an_in_memory_feature_model_must_be_given_back(store):
    ex = FeatureExtractor(store["model"])  # same weights as the card, but no card recorded
    b = fit_baseline_on_features(baseline_config(kind="rf", n_estimators=5), store["f_train"], store["train"].label, ex)
    card_path = save_baseline(b, store["folder"], "rf-memory")
    assert json.loads(card_path.read_text())["feature_model"]["card"] is None
    with pytest.raises(
        ModelError,
        match=r"feature_model.card: the baseline was fitted on a feature model without "
        r"a model card; pass the same GQ-CNN",
    ):
        load_baseline(card_path)
    loaded = load_baseline(card_path, feature_model=store["model"])
    np.testing.assert_array_equal(loaded.predict_features(store["f_test"]), b.predict_features(store["f_test"]))


def test_card_errors_name_the_file_and_field(store, saved_rf, tmp_path):
    raw = json.loads(saved_rf.read_text())
    params = saved_rf.with_name("rf-check.skops")
    (tmp_path / "rf-check.skops").write_bytes(params.read_bytes())

    def broken(change):
        r = json.loads(json.dumps(raw))
        change(r)
        p = tmp_path / "rf-check.json"
        p.write_text(json.dumps(r))
        return p

    p = broken(lambda r: r.update(format_version=9))
    with pytest.raises(ModelError, match=rf"{p}: format_version: this benchbin reads version 1 \(got 9\)"):
        read_baseline_card(p)
    p = broken(lambda r: r["config"].update(n_estimators=60))
    with pytest.raises(ModelError, match=rf"{p}: config_hash: .* is not the hash of config"):
        read_baseline_card(p)
    p = broken(lambda r: r["pca"].update(n_components=0))
    with pytest.raises(ModelError, match=rf"{p}: pca.n_components: .*greater than or equal to 1 \(got 0\)"):
        read_baseline_card(p)
    p = broken(lambda r: r["pca"].update(n_components=50))
    with pytest.raises(ModelError, match=r"rf-check.skops: pca must be a PCA of 1024 features to 50 components"):
        load_baseline(p, feature_model=store["model"])
    p = broken(lambda r: r["parameters"].update(sklearn_version="0.24.2"))
    with pytest.raises(ModelError, match=r"parameters.sklearn_version: fitted with scikit-learn 0.24.2, this is"):
        load_baseline(p, feature_model=store["model"])
    with pytest.raises(ModelError, match=r"baseline card not found"):
        load_baseline(tmp_path / "nope.json")


def test_untrusted_types_are_refused(saved_rf, tmp_path):
    import hashlib
    import fractions

    import skops.io as sio

    from benchbin.learn.baseline_card import TRUSTED_TYPES

    assert sio.get_untrusted_types(file=saved_rf.with_name("rf-check.skops")) == ["sklearn.tree._tree.Tree"]
    assert set(TRUSTED_TYPES) == {
        "sklearn.calibration._CalibratedClassifier",
        "sklearn.calibration._SigmoidCalibration",
        "sklearn.tree._tree.Tree",
    }
    blob = sio.dumps({"pca": fractions.Fraction(1, 3), "classifier": None})
    (tmp_path / "rf-check.skops").write_bytes(blob)
    raw = json.loads(saved_rf.read_text())
    raw["parameters"]["sha256"] = hashlib.sha256(blob).hexdigest()
    (tmp_path / "rf-check.json").write_text(json.dumps(raw))
    (tmp_path / "gq-random.json").write_bytes(saved_rf.with_name("gq-random.json").read_bytes())
    (tmp_path / "gq-random.safetensors").write_bytes(saved_rf.with_name("gq-random.safetensors").read_bytes())
    with pytest.raises(ModelError, match=r"rf-check.skops: holds untrusted type fractions.Fraction"):
        load_baseline(tmp_path / "rf-check.json")
