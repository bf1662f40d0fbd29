"""``force-closure``: the paper's image-based baseline (Table 2 "Force Closure").

Edge pixels from the depth gradient, pairs whose normals lie inside each other's friction cones
(mu = 0.8) within the gripper width, one chosen uniformly at random. q is its normalised
antipodality, so AP is defined but carries little information.
"""

from __future__ import annotations

from benchbin.grasping.image_antipodal import sample_antipodal, to_grasp
from benchbin.policy import Policy
from benchbin.types import GraspPlan, Observation
from benchbin.vision.depth import fill_holes
from benchbin.vision.table import heap_mask

from .config import ForceClosureConfig


class ForceClosurePolicy(Policy):
    name = "force-closure"
    Config = ForceClosureConfig

    def plan(self, obs: Observation) -> GraspPlan | None:
        depth = fill_holes(obs.depth)
        mask = heap_mask(depth, obs.intrinsics, obs.segmask, self.rng)
        cands = sample_antipodal(depth, mask, obs.intrinsics, self.gripper.max_width_m, self.config, self.rng)
        if len(cands) == 0:
            self.last_failure = "no antipodal edge pair in the image"
            return None
        k = int(self.rng.integers(len(cands)))
        grasp = to_grasp(cands, k, depth, self.gripper.max_width_m, self.config, self.rng)
        shown = {"center_px": cands.center, "angle_rad": cands.angle, "q": cands.antipodality}  # for replays
        return GraspPlan(grasp, float(cands.antipodality[k]), info={"n_candidates": len(cands), "candidates": shown})
