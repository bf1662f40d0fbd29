"""A grasp moved back along its approach until its fingertips clear the table.

Every robot cell knows its table plane. Two users: the backends' ``gripper.clip_to_table`` option
(the cell's controller stops a too-deep approach with the fingertips at ``table_z + table_offset_m``;
off by default: the paper's model judges a grasp as planned, and a grasp planned too deep is its
planner's ``collision``; both execution models apply it before anything else, so the quasi-static
verdict recorded on a dynamic attempt judges the grasp that was executed), and the supervisor, which
plans its candidates for thin objects lying flat at the lowest height the table allows.
"""

from __future__ import annotations

import numpy as np

from ..gripper_geometry import GripperGeometry
from ..types import Grasp3D


def clip_to_table(grasp: Grasp3D, gripper, table_z: float = 0.0) -> tuple[Grasp3D, float]:
    """The grasp moved back along its approach so that its lowest fingertip point ends at
    ``table_z + gripper.table_offset_m``, and the distance moved (0.0 and the grasp itself when it
    already ends above). The approach must point down (``invalid_grasp`` refuses the others)."""
    centers, back = raise_above_table(
        grasp.center[None], grasp.axis[None], grasp.approach, grasp.width_m, gripper, table_z
    )
    if back[0] <= 0:
        return grasp, 0.0
    return Grasp3D(centers[0], grasp.axis, grasp.approach, grasp.width_m), float(back[0])


def raise_above_table(
    centers: np.ndarray, axes: np.ndarray, approach: np.ndarray, width_m: float, gripper, table_z: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Grasps sharing one approach and opening (the supervisor's candidates, or one grasp for
    ``clip_to_table``): (n, 3) centres and closing axes -> the centres moved back along the approach
    until the lowest corner of the finger boxes (``GripperGeometry.lowest_tip_zs``)
    ends at ``table_z + table_offset_m``, and the distance each moved (0 where it already ends
    above; a hair more than needed, so the collision check's strict "<" passes)."""
    centers = np.asarray(centers, dtype=float)
    geometry = GripperGeometry.of(gripper)
    z = np.asarray(approach, dtype=float)
    z = z / np.linalg.norm(z)
    low = geometry.lowest_tip_zs(centers, axes, approach, width_m)  # normalises approach as z is
    need = table_z + geometry.table_offset_m - low
    back = np.where(need > 0, need / -z[2] + 1e-7, 0.0)
    return centers - back[:, None] * z, back
