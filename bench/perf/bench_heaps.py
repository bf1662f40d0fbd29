"""Portable heaps: the cost of writing a heap manifest and of loading a placed heap vs dropping it.

    python bench/bench_heaps.py [--heaps 10] [--objects random_urdfs] [--sapien]

For heaps of 5 and 10 objects on pybullet: seconds to drop and settle the heap (``reset`` of a
sampled heap), to write its manifest (build + atomic write), to read it back and rebuild its assets
(validation, sha256 of every object file, asset recipe, mesh-key check) and to place it (``reset``
of the placed heap: objects at their poses, rest). Also how far the placed objects move while they
rest (largest vertex displacement per heap), and with ``--sapien`` the same manifests placed on
SAPIEN. Medians (and maxima) over the heaps of wall and CPU time (this process; on a loaded machine
compare CPU); decompositions are cached before timing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.backends import make_backend
from benchbin.cache import file_sha256
from benchbin.heaps.assets import _CACHE
from benchbin.heaps.record import build_manifest, manifest_relpath, store_manifest
from benchbin.run.heap_jobs import HeapSource
from benchbin.objects import open_object_set
from benchbin.protocol.schema import Protocol
from benchbin.run.jobs import TrialJob
from benchbin.sim.heap import sample_heap


def protocol(n: int, objects: str, backend: str = "pybullet") -> Protocol:
    return Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "bench-heaps",
            "objects": {"set": objects},
            "backend": {"name": backend, "execution": "quasi_static"},
            "conditions": [{"name": f"heap{n}", "heap": {"count": n}, "trials": 1}],
            "policies": ["random"],
        }
    )


class _Timer:
    """Wall and CPU seconds of each ``with`` block, appended to two lists."""

    def __init__(self):
        self.wall, self.cpu = [], []

    def __enter__(self):
        self._w, self._c = time.perf_counter(), time.process_time()

    def __exit__(self, *exc):
        self.wall.append(time.perf_counter() - self._w)
        self.cpu.append(time.process_time() - self._c)

    def line(self, label: str, unit: float = 1.0, name: str = "s") -> str:
        w, c = np.asarray(self.wall) * unit, np.asarray(self.cpu) * unit
        return (
            f"  {label:32s} wall median {np.median(w):.3g} {name} (max {w.max():.3g}), "
            f"CPU median {np.median(c):.3g} {name}"
        )


class _Ctx:  # what placed_heap needs of a TrialContext
    def __init__(self, p, backend):
        self.protocol, self.backend = p, backend


def bench(n: int, args, out: Path, fig) -> None:
    from benchbin.run.heap_jobs import placed_heap

    p = protocol(n, args.objects)
    objs = open_object_set(p.objects)
    names = objs.valid_names()
    be = make_backend(p)
    drop, write, load, place, shift = _Timer(), _Timer(), _Timer(), _Timer(), []
    sap_shift = []
    sapien = make_backend(protocol(n, args.objects, "sapien")) if args.sapien else None
    for i in range(args.heaps):
        heap = sample_heap(p, p.conditions[0], names, 5000 + i)
        assets = [objs.asset(a) for a in heap.objects]
        for a in assets:
            a.collision_files  # decomposition cached before timing
        with drop:
            be.reset(heap, assets)
        job = TrialJob(p.conditions[0].name, i, "random", heap.seed)
        with write:
            m = build_manifest(p, job, be, heap, assets, [objs.source_files(a) for a in heap.objects])
            store_manifest(out, m, "random")
        path = out / manifest_relpath(job.condition, i)
        _CACHE.clear()  # rebuild the assets from their files every time (a fresh process)
        with load:
            src = HeapSource(str(path), file_sha256(path))
            placed, passets, _ = placed_heap(_Ctx(p, be), objs, TrialJob(job.condition, i, "random", heap.seed, src))
        for a in passets:
            a.collision_files
        placed.tolerance_m = 1.0  # measure, do not refuse
        with place:
            be.reset(placed, passets)
        shift.append(be.stats["placed"]["max_shift_m"])
        if sapien is not None:
            sapien.reset(placed, passets)
            sap_shift.append(sapien.stats["placed"]["max_shift_m"])
    be.close()
    size = np.median([f.stat().st_size for f in (out / "heaps").rglob("*.json") if f"heap{n}" in str(f)])
    print(f"heap of {n} ({args.objects}, {args.heaps} heaps, pybullet):")
    print(drop.line("drop + settle (reset, sampled)"))
    print(write.line("write manifest", 1000, "ms") + f"; {size / 1024:.1f} KiB")
    print(load.line("read + rebuild assets", 1000, "ms"))
    print(place.line("place + rest (reset, placed)"))
    sh = np.asarray(shift)
    print(
        f"  placed objects' largest move     median {1000 * np.median(sh):.3f} mm (max {1000 * sh.max():.3f}); "
        f"{(sh <= 0.005).sum()}/{len(sh)} heaps within the default 5 mm tolerance"
    )
    timers = {"drop_settle_s": drop, "write_manifest_s": write, "read_rebuild_s": load, "place_rest_s": place}
    fig.append(
        "heaps",
        {
            "heap": n,
            "heaps": args.heaps,
            **{k: {"wall": t.wall, "cpu": t.cpu} for k, t in timers.items()},
            "manifest_bytes_median": size,
            "placed_max_shift_m": sh,
            "sapien_placed_max_shift_m": sap_shift,
        },
    )
    if sap_shift:
        s = np.asarray(sap_shift)
        print(
            f"  same manifests on SAPIEN: move   median {1000 * np.median(s):.2f} mm (max {1000 * s.max():.2f}); "
            f"{(s <= 0.005).sum()}/{len(s)} heaps within the default 5 mm tolerance"
        )
        sapien.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--heaps", type=int, default=10)
    ap.add_argument("--objects", default="random_urdfs")
    ap.add_argument("--sapien", action="store_true", help="also place the manifests on SAPIEN")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig, tempfile.TemporaryDirectory() as tmp:
        for n in (5, 10):
            bench(n, args, Path(tmp), fig)


if __name__ == "__main__":
    main()
