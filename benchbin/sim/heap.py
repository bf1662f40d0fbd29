"""The initial-state distribution rho_0 of the heap (Dex-Net 2.1 supplement), engine-independent.

A HeapSpec is a pure function of (protocol, condition, object names, seed): every policy in a trial
gets the same heap (paired design). Draw order is fixed: count, objects, drop poses, friction, camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ObjectSetError
from ..transforms import random_quat
from .camera import CameraSample, sample_camera


@dataclass
class HeapSpec:
    seed: int
    objects: list[str]
    drop_xy: list[np.ndarray]
    drop_quat: list[np.ndarray]
    friction: float
    camera: CameraSample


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
    r = sim.planar_range_m
    return rng.uniform(-r, r, size=2), random_quat(rng)


def sample_friction(sim, rng: np.random.Generator) -> float:
    f = sim.friction
    return truncated_normal(rng, f.mean, float(np.sqrt(f.variance)), f.low, f.high)


def sample_heap(protocol, condition, object_names: list[str], seed: int) -> HeapSpec:
    rng = np.random.default_rng(seed)
    n = sample_count(condition.heap, rng)
    if n > len(object_names):
        raise ObjectSetError(
            f"condition {condition.name!r}: a heap of {n} objects needs {n} distinct objects, "
            f"but the object set has only {len(object_names)} valid ones"
        )
    picks = rng.choice(len(object_names), size=n, replace=False)
    objects = [object_names[i] for i in picks]
    drops = [sample_drop(protocol.sim, rng) for _ in range(n)]
    friction = sample_friction(protocol.sim, rng)
    camera: CameraSample = sample_camera(protocol.camera, rng)
    return HeapSpec(seed, objects, [d[0] for d in drops], [d[1] for d in drops], friction, camera)
