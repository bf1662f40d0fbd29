"""Dataset storage benchmarks: write throughput, bytes per datapoint, memory while writing, and
reader batch throughput (sequential and shuffled).

    python bench/bench_dataset_io.py [--n 100000] [--job 200] [--shard 10000] [--batch 256] [--dir DIR]

Synthetic datapoints (32 x 32 float32 crops), one process. The reader figures are for a warm page
cache (the dataset was just written); a dataset larger than RAM would read slower when shuffled.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.dataset.reader import Dataset
from benchbin.dataset.store import DatasetWriter


def rss_mb() -> float:
    """Current resident set size."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def synthetic_jobs(n_jobs: int, per_job: int, rng: np.random.Generator):
    """A few distinct job payloads, reused (generation is not what is measured)."""
    pool = []
    for k in range(8):
        crops = (0.7 - 0.05 * rng.random((per_job, 32, 32))).astype(np.float32)
        eps = rng.gamma(1.0, 0.002, per_job).astype(np.float32)
        pool.append(
            {
                "crops": crops,
                "depth_m": rng.uniform(0.6, 0.7, per_job).astype(np.float32),
                "robust_epsilon": eps,
                "label": (eps > 0.002).astype(np.uint8),
            }
        )
    for j in range(n_jobs):
        cols = {
            "object": [f"obj{j % 50}"] * per_job,
            "image_id": j * 1000 + np.arange(per_job) // 10,
            "pose_id": np.full(per_job, j % 7),
            "friction": np.full(per_job, 0.5),
        }
        yield f"job{j:06d}", pool[j % len(pool)], cols


def bench_write(path: Path, n: int, per_job: int, shard: int, fig) -> None:
    rng = np.random.default_rng(0)
    jobs = list(synthetic_jobs(n // per_job, per_job, rng))
    import pandas  # noqa: F401  (the writer imports these at its first shard: not buffer memory)
    import pyarrow.parquet  # noqa: F401

    base = rss_mb()
    w = DatasetWriter.create(path, "dexnet2", {"protocol_hash": "bench", "seed": 0}, shard_size=shard)
    curve = []
    t0 = time.perf_counter()
    for key, arrays, cols in jobs:
        shards = w.counts["shards"]
        w.add_job(key, arrays, cols)
        if w.counts["shards"] != shards:
            curve.append(rss_mb())
    w.close()
    dt = time.perf_counter() - t0
    size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    print(
        f"write: {n:,} datapoints in {dt:.2f} s = {n / dt:,.0f} datapoints/s ({size / dt / 2**20:,.0f} MB/s), "
        f"{w.counts['shards']} shards of {shard:,}, jobs of {per_job}"
    )
    print(
        f"size: {size / 2**20:,.1f} MB on disk = {size / n:,.0f} bytes per datapoint (crop alone {32 * 32 * 4} bytes)"
    )
    print(
        f"memory while writing: RSS {base:,.0f} MB before (libraries + the benchmark's jobs), after each shard "
        f"{' '.join(f'{x:,.0f}' for x in curve)} MB; peak {peak_mb():,.0f} MB "
        f"(one shard's buffer = {shard * 32 * 32 * 4 / 2**20:,.0f} MB of crops)"
    )
    fig["write"] = {
        "datapoints": n,
        "seconds": dt,
        "datapoints_s": n / dt,
        "bytes_per_datapoint": size / n,
        "rss_mb_before": base,
        "rss_mb_after_shards": curve,
        "peak_rss_mb": peak_mb(),
    }


def bench_read(path: Path, batch: int, fig) -> None:
    t0 = time.perf_counter()
    ds = Dataset.open(path)
    t_open = time.perf_counter() - t0
    t0 = time.perf_counter()
    train, val = ds.split("image")
    t_split = time.perf_counter() - t0
    print(
        f"open: {t_open:.2f} s ({len(ds):,} rows, index {ds.index.memory_usage(deep=True).sum() / 2**20:,.1f} MB); "
        f"image-wise split {t_split:.2f} s ({len(train):,} / {len(val):,})"
    )
    rows = np.arange(len(ds))
    for shuffle in (False, True):
        for _ in range(2):  # the second pass is the figure: the first one warms the memory maps
            t0 = time.perf_counter()
            seen = 0
            for b in ds.batches(rows, batch, shuffle=shuffle, seed=1):
                seen += len(b["label"])
            dt = time.perf_counter() - t0
        print(
            f"batches ({'shuffled, full permutation gathered from memory maps' if shuffle else 'sequential'}), "
            f"batch {batch}: {seen / dt:,.0f} datapoints/s ({seen / batch / dt:,.0f} batches/s)"
        )
        fig[f"read datapoints/s {'shuffled' if shuffle else 'sequential'}"] = seen / dt
    # the alternative to a full permutation: shuffle within a window of consecutive rows
    window = 16384
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    seen = 0
    starts = rng.permutation(np.arange(0, len(ds), window))
    for s in starts:
        part = rows[s : s + window]
        for b in ds.batches(part, batch, shuffle=True, seed=int(rng.integers(1 << 31))):
            seen += len(b["label"])
    dt = time.perf_counter() - t0
    print(f"batches (shuffled within {window:,}-row windows, for comparison): {seen / dt:,.0f} datapoints/s")
    fig["read datapoints/s windowed"] = seen / dt
    fig["open_s"], fig["split_s"] = t_open, t_split
    t0 = time.perf_counter()
    v = ds.view(train)
    dt = time.perf_counter() - t0
    print(f"view of the {len(train):,} training rows in memory: {dt:.2f} s ({v.crops.nbytes / 2**20:,.0f} MB)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--job", type=int, default=200, help="datapoints per job")
    ap.add_argument("--shard", type=int, default=10_000)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--dir", help="where to write (default: a temporary folder, removed)")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    root = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="bench_dataset_"))
    path = root / "ds"
    try:
        bench_write(path, args.n, args.job, args.shard, fig)
        bench_read(path, args.batch, fig)
    finally:
        if not args.dir:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
