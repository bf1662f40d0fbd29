"""The pybullet backend."""

from .backend import PybulletBackend
from .config import PybulletConfig

__all__ = ["PybulletBackend", "PybulletConfig"]
