"""Scene kinds of ``sim.scene`` (engine-independent sampling): VGN/GIGA's "pile" and "packed".

Facts from VGN's clutter-removal generator (ethz-asl/vgn, src/vgn/simulation.py), in benchbin's
frame (table surface z = 0, the square workspace of side s centred on the origin; VGN's is
[0, s]^3 with the table 5 cm above its floor, s = 0.30 m):

- **pile**: a box stands on the table; the objects are dropped one by one from 0.2 m above the
  table at uniformly random orientations and xy uniform in [s/3, 2s/3]^2 (here [-s/6, s/6]^2),
  scaled by U(0.8, 1.0), each waited on for at most 1 s; then the box is removed and the heap
  left to settle, removing what leaves the workspace.
- **packed**: at most 12 placement attempts while fewer than the wanted objects stand: an object
  upright (its own frame turned by a yaw U(0, 2 pi) about z) at xy uniform in [0.08, 0.22]^2 (here
  [-0.07, 0.07]^2), scaled by U(0.7, 0.9), its lowest point 2 mm above the table; a placement that
  touches an object already placed is undone, any other is left to settle.
- VGN draws objects with replacement (the same object may appear twice in a scene); so does this.

VGN's ranges are given for s = 0.30 m and scale with ``workspace_size_m`` here. Every draw is made
up front from the heap's generator, in VGN's order, so a HeapSpec stays a pure function of
(protocol, condition, objects, seed); which packed attempts are accepted is decided when the scene
is built (benchbin/backends/heap/scenes.py), by an engine-independent overlap test.

VGN's pile box (``data/urdfs/setup/box.urdf``) is part of VGN's data download, not of its
repository: its placement (corner at (0.02, 0.02) on the 0.30 m workspace, scale 1.3) puts a box
0.26 m across on the workspace centre; benchbin takes that outer size, 1 cm walls and 0.13 m height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..protocol.schema import VGN_WORKSPACE_M
from ..transforms import random_quat
from .bins import uniform_xy, walls, yaw_quat

PILE_DROP_HEIGHT_M = 0.2
PILE_XY_HALF = 1.0 / 6.0  # of s: VGN's [s/3, 2s/3]
PILE_SCALE = (0.8, 1.0)
PILE_WAIT_S = 1.0  # VGN waits at most this long after each drop
PILE_BOX_OUTER = 0.26 / VGN_WORKSPACE_M  # of s
PILE_BOX_WALL_M = 0.01
PILE_BOX_HEIGHT_M = 0.13
PACKED_XY_HALF = 0.07 / VGN_WORKSPACE_M  # of s: VGN's [0.08, 0.22] on s = 0.30
PACKED_SCALE = (0.7, 0.9)
PACKED_MAX_ATTEMPTS = 12
PACKED_CLEARANCE_M = 0.002
SETTLE_WAIT_S = 2.0  # VGN's wait_for_objects_to_rest timeout in remove_and_wait
VGN_TABLE_HEIGHT_M = 0.05  # VGN's table stands one finger depth (5 cm) above its workspace floor


@dataclass
class ScenePlan:
    """What sampling decided for a pile or packed scene: one entry per object (pile) or per
    placement attempt (packed)."""

    objects: list[str]
    xy: list[np.ndarray]
    quat: list[np.ndarray]
    scales: list[float]


def workspace_side(sim) -> float:
    return sim.workspace_square_m() or VGN_WORKSPACE_M


def sample_pile(sim, n: int, names: list[str], rng: np.random.Generator) -> ScenePlan:
    picks = rng.choice(len(names), size=n)  # with replacement, as VGN
    half = PILE_XY_HALF * workspace_side(sim)
    plan = ScenePlan([names[i] for i in picks], [], [], [])
    for _ in range(n):
        plan.quat.append(random_quat(rng))
        plan.xy.append(uniform_xy(sim.bin, rng, half))
        plan.scales.append(float(rng.uniform(*PILE_SCALE)))
    return plan


def sample_packed(sim, names: list[str], rng: np.random.Generator) -> ScenePlan:
    half = PACKED_XY_HALF * workspace_side(sim)
    plan = ScenePlan([], [], [], [])
    for _ in range(PACKED_MAX_ATTEMPTS):
        plan.objects.append(names[int(rng.integers(len(names)))])
        plan.xy.append(uniform_xy(sim.bin, rng, half))
        plan.quat.append(yaw_quat(float(rng.uniform(0.0, 2.0 * math.pi))))
        plan.scales.append(float(rng.uniform(*PACKED_SCALE)))
    return plan


def pile_box(sim):
    """VGN's temporary pile box (WallBoxes) on the workspace centre."""
    s = workspace_side(sim)
    inner = PILE_BOX_OUTER * s - 2 * PILE_BOX_WALL_M
    return walls(inner, inner, PILE_BOX_HEIGHT_M, PILE_BOX_WALL_M, name="pile box")


def outside_square(position, side: float) -> bool:
    """VGN's rule: outside when any coordinate leaves its workspace cube [0, s]^3 (here
    [-s/2, s/2]^2 x [-0.05, s - 0.05], the table 5 cm above the cube's floor)."""
    x, y, z = (float(v) for v in position[:3])
    return abs(x) > side / 2 or abs(y) > side / 2 or z < -VGN_TABLE_HEIGHT_M or z > side - VGN_TABLE_HEIGHT_M
