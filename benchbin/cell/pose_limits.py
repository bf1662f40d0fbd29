"""The pose check: which grasp orientations and openings may reach a cell's arm.

Both sides run the same check. The rig client runs it before sending a grasp. The server runs it
before any motion, with its own limits. A grasp passes when:

- ``axis`` (the closing direction) and ``approach`` (from the gripper into the scene) are finite
  and non-zero;
- on the server, both are unit vectors within ``UNIT_TOL`` (the client normalises them first);
- they are orthogonal within ``ORTHO_TOL`` (the |cosine| between them);
- ``approach`` lies within ``max_tilt_deg`` of the robot frame's −z, so the gripper comes from
  above and never from below or the side (45° by default, set per cell);
- ``width_m`` lies in the cell's gripper range ``[min_width_m, max_width_m]``.

A failed check names the field and its value. The workspace box (``workspace.py``) checks where
the grasp goes; this module checks how it is held.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

UNIT_TOL = 1e-3  # | |v| - 1 | a unit vector may carry on the wire
ORTHO_TOL = 0.02  # |cos| between axis and approach (about 1.1 degrees from perpendicular)
DEFAULT_MAX_TILT_DEG = 45.0


class PoseLimits(BaseModel):
    """A cell's limits on grasp orientation and opening (``rig serve --max-tilt-deg``,
    ``--gripper-width-m``; the client's from ``backend.params`` and the protocol's gripper)."""

    model_config = ConfigDict(extra="forbid")

    max_tilt_deg: float = Field(
        DEFAULT_MAX_TILT_DEG, gt=0, le=90, description="largest angle between the approach and the robot frame's -z"
    )
    min_width_m: float = Field(0.0, ge=0, description="smallest jaw opening the gripper can be sent")
    max_width_m: float = Field(gt=0, description="largest jaw opening the gripper can be sent")

    @model_validator(mode="after")
    def _ordered(self):
        if not self.min_width_m < self.max_width_m:
            raise ValueError(f"min_width_m {self.min_width_m} must be below max_width_m {self.max_width_m}")
        return self

    def describe(self) -> str:
        return (
            f"approach within {self.max_tilt_deg:g} deg of -z, opening "
            f"[{self.min_width_m * 1000:.0f}, {self.max_width_m * 1000:.0f}] mm"
        )


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(x):.4g}" for x in v) + ")"


def unit_or_problem(v, field: str) -> tuple[np.ndarray | None, str | None]:
    """``v`` normalised, or (None, why) when it is not finite or is (nearly) zero."""
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all():
        return None, f"{field} {list(np.asarray(v).reshape(-1))} must be three finite numbers"
    n = float(np.linalg.norm(a))
    if n < 1e-9:
        return None, f"{field} {_fmt(a)} is zero: it has no direction"
    return a / n, None


def check_grasp_pose(
    axis, approach, width_m: float, limits: PoseLimits, require_unit: bool, prefix: str = "grasp."
) -> str | None:
    """None when the grasp may move the arm; else one sentence naming the field and its value.
    ``require_unit``: the server refuses vectors that are not unit length (the client sends
    normalised ones); the client normalises what its policy gave."""
    vecs = {}
    for name, v in (("axis", axis), ("approach", approach)):
        field = prefix + name
        u, why = unit_or_problem(v, field)
        if why:
            return why
        n = float(np.linalg.norm(np.asarray(v, dtype=float)))
        if require_unit and abs(n - 1.0) > UNIT_TOL:
            return f"{field} {_fmt(v)} has length {n:.6g}; send a unit vector (within {UNIT_TOL:g})"
        vecs[name] = u
    cos = float(vecs["axis"] @ vecs["approach"])
    if abs(cos) > ORTHO_TOL:
        angle = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
        return (
            f"{prefix}axis {_fmt(axis)} and {prefix}approach {_fmt(approach)} are {angle:.1f} deg apart; "
            f"they must be perpendicular (|cos| <= {ORTHO_TOL:g})"
        )
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, -float(vecs["approach"][2])))))
    if tilt > limits.max_tilt_deg + 1e-9:
        return (
            f"{prefix}approach {_fmt(approach)} is {tilt:.1f} deg from the robot frame's -z; this cell allows "
            f"at most {limits.max_tilt_deg:g} deg (grasps come from above)"
        )
    w = float(width_m)
    if not math.isfinite(w) or not limits.min_width_m <= w <= limits.max_width_m:
        return (
            f"{prefix}width_m {w:.4g} is outside the gripper's range [{limits.min_width_m:.4g}, "
            f"{limits.max_width_m:.4g}] m"
        )
    return None


def parse_width_range(text: str, where: str = "--gripper-width-m") -> tuple[float, float]:
    """``"LO,HI"`` (metres) to a pair, or InputError naming ``where``."""
    from ..errors import InputError

    try:
        vals = [float(t) for t in text.split(",")]
    except ValueError:
        raise InputError(f"{where}: expected two numbers LO,HI (metres), got {text!r}") from None
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals) or not 0 <= vals[0] < vals[1]:
        raise InputError(f"{where}: expected 0 <= LO < HI (metres), got {text!r}")
    return vals[0], vals[1]
