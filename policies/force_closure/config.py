"""The params of ``force-closure`` (``ForceClosureConfig``); the policy is ``policy.py``."""

from __future__ import annotations

from benchbin.grasping.image_antipodal import AntipodalConfig


class ForceClosureConfig(AntipodalConfig):
    pass
