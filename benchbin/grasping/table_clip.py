"""A grasp moved back along its approach until its fingertips clear the table.

Every robot cell knows its table plane. Two users: the backends' ``gripper.clip_to_table`` option
(the cell's controller stops a too-deep approach with the fingertips at ``table_z + table_offset_m``;
off by default: the paper's model judges a grasp as planned, and a grasp planned too deep is its
planner's ``collision``; both execution models apply it before anything else, so the quasi-static
verdict recorded on a dynamic attempt judges the grasp that was executed), and the supervisor, which
plans its candidates for thin objects lying flat at the lowest height the table allows.
"""

from __future__ import annotations

from ..types import Grasp3D
from .collision import fingertip_lowest_z


def clip_to_table(grasp: Grasp3D, gripper, table_z: float = 0.0) -> tuple[Grasp3D, float]:
    """The grasp moved back along its approach so that its lowest fingertip point ends at
    ``table_z + gripper.table_offset_m``, and the distance moved (0.0 and the grasp itself when it
    already ends above). The approach must point down (``invalid_grasp`` refuses the others)."""
    frame = grasp.frame()
    low = fingertip_lowest_z(frame, gripper, grasp.width_m, gripper.finger_tip_beyond_m)
    need = table_z + gripper.table_offset_m - low
    if need <= 0:
        return grasp, 0.0
    down = -float(frame[2, 2])  # how fast z falls per metre along the approach
    back = need / down + 1e-7  # a hair more, so the collision check's strict "<" passes
    return Grasp3D(grasp.center - frame[:3, 2] * back, grasp.axis, grasp.approach, grasp.width_m), back
