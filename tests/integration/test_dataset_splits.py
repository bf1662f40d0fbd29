"""Dataset splits and batches: groups (images, objects) kept apart under a seed, image ids shared by
jobs refused, batches that cover the rows once in a seeded order and gather in chunks."""

import numpy as np
import pytest

from benchbin.dataset.reader import Dataset
from benchbin.dataset.store import DatasetWriter
from benchbin.errors import DatasetError
from dataset_jobs import META, expected, job, write_all


@pytest.mark.parametrize("by, key", [("image", "image_id"), ("object", "object")])
def test_split_keeps_groups_apart_and_is_seeded(tmp_path, by, key):
    write_all(tmp_path / "ds")
    ds = Dataset.open(tmp_path / "ds")
    train, val = ds.split(by, 0.25, seed=3)
    assert len(train) and len(val)
    assert np.array_equal(np.sort(np.concatenate([train, val])), np.arange(len(ds)))
    groups = ds.index[key].to_numpy()
    assert not set(groups[train]) & set(groups[val])
    n_groups = len(set(groups))
    assert len(set(groups[val])) == max(1, round(0.25 * n_groups))
    again = ds.split(by, 0.25, seed=3)
    assert np.array_equal(again[1], val)
    assert any(not np.array_equal(ds.split(by, 0.25, seed=s)[1], val) for s in range(4, 10))


def test_split_refuses_image_ids_shared_by_jobs(tmp_path):
    w = DatasetWriter.create(tmp_path / "ds", "dexnet21", META)
    for j in range(2):
        a, c = job(j, 2)
        c["image_id"] = np.array([5, 6])  # a generator bug: ids restart in every job
        w.add_job(f"r{j}", a, c)
    w.close()
    ds = Dataset.open(tmp_path / "ds")
    with pytest.raises(DatasetError, match="image_id 5 appears in jobs 'r0' and 'r1'"):
        ds.split("image")
    assert [len(x) for x in ds.split("object")] == [2, 2]
    with pytest.raises(DatasetError, match="val_fraction"):
        ds.split("object", 1.0)
    with pytest.raises(DatasetError, match="split by 'pose'"):
        ds.split("pose")


def test_batches_cover_rows_once_in_a_seeded_order(tmp_path):
    write_all(tmp_path / "ds")
    ds = Dataset.open(tmp_path / "ds")
    crops, _, labels = expected()
    rows = np.arange(3, 37)
    first = list(ds.batches(rows, 5, shuffle=True, seed=1))
    b = first[0]
    assert b["crops"].shape == (5, 1, 32, 32) and str(b["crops"].dtype) == "torch.float32"
    assert b["depth_m"].shape == (5, 1) and str(b["label"].dtype) == "torch.int64"
    assert b["robust_epsilon"].shape == (5,)
    assert [len(x["label"]) for x in first] == [5] * 6 + [4]
    got = np.concatenate([x["crops"][:, 0].numpy() for x in first])
    # crops are unique per datapoint: map each back to its row
    flat = crops.reshape(len(crops), -1)
    found = [int(np.flatnonzero((flat == g.ravel()).all(axis=1))[0]) for g in got]
    assert sorted(found) == list(rows) and found != list(rows)
    np.testing.assert_array_equal(np.concatenate([x["label"].numpy() for x in first]), labels[found])
    again = np.concatenate([x["crops"].numpy() for x in ds.batches(rows, 5, shuffle=True, seed=1)])
    np.testing.assert_array_equal(again[:, 0], got)
    seq = list(ds.batches(rows, 5, shuffle=False, drop_last=True))
    assert len(seq) == 6
    np.testing.assert_array_equal(np.concatenate([x["crops"][:, 0].numpy() for x in seq]), crops[3:33])


def test_batches_gather_in_chunks(tmp_path, monkeypatch):
    """Many gather chunks (chunk smaller than the rows) give the same batches as one."""
    from benchbin.dataset import reader

    write_all(tmp_path / "ds")
    ds = Dataset.open(tmp_path / "ds")
    rows = np.arange(len(ds))
    one = [x["crops"].numpy() for x in ds.batches(rows, 4, seed=2)]
    monkeypatch.setattr(reader, "GATHER_ROWS", 8)
    many = [x["crops"].numpy() for x in ds.batches(rows, 4, seed=2)]
    assert len(one) == len(many) == 10
    for a, b in zip(one, many):
        np.testing.assert_array_equal(a, b)
