"""The GQ-CNN network, its TF-convention LRN, fast inference, and the model card / weights format."""

import json
import math

import numpy as np
import pytest
import torch

from benchbin.errors import InputError, ModelError
from benchbin.learn.card import load_model, read_card, save_model
from benchbin.learn.gqcnn import GQCNN, parameter_shapes
from benchbin.learn.infer import Scorer, bf16_prob_delta
from benchbin.learn.lrn import TfLocalResponseNorm

torch.set_num_threads(2)


def make_model(seed=0, norm=(0.69, 0.012, 0.68, 0.011)):
    m = GQCNN(torch.Generator().manual_seed(seed))
    m.set_normalization(*norm)
    return m


def crops_and_depths(n, seed=0):
    rng = np.random.default_rng(seed)
    table = 0.7 + rng.normal(0, 0.01, n)
    yy, xx = np.mgrid[:32, :32]
    blob = np.exp(-((yy - 15.5) ** 2 + (xx - 15.5) ** 2) / (2 * 4.0**2))
    h = rng.uniform(0, 0.04, n)
    crops = (table[:, None, None] - h[:, None, None] * blob + rng.normal(0, 0.001, (n, 32, 32))).astype(np.float32)
    return crops, (table - rng.uniform(0, 0.03, n)).astype(np.float32)


@pytest.fixture(scope="module")
def model():
    return make_model()


# -- the network ------------------------------------------------------------------------------------
def test_parameter_count_and_layer_shapes(model):
    assert sum(p.numel() for p in model.parameters()) == 18_025_826
    shapes = {k: tuple(p.shape) for k, p in model.named_parameters()}
    assert shapes == parameter_shapes()
    assert shapes["conv1_1.weight"] == (64, 1, 7, 7)
    assert shapes["conv1_2.weight"] == (64, 64, 5, 5)
    assert shapes["conv2_1.weight"] == shapes["conv2_2.weight"] == (64, 64, 3, 3)
    assert shapes["fc3.weight"] == (1024, 16 * 16 * 64)  # no second pool
    assert shapes["pc1.weight"] == (16, 1)
    assert shapes["fc4.weight_im"] == (1024, 1024) and shapes["fc4.weight_pose"] == (1024, 16)
    assert shapes["fc5.weight"] == (2, 1024)


def test_activation_shapes(model):
    x = torch.full((3, 1, 32, 32), 0.7)
    z = torch.full((3,), 0.69)
    with torch.no_grad():
        assert model.conv_features(x).shape == (3, 64, 16, 16)
        assert model.features(x, z).shape == (3, 1024)
        assert model(x, z).shape == (3, 2)
        assert torch.equal(model.head(model.conv_features(x), z), model(x, z))
        flat = model.flatten_conv(model.conv_features(x))
        assert torch.equal(model.head(flat, z), model(x, z))
    with pytest.raises(InputError, match=r"\(n, 1, 32, 32\).*\(3, 32, 32\)"):
        model(torch.zeros(3, 32, 32), z)


def test_init_is_truncated_normal_with_he_std_and_seeded(model):
    torch.manual_seed(5)
    expected_next = torch.rand(3)
    torch.manual_seed(5)
    a = GQCNN(torch.Generator().manual_seed(1))
    assert torch.equal(torch.rand(3), expected_next)  # the global RNG is not touched
    b = GQCNN()  # default: seed 0
    assert all(torch.equal(p, q) for p, q in zip(b.parameters(), make_model(0).parameters()))
    assert not torch.equal(a.fc3.weight, b.fc3.weight)
    w = a.fc3.weight
    std = math.sqrt(2 / 16384)
    assert w.abs().max() <= 2 * std
    # a normal truncated at 2 sigma has std 0.8796 sigma
    assert abs(w.std().item() / std - 0.8796) < 0.01
    w = a.conv1_2.weight
    assert w.abs().max() <= 2 * math.sqrt(2 / (5 * 5 * 64))
    # fc4's two matrices share fc3 + pc1 as fan-in; biases are initialised too
    assert a.fc4.weight_pose.abs().max() <= 2 * math.sqrt(2 / 1040) < a.pc1.weight.abs().max()
    assert a.fc3.bias.abs().max() > 0


def tf_lrn_reference(x, depth_radius=2, alpha=2e-5, beta=0.75, bias=1.0):
    """TensorFlow's documented formula, literally."""
    x = x.astype(np.float64)
    out = np.empty_like(x)
    c = x.shape[1]
    for d in range(c):
        lo, hi = max(0, d - depth_radius), min(c, d + depth_radius + 1)
        sqr_sum = np.sum(x[:, lo:hi] ** 2, axis=1)
        out[:, d] = x[:, d] / (bias + alpha * sqr_sum) ** beta
    return out


