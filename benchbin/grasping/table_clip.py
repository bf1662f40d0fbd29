"""``gripper.clip_to_table``: the cell stops the approach above the table, as a real robot cell does.

Every robot cell knows its table plane, and its controller would not drive the fingertips into it:
with the option on, a grasp whose fingertips would end below ``table_z + table_offset_m`` is
raised back along its approach until they end exactly there (the jaws then close higher on the
object). Off by default: the paper's model judges the grasp as planned, and a grasp planned too
deep is its planner's ``collision``. Both execution models apply it to the grasp before anything
else, so the quasi-static verdict recorded on a dynamic attempt judges the grasp that was executed.
"""

from __future__ import annotations

from ...grasping.collision import fingertip_lowest_z
from ...types import Grasp3D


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
