"""The params of ``random`` (``RandomConfig``); the policy is ``policy.py``."""

from __future__ import annotations

from pydantic import Field

from benchbin.policy import PolicyConfig


class RandomConfig(PolicyConfig):
    depth_offset_m: list[float] = Field([0.005, 0.04], description="grasp depth below the centre pixel")
