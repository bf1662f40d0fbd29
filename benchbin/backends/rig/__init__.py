"""The rig backend: a physical robot cell behind ``benchbin rig serve`` (see benchbin/rig)."""

from .backend import RigBackend
from .config import RigConfig

__all__ = ["RigBackend", "RigConfig"]
