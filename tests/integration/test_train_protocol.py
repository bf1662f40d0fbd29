"""Training protocols: the dataset is built when missing, the model card names what made it."""

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from benchbin.learn.card import load_model, read_card
from builders import NO_TRIALS, TINY_DEXNET20_DATASET, protocol_file


def _training_files(tmp_path: Path) -> Path:
    protocol_file(tmp_path / "data.yaml", NO_TRIALS, TINY_DEXNET20_DATASET)
    return protocol_file(
        tmp_path / "train.yaml",
        NO_TRIALS,
        name="train-tiny",
        seed=3,
        objects=None,
        train={
            "model_name": "tiny",
            "out_dir": "models",
            "dataset": {"path": "data/d20", "protocol": "data.yaml", "set": ["dataset.max_datapoints=400"]},
            "config": {"epochs": 1, "batch_size": 32, "augment": None, "checkpoint_every_s": 0},
        },
    )


@pytest.mark.train
def test_train_protocol_builds_its_dataset_and_writes_a_card(cli, tmp_path):
    path = _training_files(tmp_path)
    code, out, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress", "--json")
    assert code == 0, err
    res = json.loads(out.strip().splitlines()[-1])
    card_path = Path(res["model_card"])
    assert card_path == tmp_path / "models" / "tiny.json"
    card = read_card(card_path)
    manifest = tmp_path / "data" / "d20" / "manifest.json"
    assert card.training.dataset_manifest_hash == hashlib.sha256(manifest.read_bytes()).hexdigest()
    assert card.training.protocol.endswith("train.yaml") and card.training.protocol_hash
    assert 0 <= card.validation.accuracy <= 1 and res["val_accuracy"] == card.validation.accuracy
    load_model(card_path)  # weights match the card
    summary = json.loads((tmp_path / "run" / "train.json").read_text())
    assert summary["train_datapoints"] + summary["val_datapoints"] == 400
    # a second run into the same folder is refused unless resumed
    code, _, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress")
    assert code == 2 and "--resume" in err


