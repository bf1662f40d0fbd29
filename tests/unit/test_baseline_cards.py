"""The cards of Table 1's SVM and random-forest baselines and their skops parameter files: round
trips, tampered files, other feature models, named card errors, untrusted types."""

import json

import numpy as np
import pytest
import torch

from baseline_data import NORM, fit_all, make_store
from benchbin.errors import ModelError
from benchbin.learn.baseline_card import load_baseline, read_baseline_card, save_baseline
from benchbin.learn.baseline_fit import fit_baseline_on_features
from benchbin.learn.baseline_predict import baseline_config
from benchbin.learn.card import read_card, save_model
from benchbin.learn.features import FeatureExtractor
from benchbin.learn.gqcnn import GQCNN
from conftest import one_blas_thread

torch.set_num_threads(2)


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    yield from one_blas_thread()


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A model card of GQCNN(seed 0) in a folder, the loaded model, its features for train / test."""
    return make_store(tmp_path_factory.mktemp("baselines"))


@pytest.fixture(scope="module")
def fitted(store):
    return fit_all(store)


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
