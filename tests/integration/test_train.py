"""GQ-CNN training: learning, the schedule, augmentation, checkpoints and resume, frozen-conv fine-tuning."""

import json
import math

import numpy as np
import pytest
import torch

from benchbin.errors import InputError
from benchbin.learn.augment import AugmentConfig, augment_crops
from benchbin.learn.data import ArrayData
from benchbin.learn.synthetic_crops import bump_data
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.infer import Scorer
from benchbin.learn.train import TrainConfig, config_from_dict, data_statistics, fine_tune_config, train

torch.set_num_threads(2)


def fresh_model(seed=0):
    return GQCNN(torch.Generator().manual_seed(seed))


def cfg(**kw):
    base = {"batch_size": 32, "augment": None, "checkpoint_every_s": 1e9}
    return config_from_dict({**base, **kw})


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A GQ-CNN trained 3 epochs on 192 separable crops, with its result and step log."""
    train_data, val_data = bump_data(192, 0, "synthetic-train"), bump_data(128, 1, "synthetic-val")
    model = fresh_model()
    events = []
    folder = tmp_path_factory.mktemp("trained")
    result = train(model, train_data, val_data, cfg(epochs=3), folder, log=events.append)
    return model, result, events, train_data, val_data


@pytest.mark.train
def test_training_learns_a_separable_task(trained):
    model, result, _, _, val_data = trained
    assert [e.epoch for e in result.curve] == [1, 2, 3]
    assert result.final.val_accuracy >= 0.9
    assert result.final.val_loss < result.curve[0].train_loss
    p = Scorer(model).predict(val_data.crops, val_data.depth_m)
    assert np.mean((p >= 0.5) == (val_data.label == 1)) == pytest.approx(result.chosen.val_accuracy)


@pytest.mark.train
def test_validation_ap_is_scikit_learns(trained):
    from sklearn.metrics import average_precision_score

    model, result, _, _, val_data = trained
    p = Scorer(model).predict(val_data.crops, val_data.depth_m)
    assert result.chosen.val_ap == pytest.approx(average_precision_score(val_data.label, p), abs=1e-6)


@pytest.mark.train
def test_curve_is_written_as_json(trained):
    _, result, _, _, _ = trained
    written = json.loads((result.checkpoint_dir / "curve.json").read_text())
    assert [e["epoch"] for e in written] == [1, 2, 3]
    assert written[-1]["val_accuracy"] == result.final.val_accuracy
    assert set(written[0]) == {"epoch", "steps", "lr", "train_loss", "val_loss", "val_accuracy", "val_ap", "elapsed_s"}


@pytest.mark.train
def test_normalisation_comes_from_the_training_data(trained):
    model, result, _, train_data, _ = trained
    got = model.normalization()
    assert got["im_mean"] == pytest.approx(float(np.mean(train_data.crops, dtype=np.float64)), rel=1e-6)
    assert got["im_std"] == pytest.approx(float(np.std(train_data.crops, dtype=np.float64)), rel=1e-5)
    assert got["pose_mean"] == pytest.approx(float(np.mean(train_data.depth_m, dtype=np.float64)), rel=1e-6)
    assert got["pose_std"] == pytest.approx(float(np.std(train_data.depth_m, dtype=np.float64)), rel=1e-5)
    assert result.normalization == got


@pytest.mark.train
def test_learning_rate_is_a_staircase(trained):
    _, _, events, train_data, _ = trained
    steps = [e for e in events if e["event"] == "step"]
    assert len(steps) == 3 * (192 // 32)
    for e in steps:
        g = e["step"] - 1
        assert e["lr"] == pytest.approx(0.01 * 0.95 ** math.floor(g * 32 / (0.66 * 192)))
    assert sorted({round(e["lr"], 10) for e in steps}) == sorted(round(0.01 * 0.95**k, 10) for k in range(5))


def test_data_statistics_on_a_memmap(tmp_path):
    data = bump_data(50, 3)
    mm = np.lib.format.open_memmap(tmp_path / "crops.npy", mode="w+", dtype=np.float32, shape=data.crops.shape)
    mm[:] = data.crops
    stats = data_statistics(ArrayData(mm, data.depth_m, data.label), chunk=7)
    assert stats["im_std"] == pytest.approx(float(np.std(data.crops, dtype=np.float64)), rel=1e-6)


# -- resume ---------------------------------------------------------------------------------------
class Interrupt(Exception):
    pass


@pytest.mark.train
def test_resume_equals_uninterrupted_training_bit_for_bit(tmp_path):
    train_data, val_data = bump_data(32, 5), bump_data(16, 6)
    config = cfg(epochs=2, batch_size=16, augment={})  # with augmentation: its random stream must resume too
    straight = fresh_model(3)
    r1 = train(straight, train_data, val_data, config, tmp_path / "straight")

    def die_at_step_3(event):  # mid epoch 2 (2 steps per epoch)
        if event["event"] == "step" and event["step"] == 3:
            raise Interrupt

    interrupted = fresh_model(3)
    every_step = config.model_copy(update={"checkpoint_every_s": 0.0})
    with pytest.raises(Interrupt):
        train(interrupted, train_data, val_data, every_step, tmp_path / "resumed", log=die_at_step_3)
    resumed_model = interrupted
    with torch.no_grad():  # scramble it: everything must come from the checkpoint
        for p in resumed_model.parameters():
            p.mul_(0.5)
    events = []
    r2 = train(resumed_model, train_data, val_data, config, tmp_path / "resumed", resume=True, log=events.append)
    assert events[0] == {"event": "resume", "step": 3, "epoch": 2}
    assert sum(e["event"] == "step" for e in events) == 1
    for (name, a), b in zip(straight.state_dict().items(), resumed_model.state_dict().values()):
        assert torch.equal(a, b), name
    strip = lambda curve: [{**vars(e), "elapsed_s": 0} for e in curve]  # noqa: E731
    assert strip(r1.curve) == strip(r2.curve)
    assert r2.steps == r1.steps == 4


@pytest.mark.train
def test_resume_refusals(tmp_path):
    train_data, val_data = bump_data(32, 7), bump_data(16, 8)
    model = fresh_model()
    small = {"batch_size": 16}
    with pytest.raises(InputError, match=r"no checkpoint to resume from"):
        train(model, train_data, val_data, cfg(epochs=1, **small), tmp_path / "empty", resume=True)
    train(model, train_data, val_data, cfg(epochs=1, **small), tmp_path / "run")
    with pytest.raises(InputError, match=r"already holds a checkpoint; pass resume=True"):
        train(model, train_data, val_data, cfg(epochs=1, **small), tmp_path / "run")
    with pytest.raises(
        InputError,
        match=r"checkpoint\.json: the training config differs from the checkpoint's "
        r"\(lr: 0\.01 in the checkpoint, 0\.02 now\)",
    ):
        train(model, train_data, val_data, cfg(epochs=2, lr=0.02, **small), tmp_path / "run", resume=True)
    with pytest.raises(InputError, match=r"other-train: not the train data the checkpoint was trained on"):
        train(model, bump_data(32, 9, "other-train"), val_data, cfg(epochs=2, **small), tmp_path / "run", resume=True)
    # more epochs is a legitimate continuation
    r = train(model, train_data, val_data, cfg(epochs=2, **small), tmp_path / "run", resume=True)
    assert [e.epoch for e in r.curve] == [1, 2]


# -- frozen-conv fine-tuning ------------------------------------------------------------------------
@pytest.mark.train
def test_frozen_conv_fine_tuning_trains_only_the_head(trained, tmp_path):
    base, _, _, _, _ = trained
    model = GQCNN()
    model.load_state_dict(base.state_dict())
    before = {k: v.clone() for k, v in model.state_dict().items()}
    new_train, new_val = bump_data(128, 11), bump_data(64, 12)
    # two cached copies, augmented by the (label- and distribution-preserving) symmetries only
    symmetries = {"gamma_shape": None, "gp_prob": 0.0}
    config = fine_tune_config(
        epochs=2, batch_size=32, feature_copies=2, feature_cache="disk", augment=symmetries, checkpoint_every_s=1e9
    )
    events = []
    result = train(model, new_train, new_val, config, tmp_path, log=events.append)
    after = model.state_dict()
    for layer in ("conv1_1", "conv1_2", "conv2_1", "conv2_2"):
        for part in ("weight", "bias"):
            assert torch.equal(after[f"{layer}.{part}"], before[f"{layer}.{part}"]), layer
    for name in ("fc3.weight", "pc1.weight", "fc4.weight_im", "fc4.weight_pose", "fc5.weight"):
        assert not torch.equal(after[name], before[name]), name
    # the base model's normalisation is kept (its conv filters were learnt with it)
    for key in ("im_mean", "im_std", "pose_mean", "pose_std"):
        assert torch.equal(after[key], before[key])
    assert all(p.requires_grad for p in model.parameters())
    cached = [e for e in events if e["event"] == "features_cached"]
    assert [(e["copies"], e["samples"]) for e in cached] == [(2, 128), (1, 64)]
    assert not list(tmp_path.glob("conv_features*"))  # the memmap cache is removed
    steps = [e for e in events if e["event"] == "step"]
    assert {round(e["lr"], 8) for e in steps if e["epoch"] == 2} == {0.0095}  # x0.95 per epoch
    assert result.final.val_accuracy >= 0.9


def test_frozen_conv_without_augmentation_needs_one_copy(tmp_path):
    with pytest.raises(InputError, match="feature_copies: 3 identical copies without augmentation"):
        train(
            fresh_model(),
            bump_data(64, 1),
            bump_data(32, 2),
            fine_tune_config(augment=None, feature_copies=3, batch_size=32),
            tmp_path,
        )


def test_bf16_channels_last_training_runs(tmp_path, needs_native_bf16):
    model = fresh_model()
    r = train(
        model, bump_data(64, 1), bump_data(32, 2), cfg(epochs=1, bf16=True, channels_last=True, augment={}), tmp_path
    )
    assert math.isfinite(r.final.train_loss) and math.isfinite(r.final.val_loss)
    assert model.fc3.weight.dtype == torch.float32 and model.conv1_2.weight.is_contiguous()


@pytest.mark.slow
@pytest.mark.train
def test_compiled_training_follows_eager_training(tmp_path):
    """compile: true (the bench's fastest full training) trains the same model as eager: same data
    order and initial weights give the same step losses to float rounding, and it learns."""
    results = {}
    for comp in (False, True):
        model = fresh_model(3)
        events = []
        results[comp] = (
            train(
                model,
                bump_data(128, 1),
                bump_data(64, 2),
                cfg(epochs=1, compile=comp),
                tmp_path / str(comp),
                log=events.append,
            ),
            [e["loss"] for e in events if e["event"] == "step"],
        )
    (eager, eager_steps), (comp, comp_steps) = results[False], results[True]
    assert len(eager_steps) == len(comp_steps) == 4
    np.testing.assert_allclose(comp_steps, eager_steps, rtol=2e-3)
    assert comp.final.val_accuracy > 0.9 and comp.final.val_loss == pytest.approx(eager.final.val_loss, rel=0.02)


@pytest.mark.train
def test_keep_best_ends_with_the_best_epochs_weights_and_resumes(tmp_path):
    """keep_best: val_loss: the model ends with the weights of the epoch of lowest validation loss
    (its validation loss is that epoch's), also when the run is killed after that epoch and
    resumed (the default since protocol version 4 is val_ap). The validation labels are
    the training task's inverted, so learning makes validation worse and the first epoch is best."""
    assert TrainConfig().keep_best == "val_ap"
    data, v = bump_data(128, 1), bump_data(64, 2)
    val = ArrayData(v.crops, v.depth_m, (1 - v.label).astype(np.uint8), name="inverted")
    conf = cfg(epochs=4, keep_best="val_loss", checkpoint_every_s=0)
    model = fresh_model(5)
    r = train(model, data, val, conf, tmp_path / "a")
    losses = [e.val_loss for e in r.curve]
    assert r.best_epoch == 1 + int(np.argmin(losses)) < 4 and r.chosen.val_loss == min(losses)
    p = Scorer(model, dtype="fp32").predict(val.crops, val.depth_m).astype(np.float64)
    loss = -np.mean(np.log(np.where(val.label == 1, p, 1 - p).clip(1e-12)))
    assert loss == pytest.approx(min(losses), rel=1e-3) and loss < 0.9 * losses[-1]
    # killed after the best epoch, then resumed: the same ending
    model2 = fresh_model(5)
    train(model2, data, val, cfg(epochs=2, keep_best="val_loss", checkpoint_every_s=0), tmp_path / "b")
    r2 = train(model2, data, val, conf, tmp_path / "b", resume=True)
    assert r2.best_epoch == r.best_epoch
    for a, b in zip(model.state_dict().values(), model2.state_dict().values()):
        assert torch.equal(a, b)
    # the best weights file is part of the checkpoint: without it, resuming is refused
    (tmp_path / "b" / "best.safetensors").unlink()
    with pytest.raises(InputError, match="best.safetensors is missing"):
        train(
            fresh_model(5),
            data,
            val,
            cfg(epochs=5, keep_best="val_loss", checkpoint_every_s=0),
            tmp_path / "b",
            resume=True,
        )


# -- configuration and data -------------------------------------------------------------------------
def test_config_errors_name_the_field():
    with pytest.raises(InputError, match=r"my.yaml: learning_rate: Extra inputs are not permitted"):
        config_from_dict({"learning_rate": 0.1}, source="my.yaml")
    with pytest.raises(InputError, match=r"train config: augment\.gp_prob: .*less than or equal to 1.*\(got 2\)"):
        config_from_dict({"augment": {"gp_prob": 2}})
    c = TrainConfig()
    assert (c.lr, c.momentum, c.weight_decay, c.batch_size, c.decay_rate, c.decay_epochs) == (
        0.01,
        0.9,
        5e-4,
        64,
        0.95,
        0.66,
    )
    f = fine_tune_config()
    assert f.frozen_conv and f.epochs == 10 and f.decay_epochs == 1.0


def test_array_data_validation():
    d = bump_data(4, 0)
    with pytest.raises(InputError, match=r"ds: crops: must be float32 metres \(got float64\)"):
        ArrayData(d.crops.astype(np.float64), d.depth_m, d.label, name="ds")
    with pytest.raises(InputError, match=r"ds: label: must be 0 or 1 \(got 2 at index 1\)"):
        ArrayData(d.crops, d.depth_m, np.array([0, 2, 1, 0], np.uint8), name="ds")
    with pytest.raises(InputError, match=r"ds: depth_m: must be a float array of shape \(4,\)"):
        ArrayData(d.crops, d.depth_m[:3], d.label, name="ds")
    with pytest.raises(InputError, match=r"fewer than one batch"):
        train(fresh_model(), d, d, cfg(), "/nonexistent-never-created")


# -- augmentation ---------------------------------------------------------------------------------
NO_NOISE = {"gamma_shape": None, "gp_prob": 0.0}


def test_symmetries_are_exact_and_label_preserving():
    crops = np.random.default_rng(0).random((6, 32, 32)).astype(np.float32)
    rng = np.random.default_rng(1)
    rot = augment_crops(crops, AugmentConfig(**NO_NOISE, rotate180_prob=1, flip_lr_prob=0, flip_ud_prob=0), rng)
    np.testing.assert_array_equal(rot, np.rot90(crops, 2, axes=(1, 2)))
    lr = augment_crops(crops, AugmentConfig(**NO_NOISE, rotate180_prob=0, flip_lr_prob=1, flip_ud_prob=0), rng)
    np.testing.assert_array_equal(lr, crops[:, :, ::-1])
    ud = augment_crops(crops, AugmentConfig(**NO_NOISE, rotate180_prob=0, flip_lr_prob=0, flip_ud_prob=1), rng)
    np.testing.assert_array_equal(ud, crops[:, ::-1, :])
    # the grasp axis (the middle rows 15-16, centred at 15.5) maps onto itself under every symmetry
    axis = np.zeros((1, 32, 32), np.float32)
    axis[0, 15:17, 4:28] = 1.0
    for out in (np.rot90(axis, 2, axes=(1, 2)), axis[:, :, ::-1], axis[:, ::-1, :]):
        assert np.array_equal(out, axis)


def test_gamma_and_gp_noise():
    crops = np.full((4000, 32, 32), 0.7, np.float32)
    crops[:, :4] = 0.0  # holes stay holes under GP noise
    no_sym = {"rotate180_prob": 0, "flip_lr_prob": 0, "flip_ud_prob": 0}
    g = augment_crops(crops, AugmentConfig(gp_prob=0.0, **no_sym), np.random.default_rng(2))
    factor = g[:, 20, 20] / 0.7
    assert np.allclose(g[:, 4:], g[:, 20:21, 20:21])  # one factor per crop
    assert factor.mean() == pytest.approx(1.0, abs=0.003) and factor.std() == pytest.approx(0.0316, rel=0.05)
    gp = augment_crops(crops, AugmentConfig(gamma_shape=None, **no_sym), np.random.default_rng(3))
    noise = gp[:, 4:] - 0.7
    changed = np.abs(noise).max(axis=(1, 2)) > 0
    assert changed.mean() == pytest.approx(0.5, abs=0.03)
    assert np.all(gp[:, :4] == 0)
    assert 0.002 < noise[changed].std() < 0.006
    # smooth: neighbouring pixels are strongly correlated
    a, b = noise[changed][:, :, :-1].ravel(), noise[changed][:, :, 1:].ravel()
    assert np.corrcoef(a, b)[0, 1] > 0.9
    again = augment_crops(crops, AugmentConfig(gamma_shape=None, **no_sym), np.random.default_rng(3))
    assert np.array_equal(gp, again)


def test_bf16_training_without_cpu_support_is_an_error(monkeypatch, tmp_path):
    monkeypatch.setattr(torch.backends.mkldnn, "is_available", lambda: False)
    d = bump_data(32, 0)
    with pytest.raises(InputError, match="no native bf16 support"):
        train(GQCNN(initialize=False), d, d, cfg(bf16=True), tmp_path)
    assert not list(tmp_path.iterdir())  # refused before anything was written
