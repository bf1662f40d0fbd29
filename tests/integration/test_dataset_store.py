"""Dataset storage: sharded writer (atomic commits, resume, full disk), reader, splits, batches, CLI."""

import errno
import json
import os
import stat

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from benchbin.dataset import store
from benchbin.dataset.reader import Dataset
from benchbin.dataset.store import DatasetWriter
from benchbin.errors import DatasetError

META = {"protocol_hash": "h-aaa", "protocol_resolved": True, "seed": 7, "protocol": {"name": "t"}, "git": "abc123"}
SAME = {"name": "t"}  # the resolved protocol META was made with
SIZES = [3, 0, 5, 4, 1, 6, 0, 2, 7, 3, 4, 2]  # datapoints per job; zero-size jobs included


def job(j: int, n: int):
    """Job ``j`` with ``n`` datapoints; every value is a function of (j, i), so runs can be compared."""
    i = np.arange(n)
    uid = j * 100 + i
    v, u = np.indices((32, 32))
    crops = 0.7 - 0.03 * ((np.abs(u - 15.5) < 4 + j % 5) & (np.abs(v - 15.5) < 10))[None] + 1e-4 * uid[:, None, None]
    arrays = {
        "crops": crops,
        "depth_m": 0.65 + 1e-3 * i,
        "robust_epsilon": (uid % 7) / 1000.0,
        "label": (uid % 3 == 0).astype(np.uint8),
    }
    columns = {
        "object": [f"obj{j % 4}"] * n,
        "image_id": j * 10 + i // 2,
        "pose_id": np.full(n, j % 2),
        "friction": np.full(n, 0.5 + 0.01 * j),
    }
    return arrays, columns


def write_all(path, sizes=SIZES, shard_size=8, max_datapoints=None, start=0, writer=None):
    w = writer or DatasetWriter.create(path, "dexnet2", META, shard_size=shard_size, max_datapoints=max_datapoints)
    for j, n in enumerate(sizes):
        if f"job{j}" in w.done_jobs() or j < start:
            continue
        if w.full:
            break
        w.add_job(f"job{j}", *job(j, n))
    w.close()
    return w


def expected(sizes=SIZES):
    parts = [job(j, n) for j, n in enumerate(sizes)]
    crops = np.concatenate([a["crops"] for a, _ in parts]).astype(np.float32)
    cols = pd.DataFrame({k: np.concatenate([np.asarray(c[k]) for _, c in parts]) for k in parts[0][1]})
    cols["job"] = np.concatenate([[f"job{j}"] * n for j, n in enumerate(sizes)])
    labels = np.concatenate([a["label"] for a, _ in parts])
    return crops, cols, labels


def assert_same_dataset(a: Dataset, b: Dataset):
    pd.testing.assert_frame_equal(a.index, b.index)
    rows = np.arange(len(a))
    for k, v in a.arrays(rows).items():
        np.testing.assert_array_equal(v, b.arrays(rows)[k])
    assert a.counts == b.counts
    assert [s.jobs for s in a.shards] == [s.jobs for s in b.shards]


