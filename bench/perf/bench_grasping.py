"""Grasp-analysis benchmarks: epsilon throughput, robust epsilon, database build, quasi-static attempts.

    python bench/bench_grasping.py [--objects 10]

One process (one core) unless stated; figures go in the issue's closing note.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench.figures import Figures, add_json_argument
from bench.perf.bench_sim import bench_attempts
from benchbin.grasping.database import DatabaseConfig, build_object_grasps
from benchbin.grasping.robust import QualityConfig, grasp_quality
from benchbin.grasping.wrench import MetricConfig, epsilon
from benchbin.objects import open_object_set
from benchbin.protocol.schema import ObjectsSpec


def bench_epsilon(fig, n: int = 20000) -> None:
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
    fig["epsilon evaluations/s, force-closure pairs"] = n / dt
    mixed = nrm.copy()
    flip = rng.random(n) < 0.5
    mixed[flip, 1] = -mixed[flip, 1]  # half of them outside the cones
    t0 = time.perf_counter()
    epsilon(pts, mixed, mu, cfg)
    dt = time.perf_counter() - t0
    print(f"epsilon, half outside the cones (exact cheap rejection): {n / dt:,.0f} evaluations/s")
    fig["epsilon evaluations/s, half outside the cones"] = n / dt


def bench_robust_and_db(n_objects: int, fig) -> None:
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
    fig["grasp database"] = {
        "objects": len(names),
        "s_per_object_median": np.median(times),
        "s_per_object_max": np.max(times),
        "grasps_median": np.median(counts),
    }
    fig["robust epsilon grasps/s median"] = np.median(robust_rates)


def bench_quasi_static(heaps: int, fig) -> None:
    class A:  # the args bench_sim's bench_attempts reads
        objects = "random_urdfs"
        params: dict = {}

    A.heaps = heaps
    for policy in ("supervisor", "force-closure"):
        bench_attempts(A, 10, fig, execution="quasi_static", policy=policy)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--heaps", type=int, default=10)
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        bench_epsilon(fig)
        bench_robust_and_db(args.objects, fig)
        bench_quasi_static(args.heaps, fig)


if __name__ == "__main__":
    main()
