"""A SAPIEN parallel-jaw gripper with the YuMi geometry of the protocol's ``gripper:`` spec.

The same gripper as pybullet's (benchbin/backends/pybullet/gripper.py): a palm box and two
prismatic box fingers in one articulation whose root (the palm) the "arm" moves: a PhysX drive to
the world, its force and torque limited to ``approach_force_n``, pulled along the path every step.
The fingers close under a velocity drive limited to the gripper force (constant-force closing) and
hold under a position drive with the same limit. Gravity is off for the gripper (the arm carries it).

Gripper frame: origin at the jaw centre, x = closing axis, z = approach, fingertips
``finger_tip_beyond_m`` past the origin along +z, the palm behind the fingers. Overlap at the start
of an approach is the engine-independent exact test (benchbin.grasping.collision) on the boxes at
their pose: PhysX answers contact queries only after a step.
"""

from __future__ import annotations

import numpy as np

from ...grasping.collision import SweptBoxes, obstacle_collisions, points_in_boxes
from ...gripper_geometry import GripperGeometry
from ..heap.finger_shape import finger_boxes
from ..heap.motion import path_fractions
from .bodies import GRIPPER_GROUPS, pose_to_matrix, to_pose

PARK = np.array([0.0, 0.0, 5.0])
HOLD_STIFFNESS_N_M = 1e4  # fingers held at a position (force-limited to the gripper force)
HOLD_DAMPING_N_S_M = 100.0
CLOSE_DAMPING_N_S_M = 1e4  # closing: a stiff velocity drive, limited to the gripper force


def _box_inertia(mass: float, size) -> list[float]:
    x, y, z = size
    return [mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12]


