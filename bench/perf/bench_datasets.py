"""Dataset generation throughput: datapoints per second for Dex-Net 2.0 and 2.1 on 1 and 2 workers,
peak RSS and bytes per datapoint.

    python bench/bench_datasets.py [--kind dexnet-2.0|dexnet-2.1|both] [--jobs N] [--eps 0.9]

Each measurement runs the shipped protocol on the first N jobs (objects or rollouts) twice: a
warm-up that fills the caches every generation reuses (grasp databases, convex decompositions;
their one-off cost is printed too), then the timed run into a fresh folder.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from bench.figures import Figures, add_json_argument

ROOT = Path(__file__).resolve().parents[2]  # the repository: its protocols/


def run(kind: str, jobs: int, workers: int, eps: float, out: Path) -> tuple[float, int, int]:
    from benchbin.dataset.generate import generate_dataset
    from benchbin.dataset.reader import Dataset
    from benchbin.protocol import load_protocol

    if kind == "dexnet-2.0":
        src = ROOT / "protocols" / "dataset-dexnet20.yaml"
        sets = [f"objects.names={['%03d' % i for i in range(1, 1000) if i % 10 != 0 and i != 168][:jobs]}"]
    else:
        src = ROOT / "protocols" / "dataset-dexnet21.yaml"
        sets = [f"dataset.rollouts={jobs}", f"dataset.eps={eps}"]
    protocol = load_protocol(src, sets)
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    generate_dataset(protocol, str(src), out, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    ds = Dataset.open(out)
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    return wall, len(ds), size


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kind", default="both")
    ap.add_argument("--jobs", type=int, default=0, help="objects (2.0, default 20) or rollouts (2.1, default 60)")
    ap.add_argument("--eps", type=float, default=0.9)
    ap.add_argument("--workers", default="1,2")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    kinds = ["dexnet-2.0", "dexnet-2.1"] if args.kind == "both" else [args.kind]
    tmp = Path(tempfile.mkdtemp(prefix="bench_datasets_"))
    for kind in kinds:
        jobs = args.jobs or (20 if kind == "dexnet-2.0" else 60)
        t0 = time.perf_counter()
        run(kind, jobs, 2, args.eps, tmp / "warm")
        print(f"{kind}: warm-up (caches) {time.perf_counter() - t0:.1f} s for {jobs} jobs", flush=True)
        rates = {}
        # most workers first: a run in this process uses Embree, after which the pool must start its
        # workers from a forkserver instead of forking (benchbin/embree.py); `benchbin run` forks
        for w in sorted({int(x) for x in args.workers.split(",")}, reverse=True):
            wall, n, size = run(kind, jobs, w, args.eps, tmp / f"w{w}")
            rates[w] = n / wall
            print(
                f"{kind} eps={args.eps if kind == 'dexnet-2.1' else '-'} workers={w}: {n} datapoints in {wall:.1f} s "
                f"= {n / wall:.1f} datapoints/s, {size / max(n, 1):.0f} bytes/datapoint",
                flush=True,
            )
            fig.append(
                "runs",
                {"kind": kind, "workers": w, "jobs": jobs, "datapoints": n, "seconds": wall, "bytes": size},
            )
        if 1 in rates and 2 in rates:
            print(f"{kind}: speed-up 1 -> 2 workers {rates[2] / rates[1]:.2f}x")
    peak_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    peak_child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak RSS: main process {peak_self:.0f} MiB, largest worker {peak_child:.0f} MiB")
    fig["peak_rss_mib"] = {"main": peak_self, "largest_worker": peak_child}
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