def test_lrn_matches_tensorflows_formula():
    rng = np.random.default_rng(0)
    # values large enough that alpha * sum of squares is of order 1 (else LRN is nearly the identity)
    x = rng.normal(0, 150, size=(2, 64, 5, 6)).astype(np.float32)
    ref = tf_lrn_reference(x)
    lrn = TfLocalResponseNorm(64)
    got = lrn(torch.from_numpy(x)).numpy()
    assert np.abs(ref / x - 1).max() > 0.3  # the test input is really normalised
    np.testing.assert_allclose(got, ref, rtol=2e-6, atol=1e-4)
    got_cl = lrn(torch.from_numpy(x).contiguous(memory_format=torch.channels_last)).numpy()
    np.testing.assert_allclose(got_cl, ref, rtol=2e-6, atol=1e-4)
    # the autograd path computes the same values, and its gradient is right
    xg = torch.from_numpy(x).requires_grad_()
    np.testing.assert_allclose(lrn(xg).detach().numpy(), ref, rtol=2e-6, atol=1e-4)
    small = TfLocalResponseNorm(8, alpha=0.05).double()
    assert torch.autograd.gradcheck(small, torch.randn(2, 8, 2, 3, dtype=torch.float64, requires_grad=True) * 3)
    # torch's own LRN divides alpha by the window size: it matches only with alpha * 5
    torch_lrn = torch.nn.LocalResponseNorm(5, alpha=2e-5 * 5, beta=0.75, k=1.0)
    np.testing.assert_allclose(torch_lrn(torch.from_numpy(x)).numpy(), ref, rtol=1e-5, atol=1e-3)


def test_normalisation_is_applied_inside_forward():
    m = make_model(norm=(0.7, 0.02, 0.65, 0.01))
    ident = GQCNN()
    ident.load_state_dict(
        {
            **m.state_dict(),
            "im_mean": torch.tensor([0.0]),
            "im_std": torch.tensor([1.0]),
            "pose_mean": torch.tensor([0.0]),
            "pose_std": torch.tensor([1.0]),
        }
    )
    crops, z = crops_and_depths(4)
    x = torch.from_numpy(crops).unsqueeze(1)
    zt = torch.from_numpy(z)
    with torch.no_grad():
        raw = m(x, zt)
        pre = ident((x - 0.7) / 0.02, (zt - 0.65) / 0.01)
        torch.testing.assert_close(raw, pre, rtol=1e-4, atol=1e-4)
        assert not torch.allclose(raw, ident(x, zt), atol=1e-2)
    assert m.normalization() == pytest.approx({"im_mean": 0.7, "im_std": 0.02, "pose_mean": 0.65, "pose_std": 0.01})
    with pytest.raises(InputError, match="im_std"):
        m.set_normalization(0.7, 0.0, 0.65, 0.01)


def test_normalisation_buffers_stay_fp32_when_the_model_is_cast():
    m = make_model(norm=(0.6931, 0.0123, 0.6789, 0.0111)).to(torch.bfloat16)
    assert m.fc3.weight.dtype == torch.bfloat16
    assert m.im_mean.dtype == torch.float32
    assert m.im_mean.item() == torch.tensor(0.6931).item()  # not rounded through bf16
    m.half().float()
    assert m.pose_std.item() == torch.tensor(0.0111).item()


# -- inference --------------------------------------------------------------------------------------
def test_predict_equals_the_models_softmax(model):
    crops, z = crops_and_depths(100)  # 64 + a padded remainder of 36 -> 64
    with torch.no_grad():
        ref = torch.softmax(model(torch.from_numpy(crops).unsqueeze(1), torch.from_numpy(z)), 1)[:, 1].numpy()
    scorer = Scorer(model, micro_batch=64)
    p = scorer.predict(crops, z)
    assert p.shape == (100,) and p.dtype == np.float32
    np.testing.assert_allclose(p, ref, atol=1e-5)
    assert ref.std() > 1e-3  # the crops are scored differently: the comparison means something
    # a row's score does not depend on its batch (padding, micro-batches)
    np.testing.assert_allclose(scorer.predict(crops[70:71], z[70:71]), p[70:71], atol=1e-5)
    np.testing.assert_allclose(Scorer(model, channels_last=True, micro_batch=16).predict(crops, z), p, atol=1e-5)
    assert scorer.predict(crops[:0], z[:0]).shape == (0,)
    with torch.no_grad():
        f = model.features(torch.from_numpy(crops[:5]).unsqueeze(1), torch.from_numpy(z[:5])).numpy()
    np.testing.assert_allclose(scorer.features(crops[:5], z[:5]), f, atol=1e-5)


