"""Simulator benchmarks: heap settling, dynamic attempt cost, render + noise.

    python bench/bench_sim.py [--heaps 20] [--objects random_urdfs] [--param KEY=VALUE ...]

``--param`` sets a pybullet backend param for every figure (e.g. ``static_maximal_coordinates=false``:
the table as a fixed multibody, as until 24 December 2026); values are read as YAML.

Prints medians (and maxima) per figure; run by hand, figures go in the issue's closing note.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import yaml

from bench.figures import Figures, add_json_argument
from bench.heap_attempts import heap_attempts
from benchbin.backends import make_backend
from benchbin.objects import open_object_set
from benchbin.protocol.schema import Protocol
from benchbin.sim.heap import sample_heap
from benchbin.sim.noise import apply_noise


def protocol(n: int, objects: str, execution: str = "dynamic", **backend_params) -> Protocol:
    return Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "bench",
            "objects": {"set": objects},
            "backend": {"name": "pybullet", "execution": execution, "params": backend_params},
            "conditions": [{"name": f"heap{n}", "heap": {"count": n}, "trials": 1}],
            "policies": ["random"],
        }
    )


def bench_settle(args, fig, **params) -> None:
    params = {**args.params, **params}
    p = protocol(10, args.objects, **params)
    objs = open_object_set(p.objects)
    names = objs.valid_names()
    be = make_backend(p)
    steps, secs, pen = [], [], []
    for seed in range(args.heaps):
        heap = sample_heap(p, p.conditions[0], names, 1000 + seed)
        assets = [objs.asset(n) for n in heap.objects]  # decompositions cached before timing
        be.reset(heap, assets)
        steps.append(be.stats["settle_steps"])
        secs.append(be.stats["settle_wall_s"])
        pen.append(be.stats["max_penetration_m"])
    print(
        f"settle heap of 10 {params or ''} ({args.heaps} heaps): median {np.median(steps):.0f} steps, "
        f"{np.median(secs):.3f} s (max {np.max(secs):.3f} s); max interpenetration {1000 * np.max(pen):.2f} mm "
        f"(median {1000 * np.median(pen):.2f} mm)"
    )
    fig.append(
        "settle",
        {
            "params": params,
            "heaps": args.heaps,
            "steps_median": np.median(steps),
            "wall_s_median": np.median(secs),
            "wall_s_max": np.max(secs),
            "penetration_m_max": np.max(pen),
            "penetration_m_median": np.median(pen),
        },
    )
    be.close()


def bench_attempts(args, n: int, fig, execution: str = "dynamic", policy: str = "force-closure") -> list[float]:
    p = protocol(n, args.objects, execution, **args.params)
    exec_t, obs_t, success = [], [], []
    for be, grasp in heap_attempts(p, args.heaps, policy, observe_s=obs_t):
        t0 = time.perf_counter()
        out = be.execute(grasp)
        exec_t.append(time.perf_counter() - t0)
        success.append(out.success)
    print(
        f"{execution} attempt, heap of {n} ({len(exec_t)} attempts of {policy}): execute median "
        f"{1000 * np.median(exec_t):.1f} ms (p90 {1000 * np.percentile(exec_t, 90):.1f}), + observe "
        f"{1000 * np.median(obs_t):.1f} ms; success {100 * np.mean(success):.0f}%"
    )
    fig.append(
        "attempts",
        {
            "execution": execution,
            "heap": n,
            "policy": policy,
            "attempts": len(exec_t),
            "execute_s_median": np.median(exec_t),
            "execute_s_p90": np.percentile(exec_t, 90),
            "observe_s_median": np.median(obs_t),
            "success": np.mean(success),
        },
    )
    be.close()
    return exec_t


def bench_render(args, fig) -> None:
    p = protocol(10, args.objects, **args.params)
    objs = open_object_set(p.objects)
    be = make_backend(p)
    heap = sample_heap(p, p.conditions[0], objs.valid_names(), 7)
    be.reset(heap, [objs.asset(x) for x in heap.objects])
    rng = np.random.default_rng(0)
    r, nz = [], []
    for _ in range(50):
        t0 = time.perf_counter()
        depth, _ = be.render()
        t1 = time.perf_counter()
        apply_noise(depth, p.noise.model_copy(update={"gp_prob": 1.0}), rng)
        t2 = time.perf_counter()
        r.append(t1 - t0)
        nz.append(t2 - t1)
    print(
        f"render 640x480, heap of 10: median {1000 * np.median(r):.1f} ms; noise (Gamma + GP) "
        f"{1000 * np.median(nz):.2f} ms; total {1000 * (np.median(r) + np.median(nz)):.1f} ms"
    )
    fig["render"] = {"render_s_median": np.median(r), "noise_s_median": np.median(nz)}
    be.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--heaps", type=int, default=20)
    ap.add_argument("--objects", default="random_urdfs")
    ap.add_argument("--only", choices=["settle", "attempt", "render"])
    ap.add_argument("--param", action="append", default=[], metavar="KEY=VALUE", help="a backend param, repeatable")
    add_json_argument(ap)
    args = ap.parse_args()
    args.params = {k: yaml.safe_load(v) for k, v in (kv.split("=", 1) for kv in args.param)}
    with Figures(__spec__, args) as fig:
        if args.only in (None, "settle"):
            bench_settle(args, fig)
            bench_settle(args, fig, collision="convex_hull")
        if args.only in (None, "attempt"):
            bench_attempts(args, 5, fig)
            bench_attempts(args, 10, fig)
        if args.only in (None, "render"):
            bench_render(args, fig)


if __name__ == "__main__":
    main()
