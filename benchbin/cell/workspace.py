"""The workspace box: the region of the robot frame a grasp's motion must stay in.

A grasp moves through three waypoints: the approach start (``approach_m`` before the grasp along
its approach), the grasp centre, and the lift top (``lift_m`` above the centre, robot z up). The
client refuses a grasp with any waypoint outside the protocol's box before sending it, and the
server refuses one outside its own box before its driver moves.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..errors import InputError


class WorkspaceBox(BaseModel):
    """An axis-aligned box in the robot frame, metres: ``low`` and ``high`` corners."""

    model_config = ConfigDict(extra="forbid")

    low: list[float] = Field(min_length=3, max_length=3)
    high: list[float] = Field(min_length=3, max_length=3)

    @model_validator(mode="after")
    def _ordered(self):
        if not all(np.isfinite(self.low + self.high)):
            raise ValueError("corners must be finite")
        if any(lo >= hi for lo, hi in zip(self.low, self.high)):
            raise ValueError(f"low {self.low} must be below high {self.high} on every axis")
        return self

    def outside(self, point) -> str | None:
        """None when ``point`` is inside; else which coordinate leaves the box, and how."""
        p = np.asarray(point, dtype=float)
        for i, axis in enumerate("xyz"):
            if p[i] < self.low[i]:
                return f"{axis} {p[i]:.4f} < {self.low[i]:.4f}"
            if p[i] > self.high[i]:
                return f"{axis} {p[i]:.4f} > {self.high[i]:.4f}"
        return None

    def describe(self) -> str:
        lo, hi = self.low, self.high
        return f"x [{lo[0]:.3f}, {hi[0]:.3f}], y [{lo[1]:.3f}, {hi[1]:.3f}], z [{lo[2]:.3f}, {hi[2]:.3f}] m"

    def check_motion(self, center, approach, approach_m: float, lift_m: float) -> str | None:
        """None when every waypoint of the grasp is inside; else a sentence naming the first that is not."""
        c = np.asarray(center, dtype=float)
        a = np.asarray(approach, dtype=float)
        n = float(np.linalg.norm(a))
        a = a / n if n > 0 else a
        for name, p in (
            ("approach start", c - a * approach_m),
            ("grasp centre", c),
            ("lift top", c + np.array([0.0, 0.0, lift_m])),
        ):
            why = self.outside(p)
            if why:
                return (
                    f"{name} ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m is outside the workspace box "
                    f"({self.describe()}): {why}"
                )
        return None


BELOW_TABLE_M = 0.05  # policies put the jaw centre up to 4 cm past the surface they see


def default_box(protocol) -> WorkspaceBox:
    """The box a protocol implies: the sim's workspace W plus 0.1 m (objects reach past their
    centres) around the origin; from 5 cm below the table plane (the depths policies sample reach
    that far on flat objects; the simulator judges such grasps as table collisions) up to the drop
    height plus the approach and the lift plus 5 cm. With the defaults: x, y in [-0.3, 0.3] m,
    z in [-0.05, 0.5] m. A real cell sets its own."""
    half = round(protocol.sim.workspace_radius_m + 0.1, 6)
    top = round(protocol.sim.drop_height_m + protocol.gripper.approach_m + protocol.gripper.lift_m + 0.05, 6)
    return WorkspaceBox(low=[-half, -half, -BELOW_TABLE_M], high=[half, half, top])


def parse_box(text: str, where: str = "--workspace") -> WorkspaceBox:
    """``"x0,y0,z0,x1,y1,z1"`` (metres) to a box, or InputError naming ``where``."""
    try:
        vals = [float(t) for t in text.split(",")]
    except ValueError:
        raise InputError(f"{where}: expected six numbers x0,y0,z0,x1,y1,z1 (metres), got {text!r}") from None
    if len(vals) != 6:
        raise InputError(f"{where}: expected six numbers x0,y0,z0,x1,y1,z1 (metres), got {len(vals)}")
    try:
        return WorkspaceBox(low=vals[:3], high=vals[3:])
    except ValueError as exc:
        from ..errors import first_validation_problem

        raise InputError(f"{where}: {first_validation_problem(exc)}") from None
