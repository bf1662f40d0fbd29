"""Training as gqcnn's configs do it (protocol version 4): the sensor noise added once, fine-tuning
on the four symmetries of each crop, fc5's bias zero, the best epoch kept; and the CEM's endpoint
features at the open jaws."""

import numpy as np
import pytest
import torch

from benchbin.errors import InputError
from benchbin.learn.augment import AugmentConfig, symmetry, without_noise
from benchbin.learn.data import ArrayData
from benchbin.learn.synthetic_crops import bump_data as _bump_data
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.train import config_from_dict, fine_tune_config, train
from benchbin.learn.train_loop import effective_augment
from benchbin.planning.candidates import candidate_features, feature_grasps

torch.set_num_threads(2)


def bump_data(n, seed, name="synthetic", noisy=False):
    """Separable crops with an off-centre bump, so that the flips change the crop."""
    return _bump_data(n, seed, name, centre=(12.0, 18.0), noisy=noisy)


def test_the_depth_noise_is_added_only_to_clean_images():
    clean, noisy = bump_data(8, 0), bump_data(8, 0, noisy=True)
    plain = config_from_dict({})
    assert plain.depth_noise == "if_clean"
    assert effective_augment(plain, clean) == AugmentConfig()
    assert effective_augment(plain, noisy) == without_noise(AugmentConfig())
    assert effective_augment(config_from_dict({"depth_noise": "always"}), noisy) == AugmentConfig()
    assert effective_augment(config_from_dict({"depth_noise": "never"}), clean) == without_noise(AugmentConfig())
    assert effective_augment(config_from_dict({"augment": None}), clean) is None
    off = without_noise(AugmentConfig())
    assert off.gamma_shape is None and off.gp_prob == 0 and off.flip_lr_prob == 0.5
    with pytest.raises(InputError, match="noisy: must be true or false"):
        ArrayData(clean.crops, clean.depth_m, clean.label, noisy="yes")


def test_training_on_noisy_images_adds_no_noise(tmp_path):
    """The same noisy data trained with if_clean and with never gives the same weights; always differs."""
    data, val = bump_data(64, 1, noisy=True), bump_data(32, 2, noisy=True)
    weights = {}
    for mode in ("if_clean", "never", "always"):
        model = GQCNN(torch.Generator().manual_seed(0))
        config = config_from_dict({"epochs": 1, "batch_size": 32, "checkpoint_every_s": 1e9, "depth_noise": mode})
        train(model, data, val, config, tmp_path / mode)
        weights[mode] = model.fc5.weight.detach().clone()
    assert torch.equal(weights["if_clean"], weights["never"])
    assert not torch.equal(weights["if_clean"], weights["always"])


def test_fc5_bias_starts_at_zero_as_gqcnn():
    zero = GQCNN(torch.Generator().manual_seed(3))
    drawn = GQCNN(torch.Generator().manual_seed(3), fc5_bias="truncated_normal")
    assert torch.count_nonzero(zero.fc5.bias) == 0 and torch.count_nonzero(drawn.fc5.bias) == 2
    for (name, a), (_, b) in zip(zero.state_dict().items(), drawn.state_dict().items()):
        if name != "fc5.bias":
            assert torch.equal(a, b), name  # every other draw is the same
    with pytest.raises(InputError, match="fc5_bias must be"):
        GQCNN(fc5_bias="ones")


def test_symmetries_are_the_three_flips():
    crops = np.arange(2 * 32 * 32, dtype=np.float32).reshape(2, 32, 32)
    assert np.array_equal(symmetry(crops, 0), crops)
    assert np.array_equal(symmetry(crops, 1), crops[:, :, ::-1])
    assert np.array_equal(symmetry(crops, 2), crops[:, ::-1, :])
    assert np.array_equal(symmetry(crops, 3), np.rot90(crops, 2, axes=(1, 2)))
    with pytest.raises(InputError, match="symmetry: k must be 0-3"):
        symmetry(crops, 4)


