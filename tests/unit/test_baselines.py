"""Table 1's SVM and random-forest baselines on GQ-CNN fc4 features: the features, fitting, predicting,
evaluating (their cards and parameter files: test_baseline_cards.py)."""

import copy
import warnings

import numpy as np
import pytest
import torch
from sklearn.metrics import average_precision_score

from baseline_data import FAST_SVM, NORM, UNTUNED, fit_all, make_store
from benchbin.errors import InputError
from benchbin.learn.baseline_fit import fit_baseline, fit_baseline_on_features
from benchbin.learn.baseline_predict import baseline_config, evaluate
from benchbin.learn.card import read_card
from benchbin.learn.data import ArrayData
from benchbin.learn.features import FeatureExtractor, parameters_sha256
from benchbin.learn.infer import Scorer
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
    extra = FAST_SVM if kind == "svm" else UNTUNED
    args = (store["f_train"], store["train"].label, store["extractor"])
    again = fit_baseline_on_features(baseline_config(kind=kind, **extra), *args)
    other = fit_baseline_on_features(baseline_config(kind=kind, seed=1, **extra), *args)
    q = fitted[kind].predict_features(store["f_test"])
    np.testing.assert_array_equal(again.predict_features(store["f_test"]), q)
    assert not np.array_equal(other.predict_features(store["f_test"]), q)


def test_fit_baseline_from_a_model_card_end_to_end(store, fitted):
    b = fit_baseline("rf", store["card"], store["train"], seed=0, tune=False)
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
        b = fit_baseline_on_features(
            baseline_config(kind="rf", n_estimators=5, **UNTUNED), f[:40], y[:40], ex, name="sub"
        )
    assert b.n_components == 40 and b.config.n_components == 100
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert (
            fit_baseline_on_features(
                baseline_config(kind="rf", n_components=7, n_estimators=5, **UNTUNED), f, y, ex
            ).n_components
            == 7
        )
    rng = np.random.default_rng(0)
    wide = rng.random((1030, 1024), dtype=np.float32)
    with pytest.warns(UserWarning, match=r"PCA keeps 1024 components, not the 2000 asked"):
        b = fit_baseline_on_features(
            baseline_config(kind="rf", n_components=2000, n_estimators=2, max_depth=2, **UNTUNED),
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
