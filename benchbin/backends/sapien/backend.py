"""The SAPIEN heap simulator: the shared heap episode (benchbin/backends/heap) in SAPIEN 3's CPU
PhysX. The same heaps as pybullet's from the same heap spec (objects, drop poses, friction, camera),
the same Embree depth and noise, the same execution procedures; only the physics differ."""

from __future__ import annotations

from ..base import BackendInfo
from ..heap import HeapBackend
from ..heap.backend import embree_renderer
from .config import SapienConfig
from ..heap.finger_shape import pad_half_size
from .gripper import Gripper
from .require import require_sapien
from .world import World


class SapienBackend(HeapBackend):
    """``execution: dynamic``: a SAPIEN YuMi gripper approaches, closes at 20 N and lifts, with
    pybullet's success rule. ``execution: quasi_static``: the paper's wrench-space test."""

    Config = SapienConfig

    @classmethod
    def check_available(cls) -> None:
        require_sapien()

    def __init__(self, protocol, config: SapienConfig):
        super().__init__(protocol, config, World(config))

    def make_gripper(self) -> Gripper:
        return Gripper(
            self.world, self.protocol.gripper, self.config, pad_half_size(self.config, self.protocol.quality)
        )

    def info(self) -> BackendInfo:
        sapien = require_sapien()
        return BackendInfo(
            name="sapien",
            engine=f"PhysX {sapien.physx.version()} CPU (SAPIEN)",
            version=sapien.__version__,
            renderer=embree_renderer(),
            execution=self.execution,
            params=self.config.model_dump(),
        )
