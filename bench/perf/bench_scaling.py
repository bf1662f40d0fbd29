"""Trials and dataset jobs per second with 1 and 2 workers, local and Ray executors.

    python -m bench.perf.bench_scaling [--workers 1,2] [--executors local,ray]
        [--trials protocols/quickstart.yaml] [--trials-set conditions.0.trials=6 ...]
        [--dataset protocols/dataset-dexnet21.yaml] [--dataset-set dataset.rollouts=40 ...]

Each protocol first runs once untimed (local, the most workers), so the caches its jobs fill on
first use are full. Then each (protocol, executor, workers) is one ``benchbin run PROTOCOL --out TMP
--workers W --executor E`` in a fresh process, timed as a whole (Python start, imports, backend start, Ray's start where
it is used, every job, the records). Printed per row: wall time, jobs (trials, or dataset jobs),
jobs per second, efficiency against one worker of the same executor (rate(W) / (W x rate(1))),
and for Ray the overhead per job against the local executor at the same worker count: (wall_ray -
wall_local - Ray's start) / jobs, where Ray's start is timed alone (``ray.init`` with that many
CPUs, then ``ray.shutdown``). Last, a per-node estimate for a cluster: the measured per-worker rate
times the workers a node can give (its cores; one worker a core, each single-threaded), scaled by
the measured 2-worker efficiency.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.figures import Figures, add_json_argument

ROOT = Path(__file__).resolve().parents[2]


def ray_start_s(workers: int) -> float:
    code = (
        "import time, ray; t = time.perf_counter(); "
        f"ray.init(num_cpus={workers}, include_dashboard=False, log_to_driver=False, logging_level='ERROR'); "
        "print(time.perf_counter() - t); ray.shutdown()"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def timed_run(protocol: str, sets: list[str], executor: str, workers: int) -> tuple[float, int]:
    """(wall seconds, jobs done) of one ``benchbin run``."""
    with tempfile.TemporaryDirectory(prefix="bench_scaling_") as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "benchbin.cli.main", "run", protocol, "--out", str(out), "--workers",
               str(workers), "--executor", executor, "--no-progress"]  # fmt: skip
        for s in sets:
            cmd += ["--set", s]
        t = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t
        if proc.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        if (out / "trials.jsonl").is_file():
            jobs = sum(1 for line in (out / "trials.jsonl").read_text().splitlines() if line.strip())
        else:  # a dataset: its manifest counts the jobs done
            jobs = int(json.loads((out / "manifest.json").read_text())["counts"]["jobs"])
        return wall, jobs


def measure(kind: str, protocol: str, sets: list[str], executors, workers, fig) -> None:
    # untimed, first: the caches the jobs fill on first use (grasp databases, convex decompositions)
    wall, jobs = timed_run(protocol, sets, "local", max(workers))
    print(f"{kind} warm-up (local x{max(workers)}, not counted): {wall:.1f} s, {jobs} jobs", flush=True)
    rows = {}
    for e in executors:
        for w in workers:
            wall, jobs = timed_run(protocol, sets, e, w)
            rows[e, w] = (wall, jobs)
            print(f"{kind} {e} x{w}: {wall:.1f} s, {jobs} jobs, {jobs / wall:.3f} jobs/s", flush=True)
    starts = {w: ray_start_s(w) for w in workers} if "ray" in executors else {}
    for (e, w), (wall, jobs) in rows.items():
        base = rows.get((e, workers[0]))
        eff = (jobs / wall) / (w / workers[0] * base[1] / base[0]) if base else None
        overhead = None
        if e == "ray" and ("local", w) in rows:
            overhead = (wall - rows["local", w][0] - starts[w]) / jobs
        fig.append(
            kind,
            {"executor": e, "workers": w, "wall_s": wall, "jobs": jobs, "jobs_per_s": jobs / wall,
             "efficiency": eff, "ray_start_s": starts.get(w) if e == "ray" else None,
             "ray_overhead_per_job_s": overhead},
        )  # fmt: skip
        extra = f", Ray start {starts[w]:.1f} s, overhead {overhead:+.2f} s a job" if overhead is not None else ""
        print(f"  {kind} {e} x{w}: efficiency {eff:.2f}{extra}")
    w1, w2 = rows.get(("local", 1)), rows.get(("local", 2))
    if w1 and w2:
        per_worker = w1[1] / w1[0]
        eff2 = (w2[1] / w2[0]) / (2 * per_worker)
        for cores in (8, 16, 32, 64):
            print(f"  estimate, a node of {cores} cores: {per_worker * cores * eff2:.2f} {kind} jobs/s "
                  f"({per_worker:.3f} a worker x {cores} x efficiency {eff2:.2f})")  # fmt: skip
        fig[f"{kind} per-worker jobs/s"] = per_worker


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--executors", default="local,ray")
    ap.add_argument("--trials", default="protocols/quickstart.yaml")
    ap.add_argument("--trials-set", nargs="*", default=[])
    ap.add_argument("--dataset", default="protocols/dataset-dexnet21.yaml")
    ap.add_argument("--dataset-set", nargs="*", default=["dataset.rollouts=40"])
    ap.add_argument("--skip", nargs="*", default=[], choices=["trials", "dataset"])
    add_json_argument(ap)
    args = ap.parse_args()
    workers = [int(w) for w in args.workers.split(",")]
    executors = args.executors.split(",")
    with Figures(__spec__, args) as fig:
        if "trials" not in args.skip:
            measure("trials", args.trials, args.trials_set, executors, workers, fig)
        if "dataset" not in args.skip:
            measure("dataset", args.dataset, args.dataset_set, executors, workers, fig)


if __name__ == "__main__":
    main()