# -- writing and reading back ----------------------------------------------------------------------
def test_round_trip_shards_at_job_boundaries(tmp_path):
    write_all(tmp_path / "ds")
    ds = Dataset.open(tmp_path / "ds")
    crops, cols, labels = expected()
    assert len(ds) == sum(SIZES) == len(ds.index)
    assert ds.kind == "dexnet2" and ds.complete and ds.manifest["meta"] == META
    np.testing.assert_array_equal(ds.index["row"], np.arange(len(ds)))
    for k in ("object", "image_id", "pose_id", "friction", "job"):
        np.testing.assert_array_equal(ds.index[k].to_numpy(), cols[k].to_numpy())
    assert ds.index["image_id"].dtype == np.int64 and ds.index["friction"].dtype == np.float64
    np.testing.assert_array_equal(ds.arrays(np.arange(len(ds)))["crops"], crops)
    assert ds.positive_rate == pytest.approx(labels.mean())
    assert ds.manifest["counts"] == {
        "datapoints": 37,
        "positives": int(labels.sum()),
        "positive_rate": pytest.approx(labels.mean()),
        "shards": 4,
        "jobs": 12,
    }
    # a shard is cut once >= 8 datapoints wait, never inside a job; empty jobs are recorded too
    assert [s.jobs for s in ds.shards] == [
        [("job0", 3), ("job1", 0), ("job2", 5)],
        [("job3", 4), ("job4", 1), ("job5", 6)],
        [("job6", 0), ("job7", 2), ("job8", 7)],
        [("job9", 3), ("job10", 4), ("job11", 2)],
    ]
    # every array is a memory-mappable .npy
    m = np.load(ds.shards[1].path / "crops.npy", mmap_mode="r")
    assert isinstance(m, np.memmap) and m.shape == (11, 32, 32) and m.dtype == np.float32


def test_gather_any_order_with_repeats_and_view(tmp_path):
    write_all(tmp_path / "ds")
    ds = Dataset.open(tmp_path / "ds")
    crops, _, labels = expected()
    rows = np.array([36, 0, 5, 5, 17, 2, 30, 11])
    got = ds.arrays(rows)
    np.testing.assert_array_equal(got["crops"], crops[rows])
    np.testing.assert_array_equal(got["label"], labels[rows])
    v = ds.view(rows)
    assert len(v) == 8 and v.crops.shape == (8, 32, 32) and v.depth_m.shape == (8,) and v.label.dtype == np.uint8
    np.testing.assert_array_equal(v.rows, rows)
    with pytest.raises(DatasetError, match="row 37 out of range"):
        ds.arrays([1, 37])
    assert ds.arrays(np.array([], dtype=np.int64))["crops"].shape == (0, 32, 32)


def test_empty_jobs_only_and_done_jobs_survive_resume(tmp_path):
    w = DatasetWriter.create(tmp_path / "ds", "dexnet21", META)
    w.add_job("a", *job(0, 0))
    w.add_job("b", *job(1, 0))
    assert w.done_jobs() == {"a", "b"}
    w.close()
    ds = Dataset.open(tmp_path / "ds")
    assert len(ds) == 0 and ds.counts["jobs"] == 2 and ds.positive_rate is None
    assert [len(x) for x in ds.split("image")] == [0, 0]
    w = DatasetWriter.open_for_resume(tmp_path / "ds", SAME)
    assert w.done_jobs() == {"a", "b"}
    arrays, columns = job(2, 3)
    with pytest.raises(DatasetError, match="column 'grasp_id' is new"):  # the empty jobs fixed the columns
        w.add_job("c", arrays, {**columns, "grasp_id": [1, 2, 3]})
    w.add_job("c", arrays, columns)
    w.close()
    assert len(Dataset.open(tmp_path / "ds")) == 3


def test_max_datapoints_truncates_the_last_job(tmp_path):
    w = write_all(tmp_path / "ds", max_datapoints=15)
    assert w.full
    ds = Dataset.open(tmp_path / "ds")
    assert len(ds) == 15
    assert [k for s in ds.shards for k, _ in s.jobs] == [f"job{j}" for j in range(6)]
    assert ds.shards[-1].jobs[-1] == ("job5", 2) and ds.shards[-1].truncated == "job5"
    _, cols, _ = expected()
    np.testing.assert_array_equal(ds.index["image_id"], cols["image_id"][:15])
    with pytest.raises(DatasetError, match="full"):
        DatasetWriter.open_for_resume(tmp_path / "ds", SAME).add_job("job6", *job(6, 0))


