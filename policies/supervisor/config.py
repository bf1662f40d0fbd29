"""The params of ``supervisor`` (``SupervisorConfig``); the policy is ``policy.py``."""

from __future__ import annotations

from pydantic import Field

from benchbin.policy import PolicyConfig


class SupervisorConfig(PolicyConfig):
    noise_eps: float = Field(0.0, ge=0, le=1, description="probability of a random (unjudged) candidate")
    max_axis_tilt_deg: float = Field(15.0, ge=0, le=90, description="database grasps: jaw axis vs the image plane")
    pose_grasps: int = Field(
        100, ge=0, description="4-DOF grasps sampled per object for its current pose (0: database only)"
    )
    pose_cache_deg: float = Field(2.0, ge=0, description="reuse an object's pose grasps until it turns this much")
    max_candidates: int = Field(400, gt=0, description="judge at most this many before giving up")
    raise_to_table: bool = Field(
        True,
        description="a candidate whose fingertips would end below the table plus gripper.table_offset_m "
        "(a thin object lying flat) is raised along its approach until they clear it, and judged as raised",
    )
