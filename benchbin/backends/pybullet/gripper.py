"""A simulated parallel-jaw gripper with the YuMi geometry: a palm and two prismatic box fingers.

Gripper frame: origin at the jaw centre (the grasp centre), x = closing axis, z = approach (into the
scene), fingertips ``finger_tip_beyond_m`` past the origin along +z, the palm behind the fingers.
The palm is held by a fixed constraint that the "arm" moves each step with a force limit; the
fingers close under velocity control limited to the gripper force (constant-force closing). Finger
contacts have friction anchors (``finger_friction_anchor``): without them a grasp the model calls
robust creeps out of the jaws (README, "Fidelity of the dynamic gripper").
"""

from __future__ import annotations

import numpy as np

from ...transforms import matrix_to_quat
from ..heap.finger_shape import finger_boxes
from ..heap.motion import path_fractions
from ...gripper_geometry import GripperGeometry

PARK = np.array([0.0, 0.0, 5.0])


class Gripper:
    def __init__(self, world, spec, config, pad_half_m: float):
        self.world, self.spec, self.config = world, spec, config
        self.pad_half_m = pad_half_m  # the finger pad's half-size (benchbin/backends/heap/finger_shape.py)
        c, p = world.client, world.p
        geometry = GripperGeometry.of(spec)
        t = spec.finger_thickness_m
        px, py, pz = spec.palm_size_m
        self.finger_z = geometry.finger_center_z  # finger centre along the approach
        palm = c.createCollisionShape(
            p.GEOM_BOX, halfExtents=[px / 2, py / 2, pz / 2], collisionFramePosition=[0, 0, geometry.palm_center_z]
        )
        fingers = [self._finger_shape(side) for side in (+1, -1)]
        x0 = spec.max_width_m / 2 + t / 2
        self.uid = c.createMultiBody(
            baseMass=config.palm_mass_kg,
            baseCollisionShapeIndex=palm,
            basePosition=list(PARK),
            linkMasses=[config.finger_mass_kg] * 2,
            linkCollisionShapeIndices=fingers,
            linkVisualShapeIndices=[-1, -1],
            linkPositions=[[-x0, 0, self.finger_z], [x0, 0, self.finger_z]],
            linkOrientations=[[0, 0, 0, 1]] * 2,
            linkInertialFramePositions=[[0, 0, 0]] * 2,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2,
            linkParentIndices=[0, 0],
            linkJointTypes=[p.JOINT_PRISMATIC] * 2,
            linkJointAxis=[[1, 0, 0], [-1, 0, 0]],
        )
        for link in (-1, 0, 1):
            c.changeDynamics(
                self.uid,
                link,
                lateralFriction=world.pair_friction,
                rollingFriction=0.0,
                spinningFriction=0.0,
                restitution=0.0,
                linearDamping=0.0,
                angularDamping=0.0,
            )
        for j in (0, 1):
            # friction anchors: a sticking finger contact stays where it is on both bodies (Coulomb
            # static friction) instead of creeping with Bullet's velocity-level friction
            c.changeDynamics(
                self.uid,
                j,
                jointLowerLimit=0.0,
                jointUpperLimit=spec.max_width_m / 2,
                frictionAnchor=bool(config.finger_friction_anchor),
            )
        self.cid = c.createConstraint(self.uid, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], list(PARK))
        self.park()

    def _finger_shape(self, inward: int) -> int:
        """A finger's collision shape; ``inward``: its closing direction along x."""
        c, p = self.world.client, self.world.p
        boxes = finger_boxes(self.spec, self.config, self.pad_half_m, inward)
        if len(boxes) == 1:  # a flat face: the plain box (a compound of one would collide alike, slower)
            return c.createCollisionShape(p.GEOM_BOX, halfExtents=list(boxes[0][0]))
        return c.createCollisionShapeArray(
            [p.GEOM_BOX] * len(boxes),
            halfExtents=[list(h) for h, _ in boxes],
            collisionFramePositions=[list(o) for _, o in boxes],
        )

    # -- pose control -----------------------------------------------------------------------------
    def _hold(self, position, quat) -> None:
        self.world.client.changeConstraint(
            self.cid,
            jointChildPivot=list(position),
            jointChildFrameOrientation=list(quat),
            maxForce=self.config.approach_force_n,
        )

    def place(self, T: np.ndarray, opening: float) -> None:
        """Teleport to pose T (world_T_gripper), jaws open to ``opening``, at rest."""
        c = self.world.client
        q = matrix_to_quat(T[:3, :3])
        c.resetBasePositionAndOrientation(self.uid, list(T[:3, 3]), list(q))
        c.resetBaseVelocity(self.uid, [0, 0, 0], [0, 0, 0])
        q0 = max(0.0, (self.spec.max_width_m - opening) / 2.0)
        for j in (0, 1):
            c.resetJointState(self.uid, j, q0, 0.0)
        self.hold_fingers(q0)
        self._hold(T[:3, 3], q)
        self.quat = q

    def park(self) -> None:
        T = np.eye(4)
        T[:3, 3] = PARK
        self.place(T, self.spec.max_width_m)

    def hold_fingers(self, q: float) -> None:
        c, p = self.world.client, self.world.p
        c.setJointMotorControlArray(
            self.uid, [0, 1], p.POSITION_CONTROL, targetPositions=[q, q], forces=[self.spec.force_n] * 2
        )

    def close_fingers(self) -> None:
        c, p = self.world.client, self.world.p
        v = self.config.close_speed_m_s / 2
        c.setJointMotorControlArray(
            self.uid, [0, 1], p.VELOCITY_CONTROL, targetVelocities=[v, v], forces=[self.spec.force_n] * 2
        )

    def move_linear(self, start: np.ndarray, end: np.ndarray, speed: float, settle_steps: int = 12) -> None:
        """Move the palm target along a line at up to ``speed`` under the arm's acceleration limit
        (benchbin/backends/heap/motion.py), then hold the end for ``settle_steps`` so the palm, which
        lags the target under the arm's force limit, arrives."""
        fractions = path_fractions(
            float(np.linalg.norm(end - start)), speed, self.config.arm_accel_m_s2, self.config.time_step_s
        )
        for f in fractions:
            self._hold(start + (end - start) * f, self.quat)
            self.world.step()
        self.world.step(settle_steps)

    def finger_state(self) -> tuple[np.ndarray, np.ndarray]:
        states = self.world.client.getJointStates(self.uid, [0, 1])
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def gap(self) -> float:
        q, _ = self.finger_state()
        return float(self.spec.max_width_m - q.sum())

    def touching(self) -> dict[int, set[int]]:
        """Heap bodies in contact with the fingers: {body uid: {finger links}}."""
        out: dict[int, set[int]] = {}
        for pt in self.world.client.getContactPoints(bodyA=self.uid):
            if pt[3] in (0, 1) and pt[2] in self.world.bodies:  # heap bodies (not the table, not bin walls)
                out.setdefault(pt[2], set()).add(pt[3])
        return out

    def overlaps(self, margin: float = 0.0) -> list[int]:
        """Bodies (objects or the table) the gripper penetrates right now (no stepping)."""
        c = self.world.client
        c.performCollisionDetection()
        hits = set()
        for pt in c.getContactPoints(bodyA=self.uid):
            if pt[8] < -margin:
                hits.add(pt[2])
        return sorted(hits)
