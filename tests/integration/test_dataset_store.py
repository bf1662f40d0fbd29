"""Dataset storage: sharded writer (atomic commits, resume, full disk), reader, refusals, CLI (splits and
batches: test_dataset_splits.py)."""

import errno
import json
import os
import stat

import numpy as np
import pytest
from PIL import Image

from benchbin.dataset import store
from benchbin.dataset.reader import Dataset
from benchbin.dataset.store import DatasetWriter
from benchbin.errors import DatasetError
from dataset_jobs import META, SAME, SIZES, assert_same_dataset, expected, job, write_all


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