def test_kill_and_resume_gives_the_uninterrupted_dataset(tmp_path, monkeypatch):
    write_all(tmp_path / "whole")
    real = store._write_marker
    calls = []

    def killed_on_third(folder, marker):
        calls.append(folder)
        if len(calls) == 3:
            raise KeyboardInterrupt  # as if killed: arrays and index on disk, no marker
        real(folder, marker)

    monkeypatch.setattr(store, "_write_marker", killed_on_third)
    with pytest.raises(KeyboardInterrupt):
        write_all(tmp_path / "part")
    monkeypatch.setattr(store, "_write_marker", real)
    half = tmp_path / "part" / "shards" / "00002"
    assert (half / "crops.npy").exists() and not (half / "commit.json").exists()
    seen = Dataset.open(tmp_path / "part")  # the half-written shard does not exist for readers
    assert len(seen) == 3 + 5 + 4 + 1 + 6 and len(seen.shards) == 2 and not seen.complete

    w = DatasetWriter.open_for_resume(tmp_path / "part", SAME)
    assert not half.exists()
    assert w.done_jobs() == {f"job{j}" for j in range(6)}
    with pytest.raises(DatasetError, match="'job3' is already in the dataset"):
        w.add_job("job3", *job(3, 4))
    write_all(None, writer=w)
    assert_same_dataset(Dataset.open(tmp_path / "part"), Dataset.open(tmp_path / "whole"))
    assert Dataset.open(tmp_path / "part").complete


def test_dropped_writer_loses_only_its_buffer(tmp_path):
    w = DatasetWriter.create(tmp_path / "ds", "dexnet2", META, shard_size=8)
    for j in range(4):  # 3 + 0 + 5 commit one shard, job3 (4 datapoints) waits in the buffer
        w.add_job(f"job{j}", *job(j, SIZES[j]))
    del w  # no close: as if the process died
    w = DatasetWriter.open_for_resume(tmp_path / "ds", SAME)
    assert w.done_jobs() == {"job0", "job1", "job2"}
    write_all(None, writer=w)
    write_all(tmp_path / "whole")
    assert_same_dataset(Dataset.open(tmp_path / "ds"), Dataset.open(tmp_path / "whole"))


def test_full_disk_keeps_committed_shards_and_resumes(tmp_path, monkeypatch):
    w = DatasetWriter.create(tmp_path / "ds", "dexnet2", META, shard_size=8)
    for j in range(3):
        w.add_job(f"job{j}", *job(j, SIZES[j]))
    assert w.counts["shards"] == 1

    real_fsync = os.fsync

    def no_space(fd):  # the disk fills up: data files can no longer be flushed
        if stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", no_space)
    for j in range(3, 5):
        w.add_job(f"job{j}", *job(j, SIZES[j]))
    with pytest.raises(DatasetError) as e:
        w.add_job("job5", *job(5, SIZES[5]))
    msg = str(e.value)
    assert "no space left on device" in msg and "shards/00001/crops.npy" in msg and "--resume" in msg
    assert "1 committed shards (8 datapoints) are intact" in msg
    with pytest.raises(DatasetError, match="stopped after an earlier error"):
        w.add_job("job6", *job(6, 0))
    monkeypatch.undo()
    assert not (tmp_path / "ds" / "shards" / "00001").exists()
    ds = Dataset.open(tmp_path / "ds")
    assert len(ds) == 8
    ds.verify()
    write_all(None, writer=DatasetWriter.open_for_resume(tmp_path / "ds", SAME))
    write_all(tmp_path / "whole")
    assert_same_dataset(Dataset.open(tmp_path / "ds"), Dataset.open(tmp_path / "whole"))


def test_writer_never_reads_old_shards(tmp_path):
    w = DatasetWriter.create(tmp_path / "ds", "dexnet2", META, shard_size=8)
    for j in range(3):
        w.add_job(f"job{j}", *job(j, SIZES[j]))
    for f in (tmp_path / "ds" / "shards" / "00000").glob("*.npy"):
        f.unlink()  # gone: only a writer that re-read them would notice
    for j in range(3, 6):
        w.add_job(f"job{j}", *job(j, SIZES[j]))
    w.close()
    assert w.counts == {
        "datapoints": 19,
        "positives": w.counts["positives"],
        "positive_rate": pytest.approx(w.counts["positives"] / 19),
        "shards": 2,
        "jobs": 6,
    }


