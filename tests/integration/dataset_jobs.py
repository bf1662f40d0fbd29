"""What the dataset-store tests share: a protocol's metadata, jobs whose every value is a function of
(job, datapoint), a writer that writes them, what reading them back must give."""

import numpy as np
import pandas as pd

from benchbin.dataset.reader import Dataset
from benchbin.dataset.store import DatasetWriter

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
