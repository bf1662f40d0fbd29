"""Portable heaps: the cost of writing a heap manifest and of loading a placed heap vs dropping it.

    python bench/bench_heaps.py [--heaps 10] [--objects random_urdfs] [--sapien]

For heaps of 5 and 10 objects on pybullet: seconds to drop and settle the heap (``reset`` of a
sampled heap), to write its manifest (build + atomic write), to read it back and rebuild its assets
(validation, sha256 of every object file, asset recipe, mesh-key check) and to place it (``reset``
of the placed heap: objects at their poses, rest). Also how far the placed objects move while they
rest (largest vertex displacement per heap), and with ``--sapien`` the same manifests placed on
SAPIEN. Medians (and maxima) over the heaps; decompositions are cached before timing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchbin.backends import make_backend
from benchbin.heaps.assets import _CACHE, manifest_assets
from benchbin.heaps.manifest import read_manifest
from benchbin.heaps.record import build_manifest, manifest_relpath, store_manifest
from benchbin.heaps.replay import HeapSource
from benchbin.objects import open_object_set
from benchbin.protocol.schema import Protocol
from benchbin.run.jobs import TrialJob
from benchbin.sim.heap import sample_heap


def protocol(n: int, objects: str, backend: str = "pybullet") -> Protocol:
    return Protocol.model_validate({
        "benchbin": 1, "name": "bench-heaps", "objects": {"set": objects},
        "backend": {"name": backend, "execution": "quasi_static"},
        "conditions": [{"name": f"heap{n}", "heap": {"count": n}, "trials": 1}], "policies": ["random"],
    })


class _Ctx:  # what placed_heap needs of a TrialContext
    def __init__(self, p, backend):
        self.protocol, self.backend = p, backend


def bench(n: int, args, out: Path) -> None:
    from benchbin.heaps.replay import placed_heap

    p = protocol(n, args.objects)
    objs = open_object_set(p.objects)
    names = objs.valid_names()
    be = make_backend(p)
    drop, write, load, place, shift = [], [], [], [], []
    sap_shift = []
    sapien = make_backend(protocol(n, args.objects, "sapien")) if args.sapien else None
    for i in range(args.heaps):
        heap = sample_heap(p, p.conditions[0], names, 5000 + i)
        assets = [objs.asset(a) for a in heap.objects]
        for a in assets:
            a.collision_files  # decomposition cached before timing
        t0 = time.perf_counter()
        be.reset(heap, assets)
        drop.append(time.perf_counter() - t0)
        job = TrialJob(p.conditions[0].name, i, "random", heap.seed)
        t0 = time.perf_counter()
        m = build_manifest(p, job, be, heap, assets, [objs.source_files(a) for a in heap.objects])
        store_manifest(out, m, "random")
        write.append(time.perf_counter() - t0)
        path = out / manifest_relpath(job.condition, i)
        _CACHE.clear()  # rebuild the assets from their files every time (a fresh process)
        t0 = time.perf_counter()
        src = HeapSource(str(path), __import__("benchbin.cache", fromlist=["file_sha256"]).file_sha256(path))
        placed, passets, _ = placed_heap(_Ctx(p, be), objs, TrialJob(job.condition, i, "random", heap.seed, src))
        load.append(time.perf_counter() - t0)
        for a in passets:
            a.collision_files
        t0 = time.perf_counter()
        be.reset(placed, passets)
        place.append(time.perf_counter() - t0)
        shift.append(be.stats["placed"]["max_shift_m"])
        if sapien is not None:
            placed.tolerance_m = 1.0  # measure, do not refuse
            sapien.reset(placed, passets)
            sap_shift.append(sapien.stats["placed"]["max_shift_m"])
        read_manifest(path)
    be.close()
    size = np.median([f.stat().st_size for f in (out / "heaps").rglob(f"*.json") if f"heap{n}" in str(f)])
    print(f"heap of {n} ({args.objects}, {args.heaps} heaps, pybullet):")
    print(f"  drop + settle (reset, sampled)   median {np.median(drop):.3f} s (max {np.max(drop):.3f})")
    print(f"  write manifest                   median {1000 * np.median(write):.1f} ms (max {1000 * np.max(write):.1f}); "
          f"{size / 1024:.1f} KiB")
    print(f"  read + rebuild assets            median {1000 * np.median(load):.1f} ms (max {1000 * np.max(load):.1f})")
    print(f"  place + rest (reset, placed)     median {np.median(place):.3f} s (max {np.max(place):.3f})")
    print(f"  placed objects' largest move     median {1000 * np.median(shift):.3f} mm (max {1000 * np.max(shift):.3f})")
    if sap_shift:
        s = np.asarray(sap_shift)
        print(f"  same manifests on SAPIEN: move   median {1000 * np.median(s):.2f} mm (max {1000 * s.max():.2f}); "
              f"{(s <= 0.005).sum()}/{len(s)} heaps within the default 5 mm tolerance")
        sapien.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--heaps", type=int, default=10)
    ap.add_argument("--objects", default="random_urdfs")
    ap.add_argument("--sapien", action="store_true", help="also place the manifests on SAPIEN")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for n in (5, 10):
            bench(n, args, Path(tmp))


if __name__ == "__main__":
    main()
