"""``random``: a uniformly random grasp over the pixels above the table; q uniform in [0, 1]."""

from __future__ import annotations

from benchbin.policy import Policy
from benchbin.types import Grasp2D, GraspPlan, Observation
from benchbin.vision.depth import fill_holes
from benchbin.vision.table import heap_mask

from .config import RandomConfig


class RandomPolicy(Policy):
    name = "random"
    Config = RandomConfig

    def plan(self, obs: Observation) -> GraspPlan | None:
        depth = fill_holes(obs.depth)
        mask = heap_mask(depth, obs.intrinsics, obs.segmask, self.rng)
        vv, uu = mask.nonzero()
        if len(vv) == 0:
            self.last_failure = "no pixels above the table"
            return None
        k = int(self.rng.integers(len(vv)))
        u, v = int(uu[k]), int(vv[k])
        z = float(depth[v, u]) + float(self.rng.uniform(*self.config.depth_offset_m))
        angle = float(self.rng.uniform(0.0, 3.141592653589793))
        grasp = Grasp2D((float(u), float(v)), angle, z, self.gripper.max_width_m)
        return GraspPlan(grasp, float(self.rng.random()))
