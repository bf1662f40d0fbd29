"""Embree scenes (``embreex``), and whether this process has made one.

Embree 4 builds its scenes on a TBB thread pool, and TBB does not survive ``fork()``: a forked child
that builds a scene after its parent has used Embree can wait forever for pool threads it does not
have. Every scene is made here, so that the local executor (benchbin/run/executor.py) forks worker
processes only from a process that has not used Embree yet, and starts them from a fresh
forkserver otherwise.
"""

from __future__ import annotations

_USED = False


def new_scene():
    """A new, empty Embree scene."""
    global _USED
    from embreex import rtcore_scene as rtcs

    _USED = True
    return rtcs.EmbreeScene()


def used() -> bool:
    """Whether this process has made an Embree scene (so its TBB pool may be running)."""
    return _USED
