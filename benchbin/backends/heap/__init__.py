"""What every simulated heap backend shares, whatever its engine: the episode (drops, settling,
re-drops, Embree depth with the noise model, full state), both execution models' procedures and the
settings they read. An engine supplies a world and a gripper (``engine.py`` says what they must do)."""

from .backend import HeapBackend
from .config import HeapSimConfig

__all__ = ["HeapBackend", "HeapSimConfig"]
