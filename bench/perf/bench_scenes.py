"""Scene-kind benchmarks: seconds per scene build (drop, drop in a bin, pile, packed) and clutter-removal
rounds per minute.

    python bench/bench_scenes.py [--scenes 10] [--objects random_urdfs] [--rounds 20] [--workers 2]

1. Builds ``--scenes`` heaps of 5 objects of each kind on pybullet (HeapBackend.reset: building,
   settling, removing what left the workspace, the first render), the objects' convex
   decompositions cached before timing; prints median and maximum seconds per build and the median
   number of objects left.
2. Times ``observe()`` with one camera, ``giga_side`` and ``vgn_multi`` (6 views).
3. Runs ``benchbin run protocols/vgn-pile.yaml`` and ``vgn-packed.yaml`` with the ``random`` policy
   only, ``--rounds`` rounds, on ``--workers`` workers, and prints rounds per minute of wall time
   (the whole command: start-up and the workers' first decompositions included).
Run by hand; figures go in the report.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.backends import make_backend
from benchbin.objects import open_object_set
from benchbin.protocol.schema import Protocol
from benchbin.sim.heap import sample_heap

ROOT = Path(__file__).resolve().parents[2]  # the repository: its protocols/
BIN = {"inner_size_m": [0.3, 0.25], "wall_height_m": 0.1, "wall_thickness_m": 0.01}
KINDS = {
    "drop": {},
    "drop+bin": {"bin": BIN},
    "pile": {"scene": "pile"},
    "packed": {"scene": "packed"},
    "pile+bin": {"scene": "pile", "bin": BIN},
}


def protocol(objects: str, sim: dict) -> Protocol:
    return Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "bench",
            "objects": {"set": objects, "split": "test"},
            "backend": {"name": "pybullet", "execution": "dynamic"},
            "sim": sim,
            "conditions": [{"name": "heap5", "heap": {"count": 5}, "trials": 1}],
            "policies": ["random"],
        }
    )


def bench_builds(args, fig) -> None:
    print(f"scene builds on pybullet, 5 objects of {args.objects}, {args.scenes} scenes each")
    print(f"{'kind':10s} {'median s':>9s} {'max s':>7s} {'objects':>8s} {'steps':>7s}")
    for kind, sim in KINDS.items():
        p = protocol(args.objects, sim)
        objs = open_object_set(p.objects)
        names = objs.valid_names()
        be = make_backend(p)
        secs, left, steps = [], [], []
        for seed in range(args.scenes):
            heap = sample_heap(p, p.conditions[0], names, 500 + seed)
            assets = [objs.asset(n) for n in heap.objects]
            for a in assets:
                a.collision_files  # decompositions (cached) before timing
            t0 = time.perf_counter()
            be.reset(heap, assets)
            secs.append(time.perf_counter() - t0)
            left.append(be.num_objects())
            steps.append(be.stats["settle_steps"])
        be.close()
        print(f"{kind:10s} {np.median(secs):9.3f} {max(secs):7.3f} {np.median(left):8.1f} {np.median(steps):7.0f}")
        fig.append("builds", {"kind": kind, "build_s": secs, "objects_left": left, "settle_steps": steps})


def bench_views(args, fig) -> None:
    """Milliseconds per observe (render + noise of every view, 640x480) with one camera, GIGA's side
    view and VGN's 6 views, on a settled pile of 5."""
    print(f"\nobserve() on a pile of 5 {args.objects} objects, 640x480, median of 20")
    for views in (None, "giga_side", "vgn_multi"):
        p = Protocol.model_validate(
            {
                **protocol(args.objects, {"scene": "pile"}).model_dump(),
                "camera": {"views": views, "focal_px": [540.0, 540.0]},
            }
        )
        objs = open_object_set(p.objects)
        be = make_backend(p)
        heap = sample_heap(p, p.conditions[0], objs.valid_names(), 500)
        be.reset(heap, [objs.asset(n) for n in heap.objects])
        secs = []
        for _ in range(20):
            t0 = time.perf_counter()
            obs = be.observe()
            secs.append(time.perf_counter() - t0)
        be.close()
        print(f"{str(views):10s} {len(obs.all_views())} view(s): {np.median(secs) * 1e3:6.1f} ms")
        fig.append("views", {"views": views, "count": len(obs.all_views()), "observe_s_median": np.median(secs)})


def bench_rounds(args, fig) -> None:
    print(f"\nclutter-removal rounds, policy random, {args.rounds} rounds, --workers {args.workers}")
    for name in ("vgn-pile", "vgn-packed"):
        with tempfile.TemporaryDirectory() as out:
            cmd = [
                str(Path(sys.executable).parent / "benchbin"),
                "run",
                str(ROOT / "protocols" / f"{name}.yaml"),
                "--set",
                "policies=[random]",
                "--set",
                f"conditions.0.trials={args.rounds}",
                "--set",
                "report=null",
                "--workers",
                str(args.workers),
                "--out",
                str(Path(out) / "run"),
                "--no-progress",
                "--json",
            ]
            t0 = time.perf_counter()
            done = subprocess.run(cmd, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if done.returncode != 0:
                print(f"{name}: benchbin run failed ({done.returncode}): {done.stderr.strip()[-800:]}")
                continue
            text = done.stdout
            row = json.loads(text[text.index("{") :])["rows"][0]  # (a line before the JSON says where the run went)
            print(
                f"{name:11s} {args.rounds / wall * 60:6.1f} rounds/min ({wall:.1f} s wall): {row['attempts']} "
                f"attempts, {row['successes']} successes, reasons {row['reasons']}, stops {row['stop_reasons']}"
            )
            fig.append("rounds", {"protocol": name, "rounds": args.rounds, "wall_s": wall, "row": row})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--objects", default="random_urdfs")
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-rounds", action="store_true")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        bench_builds(args, fig)
        bench_views(args, fig)
        if not args.skip_rounds:
            bench_rounds(args, fig)


if __name__ == "__main__":
    main()