# -- refusals --------------------------------------------------------------------------------------
def test_resume_with_another_protocol_and_create_over_a_dataset(tmp_path):
    write_all(tmp_path / "ds")
    with pytest.raises(DatasetError, match=r"first difference at name \(the record's 't', now 'u'\)"):
        DatasetWriter.open_for_resume(tmp_path / "ds", {"name": "u"})
    with pytest.raises(DatasetError, match="already holds a dataset; pass --resume"):
        DatasetWriter.create(tmp_path / "ds", "dexnet2", META)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("x")
    with pytest.raises(DatasetError, match=r"other: folder is not empty and holds no dataset \(notes.txt\)"):
        DatasetWriter.create(tmp_path / "other", "dexnet2", META)
    with pytest.raises(DatasetError, match="no dataset to resume"):
        DatasetWriter.open_for_resume(tmp_path / "other", SAME)
    with pytest.raises(DatasetError, match="protocol_hash"):
        DatasetWriter.create(tmp_path / "new", "dexnet2", {"seed": 1})


def test_uncreatable_and_unwritable_folders(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(DatasetError, match=r"file/ds: cannot create the dataset folder"):
        DatasetWriter.create(tmp_path / "file" / "ds", "dexnet2", META)
    if os.geteuid() == 0:
        return  # root writes anywhere: permissions cannot be tested here
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(DatasetError, match="ro/ds: cannot create"):
            DatasetWriter.create(ro / "ds", "dexnet2", META)
    finally:
        ro.chmod(0o700)


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda a, c: c.pop("friction"), "column 'friction' missing; every job of a dataset gives the same columns"),
        (lambda a, c: c.update(grasp_id=[1, 2]), "column 'grasp_id' is new"),
        (
            lambda a, c: c.update(friction=["x", "y"]),
            "column 'friction' holds str values, but earlier jobs gave float64",
        ),
        (
            lambda a, c: c.update(image_id=[1.5, 2.5]),
            "column 'image_id' holds float64 values, but the dataset format needs int64",
        ),
        (lambda a, c: c.pop("object"), "column 'object' missing"),
        (lambda a, c: c.update(job=["a", "b"]), "column 'job' is reserved"),
        (lambda a, c: c.update(pose_id=[1]), "column 'pose_id' has 1 values, but the job has 2 datapoints"),
        (lambda a, c: a.update(label=np.array([0, 2])), "labels must be 0 or 1 (got 2)"),
        (lambda a, c: a.update(crops=np.zeros((2, 24, 24))), "crops are 24 x 24, but the dataset's are 32 x 32"),
        (lambda a, c: a.update(depth_m=np.array([0.6, np.nan])), "array 'depth_m' has non-finite values"),
        (lambda a, c: a.update(depth_m=np.array([0.6])), "array 'depth_m' has 1 rows, but 'crops' has 2"),
        (lambda a, c: a.pop("robust_epsilon"), "arrays must be exactly"),
    ],
)
def test_bad_jobs_are_refused_with_the_field_named(tmp_path, change, words):
    w = DatasetWriter.create(tmp_path / "ds", "dexnet2", META)
    w.add_job("job0", *job(0, 3))
    arrays, columns = job(1, 2)
    change(arrays, columns)
    with pytest.raises(DatasetError) as e:
        w.add_job("job1", arrays, columns)
    assert words in str(e.value) and "job1" in str(e.value)
    assert w.done_jobs() == {"job0"}  # the refused job left no trace


