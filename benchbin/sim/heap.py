"""The initial-state distribution rho_0 of the heap (Dex-Net 2.1 supplement), engine-independent.

A HeapSpec is a pure function of (protocol, condition, object names, seed): every policy in a trial
gets the same heap (paired design). Draw order is fixed: count, objects, drop poses, friction, camera.
VGN's scene kinds (``sim.scene``: pile, packed; benchbin/sim/scenes.py) draw count, then their
objects, poses and scales, then friction and camera; ``camera.views`` (benchbin/sim/views.py) adds
fixed views and no draw; with ``sim.bin`` drop positions are taken in the bin's frame, clipped to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ObjectSetError
from ..transforms import random_quat
from .bins import uniform_xy
from .camera import CameraSample, sample_camera
from .scenes import sample_packed, sample_pile
from .views import fixed_views


@dataclass
class HeapSpec:
    seed: int
    objects: list[str]
    drop_xy: list[np.ndarray]
    drop_quat: list[np.ndarray]
    friction: float
    camera: CameraSample  # the primary view
    # (sim.scene, camera.views: benchbin/sim/scenes.py, benchbin/sim/views.py; None for the Dex-Net drop)
    scene: str | None = None  # "pile" | "packed"; None: the drop
    count: int | None = None  # packed: objects wanted (``objects`` are then its placement attempts)
    scales: list[float] | None = None  # per object (or attempt): factor on the object's size
    views: list[CameraSample] | None = None  # every view, primary (= camera) first; None: one camera


def truncated_normal(rng: np.random.Generator, mean: float, std: float, low: float, high: float) -> float:
    if std <= 0:
        return float(np.clip(mean, low, high))
    for _ in range(10000):
        x = rng.normal(mean, std)
        if low <= x <= high:
            return float(x)
    raise ValueError(f"truncated normal N({mean}, {std}) has no mass in [{low}, {high}]")


def sample_count(heap, rng: np.random.Generator) -> int:
    if heap.count is not None:
        return int(heap.count)
    for _ in range(10000):
        n = int(rng.poisson(heap.poisson))
        if n >= 1:
            return n
    return 1


def sample_drop(sim, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A drop pose: xy uniform in [-r, r]^2, or with a ``sim.bin`` in its frame clipped to its floor."""
    return uniform_xy(sim.bin, rng, sim.planar_range_m), random_quat(rng)


def sample_friction(sim, rng: np.random.Generator) -> float:
    f = sim.friction
    return truncated_normal(rng, f.mean, float(np.sqrt(f.variance)), f.low, f.high)


def sample_heap(protocol, condition, object_names: list[str], seed: int) -> HeapSpec:
    rng = np.random.default_rng(seed)
    n = sample_count(condition.heap, rng)
    sim = protocol.sim
    if sim.scene in ("pile", "packed"):  # VGN's scenes: objects drawn with replacement
        if not object_names:
            raise ObjectSetError("the object set has no valid objects")
        plan = sample_pile(sim, n, object_names, rng) if sim.scene == "pile" else sample_packed(sim, object_names, rng)
        objects, xy, quat = plan.objects, plan.xy, plan.quat
        scene = {"scene": sim.scene, "count": n if sim.scene == "packed" else None, "scales": plan.scales}
    else:
        if n > len(object_names):
            raise ObjectSetError(
                f"condition {condition.name!r}: a heap of {n} objects needs {n} distinct objects, "
                f"but the object set has only {len(object_names)} valid ones"
            )
        picks = rng.choice(len(object_names), size=n, replace=False)
        objects = [object_names[i] for i in picks]
        drops = [sample_drop(sim, rng) for _ in range(n)]
        xy, quat, scene = [d[0] for d in drops], [d[1] for d in drops], {}
    friction = sample_friction(sim, rng)
    camera: CameraSample = sample_camera(protocol.camera, rng)
    views = fixed_views(protocol.camera, sim, camera.intrinsics)
    return HeapSpec(seed, objects, xy, quat, friction, views[0] if views else camera, views=views, **scene)
