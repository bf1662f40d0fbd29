"""The int8 GQ-CNN (benchbin.learn.int8), its calibration file, and dtype auto's rule."""

import json

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from benchbin.errors import InputError, ModelError
from benchbin.learn.card import load_model, save_model
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.infer import Scorer
from benchbin.learn.int8 import POINTS, QUANTIZED, WEIGHT_LEVELS, Int8GQCNN, activation_maxima
from benchbin.learn.synthetic_crops import bump_data


@pytest.fixture(scope="module")
def model():
    m = GQCNN(torch.Generator().manual_seed(3))
    m.set_normalization(0.69, 0.01, 0.68, 0.01)
    return m


@pytest.fixture(scope="module")
def data():
    d = bump_data(96, seed=5, centre=(13.0, 17.0))
    return torch.from_numpy(d.crops).unsqueeze(1), torch.from_numpy(d.depth_m)


def _fake_quant(t, hi):
    s = hi / 255
    return (t.clamp(0, hi) / s).round() * s


def _weights(w):
    s = w.abs().amax(dim=tuple(range(1, w.dim())), keepdim=True) / WEIGHT_LEVELS
    return (w / s).round() * s


def _reference(m, mx, x, z):
    """The arithmetic int8.py documents, in fp32: 8-bit inputs at the calibrated maxima, 7-bit
    per-channel weights, fp32 everywhere else."""
    h = F.relu(m.conv1_1((x - m.im_mean) / m.im_std))
    h = F.relu(F.conv2d(_fake_quant(h, mx["conv1_1"]), _weights(m.conv1_2.weight), m.conv1_2.bias, padding=2))
    h = F.max_pool2d(m.lrn1(h), 2, 2)
    h = F.relu(F.conv2d(_fake_quant(h, mx["pool1"]), _weights(m.conv2_1.weight), m.conv2_1.bias, padding=1))
    h = F.relu(F.conv2d(_fake_quant(h, mx["conv2_1"]), _weights(m.conv2_2.weight), m.conv2_2.bias, padding=1))
    flat = _fake_quant(GQCNN.flatten_conv(m.lrn2(h)), mx["lrn2"])
    a = F.relu(F.linear(flat, _weights(m.fc3.weight), m.fc3.bias))
    b = F.relu(m.pc1((z.reshape(-1, 1) - m.pose_mean) / m.pose_std))
    return m.fc5(m.fc4(a, b))


def test_the_int8_kernels_compute_the_documented_arithmetic(model, data):
    x, z = data
    mx = activation_maxima(model, x, z)
    assert set(mx) == set(POINTS) and all(v > 0 for v in mx.values())
    with torch.inference_mode():
        got = Int8GQCNN(model, mx)(x, z)
        want = _reference(model, mx, x, z)
        full = model(x, z)
    # the integer kernels against the same arithmetic in fp32: equal up to fp32 summation order,
    # which now and then puts a value on the other side of a rounding step (one level, 1/255)
    diff = (got - want).abs()
    assert (diff < 1e-3).float().mean() > 0.95 and diff.max() < 0.02, diff.max()
    # and close to the fp32 network, further away than the rounding of the summation alone
    p8, p32 = torch.softmax(got, 1)[:, 1], torch.softmax(full, 1)[:, 1]
    assert 0 < (p8 - p32).abs().max() < 0.1


def test_weights_are_7_bit_and_the_maxima_are_the_calibration_crops_largest_values(model, data):
    x, z = data
    q = Int8GQCNN(model, activation_maxima(model, x, z))
    for layer in (q.conv1_2, q.conv2_1, q.conv2_2, q.fc3):
        assert layer.weight.dtype == torch.int8 and int(layer.weight.abs().max()) == WEIGHT_LEVELS
    # the quantized layers' fp32 weights are not kept: the fp32 part is the rest of the network
    fp32 = {n.split(".")[0] for n, _ in q.float_model.named_parameters()}
    assert fp32.isdisjoint(QUANTIZED) and fp32 and "fc4" in fp32
    assert all(getattr(model, n) is not None for n in QUANTIZED)  # the model given is left whole
    with torch.inference_mode():
        first = F.relu(model.conv1_1((x - model.im_mean) / model.im_std))
    assert activation_maxima(model, x, z)["conv1_1"] == pytest.approx(float(first.max()))
    assert activation_maxima(model, x[:40], z[:40], batch=16) == activation_maxima(model, x[:40], z[:40], batch=40)


