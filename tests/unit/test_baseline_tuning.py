"""The parameter sweep of Table 1's SVM and random-forest baselines (``tune``): the split, the choice,
determinism, ``tune`` off as before the sweep, the record in the card, and bad settings. Grids are
made tiny here (monkeypatched) so that each fit takes a fraction of a second."""

import hashlib
import json

import numpy as np
import pytest
import torch

import benchbin.learn.baseline_fit as bf
import benchbin.report.average_precision as ap_module
from baseline_data import make_store
from benchbin.errors import InputError
from benchbin.learn.baseline_card import load_baseline, read_baseline_card, save_baseline
from benchbin.learn.baseline_fit import fit_baseline, fit_baseline_on_features, fit_params, selection_split, sweep_grid
from benchbin.learn.baseline_predict import baseline_config
from builders import REPO_ROOT
from conftest import one_blas_thread

torch.set_num_threads(2)

SMALL_SVM = dict(n_estimators=3, max_samples=60)
SMALL_RF = dict(n_estimators=4)


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    yield from one_blas_thread()


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("tuning"))


def fit(store, **config):
    return fit_baseline_on_features(
        baseline_config(**config), store["f_train"], store["train"].label, store["extractor"]
    )


def test_the_grids_sweep_what_the_paper_leaves_unsaid():
    assert sweep_grid(baseline_config(kind="svm")) == {
        "svm_c": (0.1, 1.0, 10.0),
        "svm_gamma_scale": (0.3, 1.0, 3.0),
        "max_samples": (1000, 4000),
    }
    assert sweep_grid(baseline_config(kind="svm", svm_kernel="linear")) == {"svm_c": (0.1, 1.0, 10.0)}
    assert sweep_grid(baseline_config(kind="rf")) == {"rf_max_features": ("sqrt", 0.3), "rf_min_samples_leaf": (1, 5)}
    c = baseline_config(kind="rf")
    assert c.tune is True and c.svm_gamma_scale == 1.0 and c.rf_max_features == "sqrt" and c.rf_min_samples_leaf == 1
    assert bf.SWEEP_SVMS == 10 and (bf.SELECTION_FRACTION, bf.SELECTION_CAP) == (0.2, 5000)


def test_the_selection_split_is_stratified_seeded_and_capped():
    y = (np.arange(1000) % 4 == 0).astype(np.int64)  # 250 positives
    fit_rows, sel = selection_split(y, 0)
    assert len(sel) == 200 and y[sel].sum() == 50 and len(fit_rows) == 800
    assert np.array_equal(np.sort(np.concatenate([fit_rows, sel])), np.arange(1000))
    again, other = selection_split(y, 0)[1], selection_split(y, 1)[1]
    assert np.array_equal(again, sel) and not np.array_equal(other, sel)
    big = np.zeros(40_000, np.int64)
    big[::10] = 1
    fit_rows, sel = selection_split(big, 3)
    assert len(sel) == 5000 and big[sel].sum() == 500 and len(fit_rows) == 35_000


def test_the_best_selection_ap_wins_the_first_on_a_tie(store, monkeypatch):
    scores = iter([0.5, 0.9, 0.9, 0.2])  # the forest grid's 4 candidates, in grid order
    monkeypatch.setattr(ap_module, "average_precision", lambda q, y: next(scores))
    b = fit(store, kind="rf", **SMALL_RF)
    t = b.fit_info.tuning
    assert [c.selection_ap for c in t.candidates] == [0.5, 0.9, 0.9, 0.2]
    assert [c.values for c in t.candidates] == [
        {"rf_max_features": "sqrt", "rf_min_samples_leaf": 1},
        {"rf_max_features": "sqrt", "rf_min_samples_leaf": 5},
        {"rf_max_features": 0.3, "rf_min_samples_leaf": 1},
        {"rf_max_features": 0.3, "rf_min_samples_leaf": 5},
    ]
    assert t.chosen == {"rf_max_features": "sqrt", "rf_min_samples_leaf": 5} and t.chosen_ap == 0.9
    assert (t.fit_rows, t.selection_rows, t.sweep_estimators) == (128, 32, 4)
    assert b.config.rf_min_samples_leaf == 5 and b.config.rf_max_features == "sqrt" and b.config.tune
    assert b.classifier.min_samples_leaf == 5 and len(b.classifier.estimators_) == 4  # the final fit: as chosen
    assert "chose rf_max_features=sqrt, rf_min_samples_leaf=5 (selection AP 0.9000)" in t.summary()


