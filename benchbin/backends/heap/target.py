"""The object a grasp targets, for the stop rule's ``failures_on: same_object`` (benchbin/sim/stop.py).

What an operator watching the robot would name: the object seen at the grasp centre (the first
surface along the ray from the primary camera through it), else the object the closing jaws touch
first, else none (the grasp is on bare table or bin). Geometry on the heap as it is before the
grasp, with each object's own ray caster; nothing is rendered.
"""

from __future__ import annotations

import numpy as np

from ...grasping.judge import first_contacted
from ...types import Grasp3D


def grasp_target(grasp: Grasp3D, objects, camera_pose: np.ndarray, quality) -> str | None:
    """Name of the targeted object among ``objects`` (ObjectStates), or None."""
    eye = camera_pose[:3, 3]
    ray = grasp.center - eye
    norm = float(np.linalg.norm(ray))
    if norm > 0:
        ray = ray / norm
        best = None
        for obj in objects:
            Ti = np.linalg.inv(obj.pose)
            t, _ = obj.asset.raycaster().first_hits((Ti[:3, :3] @ eye + Ti[:3, 3])[None], (Ti[:3, :3] @ ray)[None])
            if np.isfinite(t[0]) and (best is None or t[0] < best[0]):
                best = (float(t[0]), obj.name)
        if best is not None:
            return best[1]
    first = first_contacted(grasp, objects, quality)
    return None if first is None else first[1].name
