"""SAPIEN vs pybullet, side by side on the same heaps: settle time, attempt time per execution model.

    python bench/bench_sapien.py [--heaps 10] [--objects random_urdfs] [--backends pybullet sapien]

For each backend: heaps of 5 and 10 dropped and settled (steps and wall time of the drops, CPU
time of the whole reset with its first image, deepest interpenetration); then 3 attempts per heap
of 5: force-closure under ``dynamic`` execution, the supervisor under ``quasi_static`` (its grasps
succeed, so each attempt includes the lift-out and resettle): execute CPU and wall time, success. CPU time
(``time.process_time``) is the figure to
compare on a shared machine; wall time is printed beside it. Each heap is built once untimed first
(convex decompositions, and the engine's first load of each shape: SAPIEN cooks a convex part once
per process, pybullet reads the parts again on every reset). Run by hand; the figures go in the README.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench.figures import Figures, add_json_argument
from bench.heap_attempts import heap_attempts
from benchbin.backends import make_backend
from benchbin.objects import open_object_set
from benchbin.protocol.schema import Protocol
from benchbin.sim.heap import sample_heap


def protocol(backend: str, n: int, objects: str, execution: str = "dynamic") -> Protocol:
    return Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "bench",
            "objects": {"set": objects},
            "backend": {"name": backend, "execution": execution},
            "conditions": [{"name": f"heap{n}", "heap": {"count": n}, "trials": 1}],
            "policies": ["random"],
        }
    )


def _ms(x) -> str:
    return f"{1000 * np.median(x):.0f} ms"


def bench_settle(backend: str, n: int, args, fig) -> None:
    p = protocol(backend, n, args.objects)
    objs = open_object_set(p.objects)
    names = objs.valid_names()
    be = make_backend(p)
    steps, cpu, wall, pen = [], [], [], []
    for seed in range(args.heaps):
        heap = sample_heap(p, p.conditions[0], names, 1000 + seed)
        assets = [objs.asset(x) for x in heap.objects]
        be.reset(heap, assets)  # untimed: decompositions, and the engine's first load of each shape
        c0 = time.process_time()
        be.reset(heap, assets)
        cpu.append(time.process_time() - c0)
        steps.append(be.stats["settle_steps"])
        wall.append(be.stats["settle_wall_s"])
        pen.append(be.stats["max_penetration_m"])
    be.close()
    print(
        f"{backend:8s} heap of {n:2d} ({args.heaps} heaps): settled in median {np.median(steps):.0f} steps, "
        f"{_ms(wall)} wall; reset with the first image {_ms(cpu)} CPU (max {1000 * max(cpu):.0f} ms); "
        f"deepest interpenetration {1000 * max(pen):.2f} mm (median {1000 * np.median(pen):.2f} mm)"
    )
    fig.append(
        "settle",
        {"backend": backend, "heap": n, "steps": steps, "wall_s": wall, "reset_cpu_s": cpu, "penetration_m": pen},
    )


def bench_attempts(backend: str, execution: str, args, fig, n: int = 5) -> None:
    p = protocol(backend, n, args.objects, execution)
    policy, params = ("force-closure", {"friction": 0.8}) if execution == "dynamic" else ("supervisor", {})
    cpu, wall, ok, judged = [], [], [], False
    for be, grasp in heap_attempts(p, args.heaps, policy, params):
        judged = execution == "dynamic" and getattr(be.config, "model_verdict", False)
        c0, w0 = time.process_time(), time.perf_counter()
        out = be.execute(grasp)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        ok.append(out.success)
    verdict = " (with the quasi-static verdict of each grasp)" if judged else ""
    print(
        f"{backend:8s} {execution:12s} attempt{verdict}, heap of {n} ({len(cpu)} {policy} attempts): CPU "
        f"{_ms(cpu)} (p90 {1000 * np.percentile(cpu, 90):.0f} ms), wall {_ms(wall)}; success {100 * np.mean(ok):.0f} %"
    )
    fig.append(
        "attempts",
        {
            "backend": backend,
            "execution": execution,
            "heap": n,
            "policy": policy,
            "with_verdict": judged,
            "cpu_s": cpu,
            "wall_s": wall,
            "success": ok,
        },
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heaps", type=int, default=10)
    ap.add_argument("--objects", default="random_urdfs")
    ap.add_argument("--backends", nargs="+", default=["pybullet", "sapien"])
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        for n in (5, 10):
            for b in args.backends:
                bench_settle(b, n, args, fig)
        for execution in ("dynamic", "quasi_static"):
            for b in args.backends:
                bench_attempts(b, execution, args, fig)


if __name__ == "__main__":
    main()