def test_a_clearly_better_gamma_is_chosen_on_the_selection_rows(store, monkeypatch):
    # a gamma 1000 times scikit-learn's "scale" isolates every training row: q is flat, AP about chance
    monkeypatch.setattr(bf, "SVM_RBF_GRID", {"svm_gamma_scale": (1000.0, 1.0)})
    b = fit(store, kind="svm", **SMALL_SVM)
    t = b.fit_info.tuning
    bad, good = (c.selection_ap for c in t.candidates)
    assert good > 0.95 and bad < 0.8, (bad, good)
    assert t.chosen == {"svm_gamma_scale": 1.0} and b.config.svm_gamma_scale == 1.0
    assert t.grid == {"svm_gamma_scale": [1000.0, 1.0]} and t.sweep_estimators == 3
    assert len(b.classifier.estimators_) == 3 and b.classifier.estimators_[0].estimator.gamma == "scale"


def test_the_svm_sweep_uses_bags_of_ten(store, monkeypatch):
    monkeypatch.setattr(bf, "SVM_RBF_GRID", {"svm_c": (1.0,)})
    b = fit(store, kind="svm", n_estimators=12, max_samples=60)
    assert b.fit_info.tuning.sweep_estimators == 10 and len(b.classifier.estimators_) == 12


def test_gamma_is_the_scale_times_scikit_learns(store):
    b = fit(store, kind="svm", svm_gamma_scale=3.0, tune=False, **SMALL_SVM)
    z = b.pca.transform(store["f_train"])
    gamma = b.classifier.estimators_[0].estimator.gamma
    assert gamma == pytest.approx(3.0 / (z.shape[1] * z.var()), rel=1e-5)


def test_the_sweep_is_deterministic_under_a_seed(store, monkeypatch):
    monkeypatch.setattr(bf, "SVM_RBF_GRID", {"svm_c": (0.1, 10.0), "svm_gamma_scale": (0.3, 3.0)})
    a, b = fit(store, kind="svm", **SMALL_SVM), fit(store, kind="svm", **SMALL_SVM)
    assert a.fit_info.tuning == b.fit_info.tuning and a.config == b.config
    np.testing.assert_array_equal(a.predict_features(store["f_test"]), b.predict_features(store["f_test"]))
    other = fit(store, kind="svm", seed=1, **SMALL_SVM)  # another split and other bootstraps
    assert not np.array_equal(other.predict_features(store["f_test"]), a.predict_features(store["f_test"]))


def _untuned_by_hand(store, kind: str, seed: int):
    """The fit as it was before the sweep existed, built from scikit-learn directly."""
    import sklearn
    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.decomposition import PCA
    from sklearn.ensemble import BaggingClassifier, RandomForestClassifier
    from sklearn.svm import SVC

    pca = PCA(n_components=100, svd_solver="full", random_state=seed)
    z = pca.fit_transform(store["f_train"])
    if kind == "rf":
        clf = RandomForestClassifier(n_estimators=4, max_depth=10, random_state=seed, n_jobs=1)
    else:
        svm = CalibratedClassifierCV(SVC(kernel="rbf", C=1.0, gamma="scale"), method="sigmoid", cv=3, ensemble=False)
        clf = BaggingClassifier(svm, n_estimators=3, max_samples=60, bootstrap=True, random_state=seed, n_jobs=1)
    with sklearn.config_context(enable_metadata_routing=True):
        clf.fit(z, store["train"].label.astype(np.int64))
    return clf.predict_proba(pca.transform(store["f_test"]))[:, 1]


@pytest.mark.parametrize("kind", ["svm", "rf"])
def test_tune_off_is_the_fit_before_the_sweep(store, kind):
    extra = SMALL_SVM if kind == "svm" else SMALL_RF
    b = fit_baseline(kind, store["extractor"], store["train"], seed=2, tune=False, **extra)
    assert b.fit_info.tuning is None and b.config.tune is False
    np.testing.assert_array_equal(b.predict_features(store["f_test"]), _untuned_by_hand(store, kind, 2))


