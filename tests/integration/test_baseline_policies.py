"""The svm and rf policies (the feature baselines planning with the GQ-CNN policies' CEM) and the
training protocols that fit them (``train.kind``)."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from benchbin.errors import ModelError, ProtocolError
from benchbin.learn.baseline_card import load_baseline, read_baseline_card, save_baseline
from benchbin.learn.baseline_fit import fit_baseline
from benchbin.learn.card import save_model
from benchbin.learn.data import ArrayData
from benchbin.learn.gqcnn import GQCNN
from benchbin.policy import make_policy
from benchbin.types import Observation
from benchbin.vision.crop import grasp_crops
from benchbin_policies.gqcnn import models
from conftest import box_scene, one_blas_thread, plan_ok, registered_policies
from builders import NO_TRIALS, REPO_ROOT, TINY_DEXNET20_DATASET, protocol_file

torch.set_num_threads(2)

TARGETS = {
    "svm": "benchbin_policies.gqcnn:SVMPolicy",
    "rf": "benchbin_policies.gqcnn:RFPolicy",
}
FAST = {"seed_samples": 60, "samples_per_round": 20}
# the svm untuned (its 100 rows per SVM are below the sweep's), the forest swept where fit_baseline is called
SMALL = {
    "svm": dict(n_estimators=5, max_samples=100, n_components=20, tune=False),
    "rf": dict(n_estimators=10, n_components=20),
}
TUNED_RF = {**SMALL["rf"], "tune": True}
BOX_TOP, DEEP = 0.66, 0.678  # box_scene's box top; the depth the classifiers below learn to split at


@pytest.fixture(scope="module", autouse=True)
def _registered():
    yield from registered_policies(TARGETS)


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    yield from one_blas_thread()


@pytest.fixture(scope="module")
def feature_card(tmp_path_factory):
    m = GQCNN(torch.Generator().manual_seed(0))
    m.set_normalization(0.68, 0.012, 0.68, 0.011)
    return save_model(m, tmp_path_factory.mktemp("models"), "features")


def depth_labelled(deep_wins: bool, n: int = 600, seed: int = 0) -> ArrayData:
    """Crops of the box scene at random centres on the box and angles, at depths spread over the
    candidates' range, labelled only by the depth: 1 when deeper than DEEP (or shallower, when not
    ``deep_wins``). A classifier of them can only learn the depth."""
    rng = np.random.default_rng(seed)
    depth, intr, inside = box_scene()
    v, u = np.nonzero(inside)
    i = rng.integers(0, len(u), n)
    centers = np.stack([u[i], v[i]], axis=1).astype(np.float64)
    crops = grasp_crops(depth, centers, rng.uniform(0, np.pi, n))
    z = rng.uniform(BOX_TOP + 0.005, BOX_TOP + 0.03, n).astype(np.float32)
    label = ((z > DEEP) == deep_wins).astype(np.uint8)
    return ArrayData(np.ascontiguousarray(crops, dtype=np.float32), z, label, name="depth-labelled")


@pytest.fixture(scope="module")
def cards(feature_card):
    """(kind, deep_wins) -> a baseline card fitted on depth-labelled crops, next to the feature card."""
    out = {}
    for kind in ("svm", "rf"):
        for deep in (True, False):
            b = fit_baseline(kind, feature_card, depth_labelled(deep), seed=1, **SMALL[kind])
            out[kind, deep] = save_baseline(b, feature_card.parent, f"{kind}-{'deep' if deep else 'shallow'}")
    return out


@pytest.mark.parametrize("kind", ["svm", "rf"])
@pytest.mark.slow
def test_the_classifier_decides_the_grasp(cards, kind):
    """Fitted to like deep (shallow) grasps, the policy plans deep (shallow) ones on the box, and q
    is the baseline's probability of the returned grasp's crop."""
    depth, intr, inside = box_scene()
    obs = Observation(depth, intr, None, inside)
    got = {}
    for deep in (True, False):
        pol = make_policy(kind, {"model": str(cards[kind, deep]), **FAST})
        assert pol.name == kind and pol.inference_dtype == "fp32"
        got[deep] = plan_ok(pol, obs)
        g = got[deep].grasp
        u, v = g.center_px
        assert inside[int(round(v)), int(round(u))]
        crop = grasp_crops(depth, np.array([g.center_px]), np.array([g.angle_rad]))
        assert got[deep].q == pytest.approx(
            float(pol.scorer.predict(crop, np.array([g.depth_m], np.float32))[0]), abs=1e-6
        )
        assert got[deep].info["n_scored"] == 60 + 3 * 20
    assert got[True].grasp.depth_m > DEEP > got[False].grasp.depth_m
    assert got[True].q > 0.5 and got[False].q > 0.5


@pytest.mark.train
def test_deterministic_under_reset(cards):
    depth, intr, inside = box_scene(tilt_deg=8.0)
    depth = depth.copy()
    depth[200:230, 250:330] = np.nan  # holes across the box's edge
    obs = Observation(depth, intr, None, None)
    pol = make_policy("rf", {"model": str(cards["rf", True]), **FAST})
    a, b, c = plan_ok(pol, obs, 3), plan_ok(pol, obs, 3), plan_ok(pol, obs, 4)
    assert a.grasp == b.grasp and a.q == b.q and a.grasp != c.grasp


@pytest.mark.train
def test_bad_cards_are_refused_by_name(cards, tmp_path):
    with pytest.raises(ModelError, match="a svm baseline card; the rf policy needs a rf one"):
        make_policy("rf", {"model": str(cards["svm", True])})
    with pytest.raises(ModelError, match=str(tmp_path / "none.json")):
        make_policy("svm", {"model": str(tmp_path / "none.json")})
    # a tampered parameter file: refused when the policy loads it, naming the file
    src = Path(cards["rf", True])
    for name in (src.name, src.with_suffix(".skops").name):
        (tmp_path / name).write_bytes((src.parent / name).read_bytes())
    (tmp_path / "features.json").write_bytes((src.parent / "features.json").read_bytes())
    (tmp_path / "features.safetensors").write_bytes((src.parent / "features.safetensors").read_bytes())
    blob = bytearray((tmp_path / src.with_suffix(".skops").name).read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    (tmp_path / src.with_suffix(".skops").name).write_bytes(bytes(blob))
    with pytest.raises(ModelError, match=r"rf-deep\.skops: sha256"):
        make_policy("rf", {"model": str(tmp_path / src.name)})
    with pytest.raises(ProtocolError, match="params.samples_per_round"):
        make_policy("svm", {"model": str(cards["svm", True]), "samples_per_round": 0})


def test_shipped_baselines_name_their_protocol(tmp_path, monkeypatch):
    monkeypatch.setattr(models, "MODELS_DIR", tmp_path / "models")
    for kind in ("svm", "rf"):
        with pytest.raises(ModelError) as e:
            make_policy(kind)
        msg = str(e.value)
        assert str(tmp_path / "models" / f"{kind}.json") in msg and f"benchbin run protocols/train-{kind}.yaml" in msg


def test_feature_dtype_follows_the_card_where_the_cpu_runs_it(monkeypatch):
    from pydantic import ValidationError

    from benchbin_policies.gqcnn import config as fb

    assert read_baseline_card(models.baseline("svm").resolve()).feature_model.dtype == "bf16"  # the shipped fit's
    import benchbin_policies.gqcnn.config as gq

    def cpu(bf16: bool) -> None:  # the check where the card's dtype is read and where a dtype is validated
        monkeypatch.setattr(fb, "_bf16_supported", lambda: bf16)
        monkeypatch.setattr(gq, "_bf16_supported", lambda: bf16)

    cpu(True)
    assert fb.SVMConfig.model_validate({}).dtype == "bf16"
    cpu(False)  # an AVX2-only CPU: fp32, not a failed trial
    assert fb.SVMConfig.model_validate({}).dtype == "fp32" and fb.RFConfig.model_validate({}).dtype == "fp32"
    with pytest.raises(ValidationError, match="native bf16"):
        fb.SVMConfig.model_validate({"dtype": "bf16"})
    pol = make_policy("rf", FAST)  # the shipped forest plans with fp32 features there
    depth, intr, inside = box_scene()
    plan_ok(pol, Observation(depth, intr, None, inside))


@pytest.mark.train
def test_an_fp32_fitted_card_stays_fp32(cards, monkeypatch):
    from benchbin_policies.gqcnn import config as fb

    monkeypatch.setattr(fb, "_bf16_supported", lambda: True)
    assert fb.SVMConfig.model_validate({"model": str(cards["svm", True])}).dtype == "fp32"


# -- the training protocol that fits one -----------------------------------------------------------
def _training_files(tmp_path: Path, baseline_kind: str, **train) -> Path:
    """The dataset protocol and the training protocol fitting ``baseline_kind`` on it; ``train``
    replaces keys of the train section (tests of the errors of bad ones: written unchecked)."""
    protocol_file(tmp_path / "data.yaml", NO_TRIALS, TINY_DEXNET20_DATASET)
    m = GQCNN(torch.Generator().manual_seed(0))
    m.set_normalization(0.68, 0.012, 0.68, 0.011)
    save_model(m, tmp_path / "models", "features")
    k = baseline_kind
    spec = {
        "kind": k,
        "model_name": k,
        "out_dir": "models",
        "init": "models/features.json",
        "dataset": {"path": "data/d20", "protocol": "data.yaml", "set": ["dataset.max_datapoints=400"]},
        "baseline": dict(SMALL[k]),
    }
    spec.update(train)
    return protocol_file(
        tmp_path / f"train-{k}.yaml", NO_TRIALS, name=f"train-{k}", seed=3, objects=None, train=spec, check=not train
    )


@pytest.mark.parametrize("kind", ["svm", "rf"])
@pytest.mark.train
def test_a_training_protocol_fits_the_baseline_and_writes_its_card(cli, tmp_path, kind):
    # the svm as a version-3 protocol reads it (tune: false), the forest with the sweep asked for
    path = _training_files(tmp_path, kind) if kind == "svm" else _training_files(tmp_path, kind, baseline=TUNED_RF)
    code, out, err = cli("validate", path)
    assert code == 0 and f"fits the {kind} baseline" in out, err
    code, out, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress", "--json")
    assert code == 0, err
    res = json.loads(out.strip().splitlines()[-1])
    card_path = Path(res["model_card"])
    assert card_path == tmp_path / "models" / f"{kind}.json"
    card = read_baseline_card(card_path)
    import zipfile

    with zipfile.ZipFile(card_path.with_suffix(".skops")) as z:  # stored deflated
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    assert card.kind == kind and card.config.seed == 3 and card.feature_model.card == "features.json"
    assert card.training.protocol.endswith(f"train-{kind}.yaml") and card.training.protocol_hash
    summary = json.loads((tmp_path / "run" / "train.json").read_text())
    assert summary["train_datapoints"] + summary["val_datapoints"] == 400
    assert res["val_accuracy"] == card.validation.accuracy == summary["validation"]["val_accuracy"]
    if kind == "svm":
        assert card.config.tune is False and card.training.tuning is None and summary["tuning"] is None
    else:  # the sweep's record in the card and train.json; the card's config holds the chosen values
        tuning = card.training.tuning
        assert card.config.tune is True and summary["tuning"] == tuning.model_dump(mode="json")
        assert len(tuning.candidates) == 4 and tuning.fit_rows + tuning.selection_rows == summary["train_datapoints"]
        assert {k: getattr(card.config, k) for k in tuning.chosen} == tuning.chosen
    # the card's figures are the loaded baseline's on the protocol's validation split
    from benchbin.dataset.reader import Dataset
    from benchbin.learn.baseline_predict import evaluate
    from benchbin.kinds.train_inputs import array_data, split_rows
    from benchbin.protocol import load_protocol

    proto = load_protocol(path)
    ds = Dataset.open(tmp_path / "data" / "d20")
    _, val = split_rows(ds, proto.train, proto.seed)
    scores = evaluate(load_baseline(card_path), array_data(ds, val, "val"))
    assert scores["accuracy"] == pytest.approx(card.validation.accuracy)
    # refitting into the same folder needs --resume, and gives the same baseline (deterministic)
    code, _, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress")
    assert code == 2 and "--resume" in err
    data = array_data(ds, val, "val")
    before = load_baseline(card_path).predict(data.crops, data.depth_m)
    code, _, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress", "--resume")
    assert code == 0, err
    assert np.array_equal(load_baseline(card_path).predict(data.crops, data.depth_m), before)


@pytest.mark.parametrize(
    "train, field",
    [
        ({"init": None}, "init must name the GQ-CNN card"),
        ({"config": {"epochs": 2}}, "config holds GQ-CNN training settings (epochs)"),
        ({"baseline": {"n_trees": 3}}, "train.baseline: unknown setting 'n_trees'"),
        ({"baseline": {"max_depth": 0}}, "train.baseline: max_depth"),
        ({"baseline": {"feature_dtype": "fp16"}}, "train.baseline.feature_dtype: must be fp32 or bf16 (got 'fp16')"),
    ],
)
def test_bad_baseline_protocols_name_the_field(cli, tmp_path, train, field):
    path = _training_files(tmp_path, "rf", **train)
    code, _, err = cli("validate", path)
    assert code == 2 and field in err and str(path) in err


def test_a_classification_protocols_baseline_settings_are_checked_too(cli, tmp_path):
    path = protocol_file(
        tmp_path / "t1.yaml",
        NO_TRIALS,
        name="t1",
        seed=3,
        objects=None,
        classification={
            "dataset": {"path": "data/none"},
            "baseline": {"n_trees": 3},
            "classifiers": [{"label": "RF", "kind": "rf", "model": "models/features.json"}],
        },
    )
    code, _, err = cli("validate", path)
    assert code == 2 and "classification.baseline: unknown setting 'n_trees'" in err and str(path) in err


def test_baseline_settings_without_a_kind_are_refused(cli, tmp_path):
    path = _training_files(tmp_path, "rf", kind=None)
    code, _, err = cli("validate", path)
    assert code == 2 and "kind is unset" in err


def test_a_gqcnn_training_protocol_has_no_baseline(tmp_path):
    """kind and baseline are None in a GQ-CNN training protocol's dump."""
    from benchbin.protocol import load_protocol

    proto = load_protocol(REPO_ROOT / "protocols" / "train-dexnet21-eps0.9.yaml")
    dumped = json.loads(proto.model_dump_json())["train"]
    assert dumped["kind"] is None and dumped["baseline"] is None