def test_bf16_is_close_to_fp32_and_leaves_the_model_alone(model, needs_native_bf16):
    crops, z = crops_and_depths(80, seed=3)
    delta = bf16_prob_delta(model, crops, z)
    assert 0 < delta < 0.02
    s = Scorer(model, dtype="bf16", channels_last=True)
    assert s.model.fc3.weight.dtype == torch.bfloat16
    assert model.fc3.weight.dtype == torch.float32 and model.fc3.weight.requires_grad
    assert s.predict(crops, z).dtype == np.float32


def test_scorer_rejects_bad_input(model):
    s = Scorer(model)
    with pytest.raises(InputError, match=r"crops must have shape \(n, 32, 32\) \(got \(2, 31, 32\)\)"):
        s.predict(np.zeros((2, 31, 32), np.float32), np.zeros(2, np.float32))
    with pytest.raises(InputError, match=r"depth_m must have shape \(2,\)"):
        s.predict(np.zeros((2, 32, 32), np.float32), np.zeros(3, np.float32))
    with pytest.raises(InputError, match="dtype must be one of"):
        Scorer(model, dtype="fp8")


# -- model card and weights -------------------------------------------------------------------------
def test_card_round_trip(tmp_path, model):
    card_path = save_model(
        model,
        tmp_path,
        "gq-test",
        protocol="train-gqcnn",
        protocol_hash="abc123",
        dataset_manifest_hash="d" * 64,
        val_accuracy=0.9,
        val_ap=0.8,
    )
    assert card_path == tmp_path / "gq-test.json" and (tmp_path / "gq-test.safetensors").is_file()
    card = read_card(card_path)
    assert card.architecture.name == "gqcnn-2.0" and card.architecture.parameters == 18_025_826
    assert {k: tuple(v) for k, v in card.architecture.layers.items()} == parameter_shapes()
    assert card.weights.dtype == "bf16" and len(card.weights.sha256) == 64
    assert card.training.protocol == "train-gqcnn" and card.training.protocol_hash == "abc123"
    assert card.validation.accuracy == 0.9 and card.validation.ap == 0.8
    assert card.benchbin_version and card.created.endswith("Z")
    loaded = load_model(card_path)
    assert loaded.fc3.weight.dtype == torch.float32
    for (name, p), q in zip(model.named_parameters(), loaded.parameters()):
        assert torch.equal(p.detach().to(torch.bfloat16).float(), q), name
    assert loaded.normalization() == model.normalization()
    # the file is ~2 bytes per parameter: bf16
    assert abs((tmp_path / "gq-test.safetensors").stat().st_size - 2 * 18_025_826) < 10_000


def test_card_fp16_round_trip(tmp_path, model):
    card_path = save_model(model, tmp_path, "gq16", weights_dtype="fp16")
    loaded = load_model(card_path)
    assert torch.equal(loaded.fc5.weight, model.fc5.weight.detach().half().float())


def test_load_never_unpickles(tmp_path, model, monkeypatch):
    card_path = save_model(model, tmp_path, "nopickle")

    def forbidden(*a, **k):
        raise AssertionError("torch.load called")

    monkeypatch.setattr(torch, "load", forbidden)
    import pickle

    monkeypatch.setattr(pickle, "load", forbidden)
    monkeypatch.setattr(pickle, "loads", forbidden)
    load_model(card_path)


@pytest.fixture
def saved(tmp_path, model):
    return save_model(model, tmp_path, "gq", protocol="train-gqcnn")


def _edit_card(path, fn):
    raw = json.loads(path.read_text())
    fn(raw)
    path.write_text(json.dumps(raw))


def test_missing_weights_file_names_it_and_the_protocol(saved):
    (saved.parent / "gq.safetensors").unlink()
    with pytest.raises(
        ModelError,
        match=r"gq\.json: weights file .*gq\.safetensors not found \(next to the card, or "
        r"from an installed companion wheel of benchbin's weights\); rebuild it with "
        r"the training protocol 'train-gqcnn'",
    ):
        load_model(saved)


def test_missing_card(tmp_path):
    with pytest.raises(ModelError, match=r"nothing\.json: model card not found"):
        load_model(tmp_path / "nothing.json")


def test_checksum_mismatch(saved):
    w = saved.parent / "gq.safetensors"
    data = bytearray(w.read_bytes())
    data[-1] ^= 0xFF
    w.write_bytes(bytes(data))
    with pytest.raises(ModelError, match=r"gq\.safetensors: sha256 [0-9a-f]{64} does not match the card .*gq\.json"):
        load_model(saved)


def test_wrong_format_version(saved):
    _edit_card(saved, lambda c: c.update(format_version=99))
    with pytest.raises(
        ModelError,
        match=r"gq\.json: format_version: this benchbin reads version 1 \(got 99\); "
        r"rebuild it with the training protocol 'train-gqcnn'",
    ):
        load_model(saved)


