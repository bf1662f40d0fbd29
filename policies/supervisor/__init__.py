"""``supervisor``: the algorithmic supervisor of Dex-Net 2.1 (full-state policy).

It transforms every heap object's database grasps to the object's current pose, keeps those the
4-DOF action can execute (jaw axis within ``max_axis_tilt_deg`` of the image plane; approach along
the camera's optical axis), and returns one uniformly at random among those the quasi-static model
(collision-free approach and robust epsilon > delta at the episode's friction) accepts. Candidates
are judged in random order and the first accepted one is returned, which is the same distribution
at a fraction of the cost. With probability ``noise_eps`` it instead returns a random executable
database grasp (the paper's noise injection). q = robust epsilon / the largest robust epsilon in
the heap's database entries.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from benchbin.grasping.database import DatabaseConfig, load_or_build
from benchbin.grasping.judge import judge_grasp
from benchbin.policy import Policy, PolicyConfig
from benchbin.types import Grasp3D, GraspPlan, Observation


class SupervisorConfig(PolicyConfig):
    noise_eps: float = Field(0.0, ge=0, le=1, description="probability of a random database grasp")
    max_axis_tilt_deg: float = Field(15.0, ge=0, le=90, description="jaw axis vs the image plane")
    max_candidates: int = Field(300, gt=0, description="judge at most this many before giving up")


class SupervisorPolicy(Policy):
    name = "supervisor"
    Config = SupervisorConfig
    needs_state = True

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self.db_config = DatabaseConfig(sampler=self.context.sampler, quality=self.context.quality,
                                        width_m=self.gripper.max_width_m)
        self._dbs: dict = {}

    def _db(self, asset):
        if asset.name not in self._dbs:
            self._dbs[asset.name] = load_or_build(asset, self.db_config)
        return self._dbs[asset.name]

    def candidates(self, state) -> list[tuple[Grasp3D, float, str]]:
        """Executable database grasps of every heap object at its current pose."""
        z = state.camera_pose[:3, 2]
        max_dot = np.sin(np.radians(self.config.max_axis_tilt_deg))
        out = []
        for obj in state.objects:
            db = self._db(obj.asset)
            if len(db) == 0:
                continue
            R, t = obj.pose[:3, :3], obj.pose[:3, 3]
            centers = db.centers @ R.T + t
            axes = db.axes @ R.T
            ok = np.abs(axes @ z) <= max_dot
            for c, a, r in zip(centers[ok], axes[ok], db.robust_epsilon[ok]):
                a = a - (a @ z) * z
                out.append((Grasp3D(c, a / np.linalg.norm(a), z.copy(), self.gripper.max_width_m), float(r), obj.name))
        return out

    def plan(self, obs: Observation) -> GraspPlan | None:
        state = obs.state
        if state is None:
            self.last_failure = "the supervisor needs full simulator state"
            return None
        cands = self.candidates(state)
        if not cands:
            self.last_failure = "no executable database grasp on any object"
            return None
        q_scale = max(max(r for _, r, _ in cands), 1e-12)
        if self.rng.random() < self.config.noise_eps:
            g, r, name = cands[int(self.rng.integers(len(cands)))]
            return GraspPlan(g.project(obs.intrinsics, state.camera_pose), float(np.clip(r / q_scale, 0, 1)),
                             info={"object": name, "random": True})
        ctx = self.context
        order = self.rng.permutation(len(cands))[: self.config.max_candidates]
        for k in order:
            g, _, name = cands[k]
            j = judge_grasp(g, state.objects, state.friction, ctx.gripper, ctx.quality, state.table_z)
            if j.success:
                return GraspPlan(g.project(obs.intrinsics, state.camera_pose),
                                 float(np.clip(j.robust_epsilon / q_scale, 0, 1)),
                                 info={"object": name, "robust_epsilon": j.robust_epsilon, "judged": int(k)})
        self.last_failure = f"none of {len(order)} executable database grasps passes the quasi-static model"
        return None
