"""The protocol sections of the cell: the backend that executes, the gripper, the stop rule, the
robot's timing and the policies that choose the grasps."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from .strict import Strict


class BackendSpec(Strict):
    name: str = "pybullet"
    execution: Literal["dynamic", "quasi_static"] = "dynamic"
    params: dict[str, Any] = Field(default_factory=dict, description="backend-specific settings")


class StopSpec(Strict):
    consecutive_failures: int = Field(5, gt=0)
    max_attempts: int = Field(50, gt=0, description="the POMDP's time horizon T")
    no_grasp: Literal["attempt", "end"] | None = Field(
        None,
        description="a call that returns no grasp: 'attempt' (unset: recorded, counted apart from executed "
        "grasps, and a failure toward consecutive_failures) or 'end' (recorded the same way, then the trial "
        "ends with stop reason 'no_grasp', as a VGN/GIGA clutter-removal round does)",
    )
    failures_on: Literal["same_object", "any"] = Field(
        "same_object",
        description="how consecutive_failures counts: 'same_object' (the paper: the failures since "
        "the last success, per target object; the trial ends when one object has that many) or 'any' (that many "
        "failed attempts in a row, whatever they target: protocol version 1's default, and VGN's); see "
        "benchbin/sim/stop.py",
    )


class TimingSpec(Strict):
    robot_cycle_s: float = Field(7.2, ge=0, description="robot motion time per attempt (7.2 s is what Table 2 implies)")
    plan_timeout_s: float | None = Field(
        None,
        gt=0,
        description="longest a policy's plan may take; a slower plan is a policy_error attempt "
        "(None: no limit; see benchbin/run/timeout.py)",
    )


class GripperSpec(Strict):
    """ABB YuMi parallel-jaw gripper (``yumi_metal_spline``)."""

    max_width_m: float = Field(0.05, gt=0)
    min_width_m: float = Field(0.0, ge=0)
    finger_thickness_m: float = Field(0.02, gt=0, description="along the closing axis")
    finger_breadth_m: float = Field(0.033, gt=0, description="across the closing axis")
    finger_length_m: float = Field(0.087, gt=0, description="along the approach")
    palm_size_m: list[float] = [0.09, 0.075, 0.03]
    force_n: float = Field(20.0, gt=0)
    approach_m: float = Field(0.1, gt=0, description="linear approach length")
    approach_step_m: float = Field(0.005, gt=0)
    table_offset_m: float = Field(0.005, ge=0, description="fingertips must stay this far above the table")
    finger_tip_beyond_m: float = Field(
        0.01,
        ge=0,
        description="fingertips reach this far past the grasp centre: 0.01 puts the finger under "
        "the whole of the model's 20 mm pad (the paper's finger radius 0.01 m; 0.005 in protocol version 1, "
        "which the shipped models' protocols are)",
    )
    speed_m_s: float = Field(0.5, gt=0)
    lift_m: float = Field(0.15, gt=0)
    hold_s: float = Field(0.1, ge=0)
    clip_to_table: bool | None = Field(
        None,
        description="the cell stops the approach above the table: a grasp whose fingertips would "
        "end below table + table_offset_m is raised along its approach until they end there (simulator "
        "backends; off/null by default, the paper's model judges the grasp as planned)",
    )


class PolicyEntry(Strict):
    name: str
    label: str | None = Field(None, description="name in results; defaults to the policy name")
    params: dict[str, Any] = Field(default_factory=dict)

    @property
    def key(self) -> str:
        return self.label or self.name
