"""Grasps no gripper can execute: refused before any engine moves (``invalid_grasp``)."""

from __future__ import annotations

import numpy as np

from ...types import Grasp3D


def invalid_grasp(g: Grasp3D, gripper) -> str | None:
    """Why the gripper (a protocol ``gripper:`` spec) cannot execute ``g``, or None."""
    vals = np.concatenate([g.center, g.axis, g.approach, [g.width_m]])
    if not np.isfinite(vals).all():
        return "grasp has NaN or infinite values"
    if g.width_m > gripper.max_width_m + 1e-9 or g.width_m < gripper.min_width_m:
        return f"width {g.width_m:.4f} m outside the gripper's [{gripper.min_width_m}, {gripper.max_width_m}] m"
    if np.linalg.norm(g.axis) < 1e-9 or np.linalg.norm(g.approach) < 1e-9:
        return "zero-length grasp axis or approach"
    if g.approach[2] >= 0:
        return "approach does not point down toward the table"
    return None
