"""Gripper collision along the linear approach, independent of any physics engine.

The open jaws (YuMi finger boxes at the grasp's opening) and the palm move along the approach axis
from ``approach_m`` before the grasp pose to it. The volume a box sweeps along its own axis is a
longer box, so the check is exact and continuous (no 5 mm stepping): an object collides when one of
its surface probes (vertices plus area-uniform samples) lies inside a swept box; the table
collides when a fingertip ends below the table plus ``table_offset_m``; a static box (a bin wall)
collides when a swept box intersects it (oriented-box separating-axis test, exact).
"""

from __future__ import annotations

import numpy as np

from ..gripper_geometry import GripperGeometry, SweptBoxes


def points_in_boxes(points_g: np.ndarray, boxes: SweptBoxes, margin: float = 0.0) -> bool:
    # most probes are far from the gripper: keep those inside the boxes' common bounding box first
    lo = (boxes.centers - boxes.halves).min(axis=0) - margin
    hi = (boxes.centers + boxes.halves).max(axis=0) + margin
    near = points_g[((points_g > lo) & (points_g < hi)).all(axis=1)]
    if len(near) == 0:
        return False
    d = np.abs(near[:, None, :] - boxes.centers[None]) - boxes.halves[None] + margin
    return bool((d < 0).all(axis=2).any())


def boxes_overlap(
    c_a: np.ndarray, R_a: np.ndarray, h_a: np.ndarray, c_b: np.ndarray, R_b: np.ndarray, h_b: np.ndarray
) -> bool:
    """Do two oriented boxes (centre, rotation whose columns are the box axes, half extents)
    intersect? Separating-axis test over the 15 candidate axes: exact."""
    axes = [R_a[:, i] for i in range(3)] + [R_b[:, i] for i in range(3)]
    axes += [np.cross(R_a[:, i], R_b[:, j]) for i in range(3) for j in range(3)]
    d = c_b - c_a
    for L in axes:
        n = np.linalg.norm(L)
        if n < 1e-9:
            continue  # parallel edges: covered by the face axes
        L = L / n
        ra = np.abs(R_a.T @ L) @ h_a
        rb = np.abs(R_b.T @ L) @ h_b
        if abs(float(d @ L)) > ra + rb:
            return False
    return True


def obstacle_collisions(frame: np.ndarray, boxes: SweptBoxes, obstacles) -> list[str]:
    """Names of the static boxes (benchbin.sim.bins.WallBox: bin walls) a swept box meets."""
    hits = []
    R_g = frame[:3, :3]
    for ob in obstacles:
        T = ob.pose()
        for c, h in zip(boxes.centers, boxes.halves):
            if boxes_overlap(R_g @ c + frame[:3, 3], R_g, h, T[:3, 3], T[:3, :3], ob.half):
                hits.append(ob.name)
                break
    return hits


def approach_collisions(
    frame: np.ndarray, opening: float, gripper, objects, table_z: float = 0.0, obstacles=()
) -> list[str]:
    """Names of what the gripper (a GripperGeometry, or the protocol's gripper section) hits on its
    way to ``frame`` (world_T_gripper): objects are ObjectStates (pose + asset); "table" when the
    fingertips end too low; static ``obstacles`` (WallBoxes, named "bin wall +x" and so on) when a
    swept finger or palm box meets one."""
    geometry = GripperGeometry.of(gripper)
    hits = []
    if geometry.lowest_tip_z(frame, opening) < table_z + geometry.table_offset_m:
        hits.append("table")
    boxes = geometry.swept_boxes(opening)
    hits += obstacle_collisions(frame, boxes, obstacles)
    g_T_w = np.linalg.inv(frame)
    reach = np.linalg.norm(boxes.halves, axis=1).max() + np.linalg.norm(boxes.centers, axis=1).max()
    for obj in objects:
        T = g_T_w @ obj.pose
        if np.linalg.norm(T[:3, 3]) > reach + obj.asset.bounding_radius:
            continue  # too far to touch
        pts = obj.asset.surface_points() @ T[:3, :3].T + T[:3, 3]
        if points_in_boxes(pts, boxes):
            hits.append(obj.name)
    return hits