def test_fine_tuning_needs_its_base_model(cli, tmp_path):
    path = _training_files(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["train"]["init"] = "models/base.json"
    path.write_text(yaml.safe_dump(data))
    code, _, err = cli("validate", path)
    assert code == 2 and "train.init" in err and "models/base.json" in err


@pytest.mark.train
def test_keep_best_writes_the_best_epochs_figures_into_the_card(cli, tmp_path):
    path = _training_files(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["train"]["config"].update({"epochs": 3, "keep_best": "val_loss"})
    path.write_text(yaml.safe_dump(data))
    code, out, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress")
    assert code == 0, err
    summary = json.loads((tmp_path / "run" / "train.json").read_text())
    curve, best = summary["curve"], summary["best_epoch"]
    assert best == 1 + min(range(3), key=lambda i: curve[i]["val_loss"])
    card = read_card(tmp_path / "models" / "tiny.json")
    assert card.validation.accuracy == curve[best - 1]["val_accuracy"]
    assert f"epoch {best} of 3 (keep_best)" in out


@pytest.mark.train
def test_an_incomplete_dataset_is_finished_before_training(cli, tmp_path):
    """A training protocol killed while it built its dataset leaves a manifest and some shards:
    the next run resumes the build (the same datapoints as an uninterrupted one) before it trains."""
    path = _training_files(tmp_path)
    data = yaml.safe_load((tmp_path / "data.yaml").read_text())
    data["dataset"]["shard_size"] = 100
    (tmp_path / "data.yaml").write_text(yaml.safe_dump(data))
    code, _, err = cli(
        "run",
        tmp_path / "data.yaml",
        "--out",
        tmp_path / "whole",
        "--workers",
        1,
        "--no-progress",
        "--set",
        "dataset.max_datapoints=400",
    )
    assert code == 0, err
    # the same build "killed" after its first shard: later shards gone, the manifest not complete
    killed = tmp_path / "data" / "d20"
    shutil.copytree(tmp_path / "whole", killed)
    shards = sorted((killed / "shards").iterdir())
    assert len(shards) >= 2
    for s in shards[1:]:
        shutil.rmtree(s)
    manifest = json.loads((killed / "manifest.json").read_text())
    manifest["complete"] = False
    (killed / "manifest.json").write_text(json.dumps(manifest))

    code, out, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress")
    assert code == 0, err
    summary = json.loads((tmp_path / "run" / "train.json").read_text())
    assert summary["train_datapoints"] + summary["val_datapoints"] == 400
    from benchbin.dataset.reader import Dataset

    finished, whole = Dataset.open(killed), Dataset.open(tmp_path / "whole")
    assert finished.complete and len(sorted((killed / "shards").iterdir())) == len(shards)
    rows = np.arange(400)
    assert np.array_equal(finished.arrays(rows)["crops"], whole.arrays(rows)["crops"])


def test_an_incomplete_dataset_without_its_protocol_is_refused(cli, tmp_path):
    path = _training_files(tmp_path)
    killed = tmp_path / "data" / "d20"
    killed.mkdir(parents=True)
    (killed / "manifest.json").write_text(
        json.dumps({"format": 1, "kind": "dexnet-2.0", "meta": {}, "counts": {}, "complete": False})
    )
    data = yaml.safe_load(path.read_text())
    del data["train"]["dataset"]["protocol"]
    path.write_text(yaml.safe_dump(data))
    code, _, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress")
    assert code == 2 and "incomplete dataset" in err and "--resume" in err and "d20" in err
    assert not (tmp_path / "run" / "train.json").exists()


def test_the_dataset_protocol_it_builds_is_checked_before_any_job(cli, tmp_path):
    """A dataset protocol built on a training protocol's behalf gets `benchbin run`'s checks: an
    unknown rollout policy is an error naming the dataset protocol's field, with nothing generated."""
    path = _training_files(tmp_path)
    protocol_file(
        tmp_path / "data.yaml",
        NO_TRIALS,
        name="d21",
        seed=4,
        backend={"name": "pybullet", "execution": "quasi_static"},
        dataset={"kind": "dexnet-2.1", "rollouts": 2, "rollout_policy": "no-such-policy"},
    )
    data = yaml.safe_load(path.read_text())
    data["train"]["dataset"]["set"] = []
    path.write_text(yaml.safe_dump(data))
    code, _, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress")
    assert code == 2 and "data.yaml" in err and "dataset.rollout_policy.name" in err and "no-such-policy" in err
    assert not (tmp_path / "data" / "d20").exists()


@pytest.mark.train
def test_a_split_too_large_for_memory_trains_from_disk_to_the_same_model(cli, tmp_path, monkeypatch):
    """Above STREAM_ABOVE_BYTES a split's crops are packed into a memmap file in the run folder
    (removed after training); the model is the same bit for bit."""
    import benchbin.kinds.train_inputs as train_inputs
    from benchbin.dataset.reader import Dataset

    path = _training_files(tmp_path)
    code, _, err = cli("run", path, "--out", tmp_path / "memory", "--workers", 1, "--no-progress")
    assert code == 0, err
    in_memory = (tmp_path / "models" / "tiny.safetensors").read_bytes()
    packed = []
    real_pack = Dataset.pack
    monkeypatch.setattr(
        Dataset, "pack", lambda self, rows, to, **kw: packed.append(to) or real_pack(self, rows, to, **kw)
    )
    monkeypatch.setattr(train_inputs, "STREAM_ABOVE_BYTES", 0)
    code, _, err = cli("run", path, "--out", tmp_path / "disk", "--workers", 1, "--no-progress")
    assert code == 0, err
    assert [p.name for p in packed] == ["crops-train.npy", "crops-val.npy"]
    assert not list((tmp_path / "disk").glob("crops-*.npy"))
    assert (tmp_path / "models" / "tiny.safetensors").read_bytes() == in_memory


def test_pack_writes_the_rows_crops_chunk_by_chunk(tmp_path):
    from benchbin.dataset.reader import Dataset
    from benchbin.dataset.generate import generate_dataset
    from benchbin.protocol import load_protocol

    protocol_file(tmp_path / "data.yaml", NO_TRIALS, TINY_DEXNET20_DATASET)
    p = load_protocol(tmp_path / "data.yaml", ["dataset.max_datapoints=60"])
    ds = Dataset.open(generate_dataset(p, str(tmp_path / "data.yaml"), tmp_path / "d", progress=False))
    rows = np.array([5, 1, 40, 2, 2])
    mm = ds.pack(rows, tmp_path / "p" / "c.npy", chunk=2)
    assert isinstance(mm, np.memmap) and np.array_equal(mm, ds.arrays(rows, ("crops",))["crops"])
