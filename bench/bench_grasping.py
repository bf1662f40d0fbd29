"""Grasp-analysis benchmarks: epsilon throughput, robust epsilon, database build, quasi-static attempts.

    python bench/bench_grasping.py [--objects 10]

One process (one core) unless stated; figures go in the issue's closing note.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchbin.grasping.database import DatabaseConfig, build_object_grasps
from benchbin.grasping.robust import QualityConfig, grasp_quality
from benchbin.grasping.wrench import MetricConfig, epsilon
from benchbin.objects import open_object_set
from benchbin.protocol.schema import ObjectsSpec


def bench_epsilon(n: int = 20000) -> None:
    rng = np.random.default_rng(0)
    cfg = MetricConfig()
    # force-closure pairs: opposite points of a 2 cm sphere, axes jittered inside the cones
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    jitter = rng.normal(0, 0.1, (n, 2, 3))
    pts = np.stack([-0.02 * d, 0.02 * d], axis=1) + 0.001 * jitter
    nrm = np.stack([d, -d], axis=1) + 0.15 * jitter
    nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
    mu = np.full(n, 0.5)
    t0 = time.perf_counter()
    e = epsilon(pts, nrm, mu, cfg)
    dt = time.perf_counter() - t0
    print(
        f"epsilon, force-closure pairs (every one a 6-D hull): {n / dt:,.0f} evaluations/s on one core "
        f"({100 * (e > 0).mean():.0f}% > 0)"
    )
    mixed = nrm.copy()
    flip = rng.random(n) < 0.5
    mixed[flip, 1] = -mixed[flip, 1]  # half of them outside the cones
    t0 = time.perf_counter()
    epsilon(pts, mixed, mu, cfg)
    dt = time.perf_counter() - t0
    print(f"epsilon, half outside the cones (exact cheap rejection): {n / dt:,.0f} evaluations/s")


def bench_robust_and_db(n_objects: int) -> None:
    objs = open_object_set(ObjectsSpec(set="random_urdfs", split="test"))
    names = objs.valid_names()[:n_objects]
    cfg = DatabaseConfig()
    times, counts, robust_rates = [], [], []
    for name in names:
        a = objs.asset(name)
        a.raycaster()
        t0 = time.perf_counter()
        db = build_object_grasps(a, cfg)
        times.append(time.perf_counter() - t0)
        counts.append(len(db))
        if len(db):
            t0 = time.perf_counter()
            grasp_quality(
                a.raycaster(), db.centers, db.axes, cfg.width_m, 0.5, QualityConfig(), np.random.default_rng(1)
            )
            robust_rates.append(len(db) / (time.perf_counter() - t0))
    print(
        f"grasp database, {len(names)} random_urdfs objects: median {np.median(times):.2f} s per object "
        f"(max {np.max(times):.2f} s) for a median of {np.median(counts):.0f} grasps"
    )
    print(
        f"robust epsilon (25 samples, contacts + wrench hulls): median {np.median(robust_rates):,.0f} grasps/s "
        f"= {25 * np.median(robust_rates):,.0f} sample evaluations/s on one core"
    )


def bench_quasi_static(heaps: int) -> None:
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from bench_sim import bench_attempts

    class A:
        objects = "random_urdfs"

    A.heaps = heaps
    for policy in ("supervisor", "force-closure"):
        bench_attempts(A, 10, execution="quasi_static", policy=policy)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--heaps", type=int, default=10)
    args = ap.parse_args()
    bench_epsilon()
    bench_robust_and_db(args.objects)
    bench_quasi_static(args.heaps)


if __name__ == "__main__":
    main()