class Gripper:
    def __init__(self, world, spec, config, pad_half_m: float):
        self.world, self.spec, self.config = world, spec, config
        sapien, physx = world.sapien, world.physx
        geometry = GripperGeometry.of(spec)
        t, b, L = spec.finger_thickness_m, spec.finger_breadth_m, spec.finger_length_m
        px, py, pz = spec.palm_size_m
        mat = world.material
        builder = world.scene.create_articulation_builder()
        palm = builder.create_link_builder()
        palm.set_name("palm")
        palm_centre = sapien.Pose([0.0, 0.0, geometry.palm_center_z])
        palm.add_box_collision(palm_centre, [px / 2, py / 2, pz / 2], mat)
        palm.set_mass_and_inertia(config.palm_mass_kg, palm_centre, _box_inertia(config.palm_mass_kg, (px, py, pz)))
        palm.collision_groups = list(GRIPPER_GROUPS)
        x0 = spec.max_width_m / 2 + t / 2
        finger_z = geometry.finger_center_z
        for i, sign in enumerate((-1.0, 1.0)):  # finger 0 at -x closes along +x, finger 1 at +x along -x
            finger = builder.create_link_builder(palm)
            finger.set_name(f"finger{i}")
            for half, centre in finger_boxes(spec, config, pad_half_m, int(-sign)):  # link frame: the gripper's axes
                finger.add_box_collision(sapien.Pose(list(centre)), list(half), mat)
            finger.set_mass_and_inertia(
                config.finger_mass_kg, sapien.Pose(), _box_inertia(config.finger_mass_kg, (t, b, L))
            )
            finger.collision_groups = list(GRIPPER_GROUPS)
            axis = [1.0, 0.0, 0.0, 0.0] if sign < 0 else [0.0, 0.0, 0.0, 1.0]  # joint x: toward the centre
            finger.set_joint_name(f"finger{i}")
            finger.set_joint_properties(
                "prismatic",
                [[0.0, spec.max_width_m / 2]],
                sapien.Pose([sign * x0, 0.0, finger_z], axis),
                sapien.Pose([0.0, 0.0, 0.0], axis),
            )
        self.articulation = builder.build(fix_root_link=False)
        links = self.articulation.get_links()
        self.palm = links[0]
        self.fingers = {links[1]: 0, links[2]: 1}
        self.joints = self.articulation.get_active_joints()
        for link in links:
            link.disable_gravity = True
        self.articulation.set_solver_position_iterations(world._iterations)
        self.articulation.set_solver_velocity_iterations(config.solver_velocity_iterations)
        world.articulations.append(self.articulation)
        self.arm = physx.PhysxDriveComponent(self.palm)  # parent None: the world
        k, d, f = config.arm_stiffness_n_m, config.arm_damping_n_s_m, config.approach_force_n
        for axis in ("x", "y", "z"):
            getattr(self.arm, f"set_drive_property_{axis}")(k, d, f)
        self.arm.set_drive_property_slerp(k, d, f)
        self.palm.entity.add_component(self.arm)
        self._T = np.eye(4)
        self._opening = spec.max_width_m
        self.park()

    # -- pose control -----------------------------------------------------------------------------
    def _hold(self, T: np.ndarray, velocity=(0.0, 0.0, 0.0)) -> None:
        self.arm.set_drive_target(to_pose(self.world.sapien, T))
        self.arm.set_drive_velocity_target([float(v) for v in velocity], [0.0, 0.0, 0.0])

    def place(self, T: np.ndarray, opening: float) -> None:
        """Teleport to pose T (world_T_gripper), jaws open to ``opening``, at rest."""
        art = self.articulation
        art.set_root_pose(to_pose(self.world.sapien, T))
        art.set_root_linear_velocity([0.0, 0.0, 0.0])
        art.set_root_angular_velocity([0.0, 0.0, 0.0])
        q0 = max(0.0, (self.spec.max_width_m - opening) / 2.0)
        art.set_qpos(np.array([q0, q0], dtype=np.float32))
        art.set_qvel(np.zeros(2, dtype=np.float32))
        self.hold_fingers(q0)
        self._T = T.copy()
        self._opening = self.spec.max_width_m - 2 * q0
        self._hold(T)

    def park(self) -> None:
        T = np.eye(4)
        T[:3, 3] = PARK
        self.place(T, self.spec.max_width_m)

    def hold_fingers(self, q: float) -> None:
        for j in self.joints:
            j.set_drive_properties(HOLD_STIFFNESS_N_M, HOLD_DAMPING_N_S_M, self.spec.force_n)
            j.set_drive_target(float(q))
            j.set_drive_velocity_target(0.0)

    def close_fingers(self) -> None:
        v = self.config.close_speed_m_s / 2
        for j in self.joints:
            j.set_drive_properties(0.0, CLOSE_DAMPING_N_S_M, self.spec.force_n)
            j.set_drive_velocity_target(v)

    def move_linear(self, start: np.ndarray, end: np.ndarray, speed: float, settle_steps: int = 12) -> None:
        """Move the palm target along a line at up to ``speed`` under the arm's acceleration limit
        (benchbin/backends/heap/motion.py, the profile pybullet's gripper follows), the drive's
        velocity target following the profile, then hold the end for ``settle_steps`` so the palm,
        which lags the target under the arm's force limit, arrives."""
        dt = self.config.time_step_s
        fractions = path_fractions(float(np.linalg.norm(end - start)), speed, self.config.arm_accel_m_s2, dt)
        T = self._T.copy()
        previous = 0.0
        for f in fractions:
            T[:3, 3] = start + (end - start) * f
            self._hold(T, (end - start) * ((f - previous) / dt))
            previous = f
            self.world.step()
        self._hold(T)
        self.world.step(settle_steps)
        self._T = T

    # -- sensing ----------------------------------------------------------------------------------
    def pose(self) -> np.ndarray:
        return pose_to_matrix(self.palm.entity.get_pose())

    def finger_state(self) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.asarray(self.articulation.get_qpos(), dtype=float),
            np.asarray(self.articulation.get_qvel(), dtype=float),
        )

    def gap(self) -> float:
        q, _ = self.finger_state()
        return float(self.spec.max_width_m - q.sum())

    def touching(self) -> dict[int, set[int]]:
        """Heap bodies in contact with the fingers: {body key: {finger index}}."""
        out: dict[int, set[int]] = {}
        tol = self.config.touch_distance_m + 2 * self.config.rest_offset_m  # shapes rest that far apart
        for contact in self.world.contacts():
            a, b = contact.bodies
            for finger, other in ((a, b), (b, a)):
                i = self.fingers.get(finger)
                key = self.world.key_of(other) if i is not None else None
                if key is not None and any(float(pt.separation) < tol for pt in contact.points):
                    out.setdefault(key, set()).add(i)
        return out

    def overlaps(self, margin: float = 0.0) -> list:
        """Heap bodies (keys), "table" and bin walls (their names) the open gripper penetrates by more
        than ``margin`` where it was placed."""
        boxes = GripperGeometry.of(self.spec).swept_boxes(self._opening, 0.0)
        g_T_w = np.linalg.inv(self._T)
        hits = []
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        lowest = min(
            float(((boxes.centers[i] + corners * boxes.halves[i]) @ self._T[:3, :3].T + self._T[:3, 3])[:, 2].min())
            for i in range(len(boxes.centers))
        )
        if lowest < -margin:
            hits.append("table")
        reach = np.linalg.norm(boxes.halves, axis=1).max() + np.linalg.norm(boxes.centers, axis=1).max()
        for key in self.world.bodies:
            asset = self.world.posed_asset(key)  # an articulated body at its joint values now
            T = g_T_w @ self.world.pose(key)
            if np.linalg.norm(T[:3, 3]) > reach + asset.bounding_radius:
                continue
            pts = asset.surface_points() @ T[:3, :3].T + T[:3, 3]
            if points_in_boxes(pts, boxes, margin):
                hits.append(key)
        inner = np.maximum(boxes.halves - margin, 0.0)  # sim.bin's walls: penetrated by more than margin
        hits += obstacle_collisions(self._T, SweptBoxes(boxes.centers, inner), self.world.static_boxes.values())
        return hits