def test_weights_shape_mismatch(saved):
    from safetensors.torch import load_file, save_file

    from benchbin.learn.card import sha256_file

    w = saved.parent / "gq.safetensors"
    tensors = load_file(str(w))
    tensors["fc5.weight"] = torch.zeros(3, 1024, dtype=torch.bfloat16)
    tensors["fc5.bias"] = torch.zeros(3, dtype=torch.bfloat16)
    save_file(tensors, str(w))
    _edit_card(saved, lambda c: c["weights"].update(sha256=sha256_file(w)))
    with pytest.raises(
        ModelError,
        match=r"gq\.safetensors: tensor fc5\.weight has shape \[3, 1024\], "
        r"gqcnn-2\.0 needs \[2, 1024\]",
    ):
        load_model(saved)


def test_card_layer_shape_mismatch(saved):
    _edit_card(saved, lambda c: c["architecture"]["layers"].update({"fc3.weight": [1024, 4096]}))
    with pytest.raises(
        ModelError,
        match=r"gq\.json: architecture\.layers: tensor fc3\.weight has shape "
        r"\[1024, 4096\], gqcnn-2\.0 needs \[1024, 16384\]",
    ):
        load_model(saved)


def test_card_bad_field(saved):
    _edit_card(saved, lambda c: c["normalization"].update(im_std=-1.0))
    with pytest.raises(ModelError, match=r"gq\.json: normalization\.im_std: .*greater than 0.*\(got -1\.0\)"):
        load_model(saved)
    _edit_card(saved, lambda c: (c["normalization"].update(im_std=0.01), c.update(surprise=1)))
    with pytest.raises(ModelError, match=r"gq\.json: surprise: Extra inputs are not permitted"):
        read_card(saved)


def test_bf16_without_cpu_support_is_an_error_not_a_fallback(model, monkeypatch):
    monkeypatch.setattr(torch.backends.mkldnn, "is_available", lambda: False)
    with pytest.raises(InputError, match="bf16 was requested, but this CPU has no native bf16 support"):
        Scorer(model, dtype="bf16")


@pytest.mark.slow
@pytest.mark.train
def test_compiled_scorer_matches_eager_for_every_batch_size_with_one_shape(model, monkeypatch):
    """torch.compile (tens of seconds: slow) gives the eager probabilities, and every micro-batch
    reaches the compiled model padded to the same shape (no recompilation)."""
    rng = np.random.default_rng(3)
    crops = (0.7 + 0.01 * rng.standard_normal((11, 32, 32))).astype(np.float32)
    z = rng.uniform(0.6, 0.75, 11).astype(np.float32)
    eager = Scorer(model, micro_batch=8)
    comp = Scorer(model, micro_batch=8, compile=True)
    shapes = []
    inner = comp._forward
    monkeypatch.setattr(comp, "_forward", lambda x, d: (shapes.append(tuple(x.shape)), inner(x, d))[1])
    for n in (3, 8, 11):
        assert np.allclose(comp.predict(crops[:n], z[:n]), eager.predict(crops[:n], z[:n]), atol=1e-4)
    assert set(shapes) == {(8, 1, 32, 32)}


@pytest.mark.slow
def test_compiled_lrn_equals_tf_formula():
    """Under torch.compile the LRN takes d^-3/4 as rsqrt(d) sqrt(rsqrt(d)): the same values as TF's
    formula (and the eager pow) to float rounding."""
    import torch

    from benchbin.learn.lrn import TfLocalResponseNorm

    lrn = TfLocalResponseNorm(8)
    x = torch.randn(3, 8, 5, 5, generator=torch.Generator().manual_seed(0)) * 30
    sq = x * x
    sums = torch.stack([sq[:, max(0, c - 2) : c + 3].sum(1) for c in range(8)], 1)
    expected = x / (1.0 + 2e-5 * sums) ** 0.75
    with torch.no_grad():
        compiled = torch.compile(lrn)(x)
        eager = lrn(x)
    assert torch.allclose(compiled, expected, rtol=1e-5, atol=1e-6)
    assert torch.allclose(eager, expected, rtol=1e-5, atol=1e-6)


def test_saving_the_same_weights_twice_writes_the_same_bytes(tmp_path):
    """The weights file's sha256 is in the card: identical weights must give identical files (with
    two metadata entries, safetensors' hash-map order made their headers differ now and then)."""
    import torch

    from benchbin.learn.card import save_model
    from benchbin.learn.gqcnn import GQCNN

    model = GQCNN(torch.Generator().manual_seed(1))
    blobs = set()
    for i in range(20):
        save_model(model, tmp_path / str(i), name="m")
        blobs.add((tmp_path / str(i) / "m.safetensors").read_bytes())
    assert len(blobs) == 1