@pytest.mark.train
def test_fine_tuning_on_symmetries_caches_four_copies_and_draws_one_per_row(tmp_path):
    base = GQCNN(torch.Generator().manual_seed(0))
    config = fine_tune_config(epochs=2, batch_size=32, checkpoint_every_s=1e9)
    assert config.feature_copies == "symmetries" and config.keep_best == "val_ap"
    data, val = bump_data(96, 5, noisy=True), bump_data(32, 6, noisy=True)
    results = []
    for run in ("a", "b"):
        model = GQCNN()
        model.load_state_dict(base.state_dict())
        events = []
        result = train(model, data, val, config, tmp_path / run, log=events.append)
        results.append((model.state_dict(), result))
    cached = [e for e in events if e["event"] == "features_cached"]
    assert [(e["copies"], e["samples"]) for e in cached] == [(4, 96), (1, 32)]
    (wa, ra), (wb, rb) = results
    assert all(torch.equal(wa[k], wb[k]) for k in wa)  # deterministic under the seed
    assert ra.best_epoch in (1, 2) and [e.epoch for e in ra.curve] == [1, 2]


@pytest.mark.train
def test_the_cached_copies_are_the_symmetric_crops_features(tmp_path):
    from benchbin.learn.train_loop import TrainingRun

    model = GQCNN(torch.Generator().manual_seed(0))
    data = bump_data(8, 7, noisy=True)
    config = fine_tune_config(epochs=1, batch_size=4, bf16=False)
    run = TrainingRun(model, data, data, config, tmp_path, lambda e: None)
    cache = run._fill_cache(data, run.copies, run.augment, "train", run.symmetries)
    with torch.inference_mode():
        for k in range(4):
            crops = torch.from_numpy(symmetry(data.crops, k)).unsqueeze(1)
            want = model.flatten_conv(model.conv_features(crops)).to(torch.bfloat16)
            assert torch.equal(cache.read(k, np.arange(8)), want), k
    rows = cache.read_rows(np.array([3, 0, 2]), np.array([1, 5, 5]))
    assert torch.equal(rows[0], cache.read(3, np.array([1]))[0]) and torch.equal(
        rows[2], cache.read(2, np.array([5]))[0]
    )
    cache.close()


class _Pairs:
    """Two candidates' contacts, as the antipodal sampler returns them."""

    def __init__(self):
        self.p1 = np.array([[100.0, 100.0], [200.0, 150.0]])
        self.p2 = np.array([[120.0, 100.0], [200.0, 180.0]])
        self.center = 0.5 * (self.p1 + self.p2)
        d = self.p2 - self.p1
        self.angle = np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi)

    def take(self, idx):
        return self


def test_cem_endpoints_lie_the_gripper_width_apart():
    depth = np.full((240, 320), 0.6)
    contacts = candidate_features(_Pairs(), depth, (0.01, 0.01), np.random.default_rng(0), "contacts")
    jaws = candidate_features(_Pairs(), depth, (0.01, 0.01), np.random.default_rng(0), "gripper_width", 0.05, 500.0)
    assert np.allclose(np.hypot(*(contacts[:, 2:4] - contacts[:, 0:2]).T), [20, 30])
    assert np.allclose(np.hypot(*(jaws[:, 2:4] - jaws[:, 0:2]).T), 500.0 * 0.05 / 0.61)
    for a, b in zip(feature_grasps(contacts), feature_grasps(jaws)):
        assert np.allclose(a, b)  # the same grasps: centre, angle and depth
    with pytest.raises(InputError, match="gripper_width needs width_m and fx"):
        candidate_features(_Pairs(), depth, (0.01, 0.01), np.random.default_rng(0), "gripper_width")


def test_the_config_hash_leaves_out_fields_at_their_old_meaning():
    """A checkpoint written before ``device`` (or ``keep_best``) existed still resumes: at cpu (unset)
    they stay out of the hash; set otherwise, they change it."""
    from benchbin.learn.train_config import config_hash

    plain = config_from_dict({"keep_best": None})
    assert config_hash(plain) == config_hash(config_from_dict({"keep_best": None, "device": "cpu"}))
    assert config_hash(config_from_dict({"keep_best": None, "device": "cuda"})) != config_hash(plain)
    assert config_hash(config_from_dict({})) != config_hash(plain)  # keep_best val_ap, the default now