def test_out_of_range_activations_are_clamped_not_wrapped(model, data):
    x, z = data
    mx = activation_maxima(model, x[:8], z[:8])
    q = Int8GQCNN(model, mx)
    big = torch.tensor([[0.0, mx["conv1_1"] * 3]])
    assert q._quantize(big, "conv1_1").tolist() == [[0, 255]]


def test_the_scorer_refuses_int8_without_maxima_or_off_the_cpu(model):
    with pytest.raises(InputError, match="int8_maxima"):
        Scorer(model, dtype="int8")
    with pytest.raises(InputError, match="maxima must be finite"):
        Scorer(model, dtype="int8", int8_maxima=dict.fromkeys(POINTS, 0.0))
    with pytest.raises(InputError, match="no maximum for"):
        Scorer(model, dtype="int8", int8_maxima={"conv1_1": 1.0})
    with pytest.raises(InputError, match="int8 runs eager"):
        Scorer(model, dtype="int8", int8_maxima=dict.fromkeys(POINTS, 1.0), compile=True)


# -- the calibration file --------------------------------------------------------------------------
@pytest.fixture
def card(tmp_path, model):
    return save_model(model, tmp_path / "m", name="m")


def _dataset(path, rendered_with_noise: bool):
    from benchbin.dataset.store import DatasetWriter

    meta = {"protocol_hash": "h", "protocol_resolved": True, "seed": 1, "git": None}
    meta["protocol"] = {"name": "t", "noise": {"enabled": rendered_with_noise}}
    w = DatasetWriter.create(path, "dexnet2", meta, shard_size=64)
    d = bump_data(200, seed=2, centre=(14.0, 16.0))
    for j in range(10):
        rows = slice(20 * j, 20 * (j + 1))
        w.add_job(
            f"job{j}",
            {"crops": d.crops[rows], "depth_m": d.depth_m[rows], "robust_epsilon": d.label[rows] * 0.01,
             "label": d.label[rows]},
            {"object": [f"o{j % 3}"] * 20, "image_id": np.arange(20) // 4 + 10 * j, "pose_id": np.zeros(20, int),
             "friction": np.full(20, 0.5)},
        )  # fmt: skip
    w.close()
    return path


def test_quantize_writes_a_calibration_that_int8_and_auto_read(cli, card, tmp_path):
    from benchbin.learn.int8_calibration import calibration_path, read_calibration

    ds = _dataset(tmp_path / "ds", rendered_with_noise=False)
    code, out, err = cli("quantize", card, "--dataset", ds, "--rows", "60", "--val-rows", "50", "--json")
    assert code == 0, err
    written = json.loads(out)
    cal = read_calibration(card)
    assert written["calibration"] == str(calibration_path(card)) and cal.maxima == written["maxima"]
    assert cal.source.depth_noise is True and cal.source.rows == 60 and cal.accuracy.rows == 40
    assert cal.meets_bounds == (abs(cal.accuracy.ap_delta) <= cal.ap_bound)
    # the same dataset, rows and seed: the same maxima
    code, out2, err = cli("quantize", card, "--dataset", ds, "--rows", "60", "--val-rows", "50", "--json")
    assert json.loads(out2)["maxima"] == written["maxima"]
    # a retrained model (other weights) does not take the old calibration
    other = GQCNN(torch.Generator().manual_seed(4))
    save_model(other, tmp_path / "m", name="m")
    with pytest.raises(ModelError, match=r"m\.int8\.json: weights_sha256 .* other weights"):
        read_calibration(card)


def test_a_missing_or_broken_calibration_names_the_file_and_the_command(card):
    from benchbin.learn.int8_calibration import calibration_path, read_calibration

    with pytest.raises(ModelError, match=r"m\.int8\.json: no int8 calibration .*benchbin quantize"):
        read_calibration(card)
    calibration_path(card).write_text("{not json")
    with pytest.raises(ModelError, match="not a readable int8 calibration"):
        read_calibration(card)
    calibration_path(card).write_text(json.dumps({"format": "benchbin-int8-calibration", "format_version": 2}))
    with pytest.raises(ModelError, match="format_version"):
        read_calibration(card)


def test_quantize_refuses_what_is_not_a_dataset(cli, card, tmp_path):
    code, out, err = cli("quantize", card, "--dataset", tmp_path)
    assert code == 2 and f"{tmp_path}: not a dataset" in err