# -- reader refusals -------------------------------------------------------------------------------
def test_reader_refuses_missing_foreign_and_corrupt_folders(tmp_path):
    with pytest.raises(DatasetError, match="nope: dataset folder not found"):
        Dataset.open(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="not a dataset folder"):
        Dataset.open(tmp_path / "empty")
    write_all(tmp_path / "ds")
    man = tmp_path / "ds" / "manifest.json"
    text = man.read_text()
    man.write_text(text.replace('"format": 1', '"format": 99'))
    with pytest.raises(DatasetError, match="format 99, but this benchbin reads format 1"):
        Dataset.open(tmp_path / "ds")
    man.write_text(text)
    idx = tmp_path / "ds" / "shards" / "00001" / "index.parquet"
    size = idx.stat().st_size
    idx.write_bytes(b"\0" * size)  # same size, garbage
    with pytest.raises(DatasetError, match=r"shards/00001/index.parquet: corrupt index"):
        Dataset.open(tmp_path / "ds")
    idx.write_bytes(b"\0" * (size - 10))
    with pytest.raises(DatasetError, match=r"00001/index.parquet: \d+ bytes, but the commit marker says"):
        Dataset.open(tmp_path / "ds")


def test_verify_catches_a_changed_byte(tmp_path):
    write_all(tmp_path / "ds")
    Dataset.open(tmp_path / "ds").verify()
    f = tmp_path / "ds" / "shards" / "00002" / "crops.npy"
    data = bytearray(f.read_bytes())
    data[-5] ^= 0xFF
    f.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="00002/crops.npy: checksum"):
        Dataset.open(tmp_path / "ds").verify()


# -- splits and batches ----------------------------------------------------------------------------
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


# -- CLI -------------------------------------------------------------------------------------------
def test_cli_info_json_and_text(cli, tmp_path):
    write_all(tmp_path / "ds")
    code, out, err = cli("dataset", "info", tmp_path / "ds", "--json")
    assert code == 0, err
    info = json.loads(out)
    ds = Dataset.open(tmp_path / "ds")
    assert info["kind"] == "dexnet2" and info["datapoints"] == 37 and info["shards"] == len(ds.shards)
    assert info["positive_rate"] == pytest.approx(ds.positive_rate) and info["protocol_hash"] == "h-aaa"
    for by in ("image", "object"):
        train, val = ds.split(by)
        assert info["splits"][by] == {"train": len(train), "val": len(val)}
    assert info["splits"]["object"]["val"] > 0 and info["objects"] == 4
    code, out, err = cli("dataset", "info", tmp_path / "ds")
    assert code == 0 and "37 datapoints" in out and "object-wise split" in out and "h-aaa" in out


def test_cli_show_writes_a_contact_sheet(cli, tmp_path):
    write_all(tmp_path / "ds")
    code, out, err = cli("dataset", "show", tmp_path / "ds", "--out", tmp_path / "sheet.png", "--n", "12")
    assert code == 0, err
    assert "12 crops" in out
    img = Image.open(tmp_path / "sheet.png")
    assert img.format == "PNG" and img.size[0] > 300
    code, out, err = cli("dataset", "show", tmp_path / "ds", "--out", tmp_path / "pos.png", "--positives-only")
    assert code == 0 and f"only {int(expected()[2].sum())} match" in out


def test_cli_bad_input_exits_2(cli, tmp_path):
    code, out, err = cli("dataset", "info", tmp_path / "nothing")
    assert code == 2 and "nothing: dataset folder not found" in err and "Traceback" not in err
    w = DatasetWriter.create(tmp_path / "neg", "dexnet2", META)
    a, c = job(1, 2)
    a["label"] = np.zeros(2, np.uint8)
    w.add_job("j", a, c)
    w.close()
    code, out, err = cli("dataset", "show", tmp_path / "neg", "--out", tmp_path / "s.png", "--positives-only")
    assert code == 2 and "no positive datapoints to show" in err
    with pytest.raises(SystemExit) as e:
        cli("dataset", "show", tmp_path / "neg", "--out", tmp_path / "s.png", "--positives-only", "--negatives-only")
    assert e.value.code == 2
    code, _, err = cli("dataset", "show", tmp_path / "neg", "--out", tmp_path / "s.png", "--n", "0")
    assert code == 2 and "positive integer" in err