def test_the_tuning_record_round_trips_through_the_card(store, tmp_path):
    b = fit(store, kind="rf", **SMALL_RF)
    for name in ("gq-random.json", "gq-random.safetensors"):
        (tmp_path / name).write_bytes((store["folder"] / name).read_bytes())
    card_path = save_baseline(b, tmp_path, "rf-tuned")
    raw = json.loads(card_path.read_text())
    assert raw["training"]["tuning"]["chosen"] == b.fit_info.tuning.chosen
    assert raw["config"]["tune"] is True and len(raw["training"]["tuning"]["candidates"]) == 4
    assert read_baseline_card(card_path).training.tuning == b.fit_info.tuning
    loaded = load_baseline(card_path)
    assert loaded.fit_info.tuning == b.fit_info.tuning and loaded.config == b.config
    np.testing.assert_array_equal(loaded.predict_features(store["f_test"]), b.predict_features(store["f_test"]))

    # a card written before the sweep: no tuning, none of the new config fields, the old hash
    for k in ("tune", "svm_gamma_scale", "rf_max_features", "rf_min_samples_leaf"):
        del raw["config"][k]
    del raw["training"]["tuning"]
    raw["config_hash"] = hashlib.sha256(json.dumps(raw["config"], sort_keys=True).encode()).hexdigest()
    card_path.write_text(json.dumps(raw))
    old = load_baseline(card_path)
    assert old.fit_info.tuning is None and old.config.tune is False  # fitted untuned
    assert old.config.rf_max_features == "sqrt" and old.config.rf_min_samples_leaf == 1
    for kind in ("svm", "rf"):  # the shipped cards are of that age
        shipped = read_baseline_card(REPO_ROOT / "models" / f"{kind}.json")
        assert shipped.config.tune is False and shipped.training.tuning is None


def test_bad_settings_are_named(store):
    with pytest.raises(InputError, match=r"baseline config: svm_gamma_scale: .*greater than 0 \(got 0\)"):
        baseline_config(kind="svm", svm_gamma_scale=0)
    with pytest.raises(InputError, match=r"rf_max_features: .*must be 'sqrt' or a fraction .*\(got 'x'\)"):
        baseline_config(kind="rf", rf_max_features="x")
    with pytest.raises(InputError, match=r"rf_max_features: .*\(got 1.5\)"):
        baseline_config(kind="rf", rf_max_features=1.5)
    with pytest.raises(InputError, match=r"rf_min_samples_leaf: .*greater than or equal to 1 \(got 0\)"):
        baseline_config(kind="rf", rf_min_samples_leaf=0)
    with pytest.raises(InputError, match=r"p.yaml: train.baseline: rf_max_features: .*\(got 'x'\)"):
        fit_params("rf", {"rf_max_features": "x", "tune": False}, 0, "p.yaml: train.baseline")
    with pytest.raises(InputError, match=r"p.yaml: train.baseline: svm_gamma_scale: .*\(got 0\)"):
        fit_params("svm", {"svm_gamma_scale": 0}, 0, "p.yaml: train.baseline")


def test_a_swept_setting_is_refused_while_tune_is_on(store):
    where = "p.yaml: train.baseline"
    with pytest.raises(
        InputError,
        match=r"p.yaml: train.baseline.svm_c: chosen by the parameter sweep when tune is on \(got 5\); set tune",
    ):
        fit_params("svm", {"svm_c": 5}, 0, where)
    with pytest.raises(InputError, match=r"train.baseline.rf_min_samples_leaf: chosen by the parameter sweep"):
        fit_params("rf", {"rf_min_samples_leaf": 3}, 0, where)
    assert fit_params("svm", {"svm_c": 5, "tune": False}, 0, where)["svm_c"] == 5
    assert fit_params("svm", {"max_samples": 100, "svm_kernel": "linear"}, 0, where)["max_samples"] == 100
    assert fit_params("rf", {"svm_c": 5}, 0, where)["svm_c"] == 5  # not swept for the forest
    with pytest.raises(InputError, match=r"fit_baseline.max_samples: chosen by the parameter sweep .*pass tune=False"):
        fit_baseline("svm", store["extractor"], store["train"], max_samples=100)


def test_too_few_rows_for_the_sweep_are_named(store):
    y = np.zeros(20, np.uint8)
    y[:2] = 1  # 2 positives: none in the 4 selection rows
    with pytest.raises(InputError, match=r"few: tune: the sweep needs a negative and a positive .* or tune: false"):
        fit_baseline_on_features(
            baseline_config(kind="rf", **SMALL_RF), store["f_train"][:20], y, store["extractor"], name="few"
        )