# -- dtype auto -------------------------------------------------------------------------------------
def test_auto_picks_bf16_compiled_then_int8_then_fp32(monkeypatch, card, tmp_path):
    import benchbin.learn.auto_dtype as auto
    from benchbin.kinds.quantize import quantize_from_dataset
    from benchbin.learn.int8_calibration import write_calibration

    monkeypatch.setattr(auto, "cxx_compiler", lambda: "g++")
    monkeypatch.setattr(auto, "native_bf16", lambda: True)
    assert (auto.auto_dtype(card).dtype, auto.auto_dtype(card).compile) == ("bf16", True)
    monkeypatch.setattr(auto, "native_bf16", lambda: False)
    choice = auto.auto_dtype(card)
    assert (choice.dtype, choice.compile) == ("fp32", False) and "no int8 calibration (m.int8.json)" in choice.reason
    cal = quantize_from_dataset(card, _dataset(tmp_path / "ds", False), rows=40, val_rows=40)
    write_calibration(card, cal.model_copy(update={"meets_bounds": True}))
    assert (auto.auto_dtype(card).dtype, auto.auto_dtype(card).compile) == ("int8", False)
    write_calibration(card, cal.model_copy(update={"meets_bounds": False}))
    choice = auto.auto_dtype(card)
    assert choice.dtype == "fp32" and "misses its AP bound" in choice.reason
    monkeypatch.setattr(auto, "cxx_compiler", lambda: None)
    monkeypatch.setattr(auto, "native_bf16", lambda: True)
    choice = auto.auto_dtype(card)
    assert (choice.dtype, choice.compile) == ("bf16", False) and "no C++ compiler" in choice.reason


def test_a_policy_with_dtype_int8_and_no_calibration_is_refused_at_validation(card):
    from pydantic import ValidationError

    from benchbin_policies.gqcnn.config import GQCNNConfig

    with pytest.raises(ValidationError, match=r"m\.int8\.json: no int8 calibration"):
        GQCNNConfig.model_validate({"model": str(card), "dtype": "int8"})
    explicit = GQCNNConfig.model_validate({"model": str(card), "dtype": "fp32"})
    assert explicit.inference() == {"dtype": "fp32", "compile": False, "device": "cpu", "reason": "as given"}


def test_the_shipped_models_carry_calibrations_that_meet_their_bound():
    from benchbin.learn.int8_calibration import read_calibration
    from benchbin_policies.gqcnn.models import dexnet20, dexnet21

    for card in (dexnet20(), *(dexnet21(e) for e in (0.1, 0.5, 0.9))):
        cal = read_calibration(card.resolve())  # made for these weights
        assert cal.meets_bounds and abs(cal.accuracy.ap_delta) <= 0.005, card


def test_int8_planning_on_the_shipped_model_agrees_with_fp32(data):
    """On the shipped dexnet-2.1 and crops it was not calibrated on: int8's probabilities stay within
    a few hundredths of fp32's."""
    from benchbin.learn.int8_calibration import read_calibration
    from benchbin_policies.gqcnn.models import dexnet21

    card = dexnet21(0.9).resolve()
    m = load_model(card)
    x, z = data
    p32 = Scorer(m, dtype="fp32").predict(x.squeeze(1).numpy(), z.numpy())
    p8 = Scorer(m, dtype="int8", int8_maxima=read_calibration(card).maxima).predict(x.squeeze(1).numpy(), z.numpy())
    assert np.abs(p8 - p32).max() < 0.1


def test_auto_picking_int8_with_compile_asked_says_so(monkeypatch, card, tmp_path):
    from pydantic import ValidationError

    import benchbin.learn.auto_dtype as auto
    from benchbin.kinds.quantize import quantize_from_dataset
    from benchbin.learn.int8_calibration import write_calibration
    from benchbin_policies.gqcnn.config import GQCNNConfig

    monkeypatch.setattr(auto, "native_bf16", lambda: False)
    cal = quantize_from_dataset(card, _dataset(tmp_path / "ds", False), rows=40, val_rows=40)
    write_calibration(card, cal.model_copy(update={"meets_bounds": True}))
    assert GQCNNConfig.model_validate({"model": str(card)}).inference()["dtype"] == "int8"
    with pytest.raises(ValidationError, match=r"dtype int8 \(auto: no native bf16.*\) runs eager: set compile false"):
        GQCNNConfig.model_validate({"model": str(card), "compile": True})
