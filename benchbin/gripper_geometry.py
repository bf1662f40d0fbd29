"""The parallel-jaw gripper's shape, one object that every part placing, checking or drawing the
fingers reads: the engines' finger and palm bodies, the collision check along the approach, the
table clip, the depth image's jaw-room test, the replays' boxes.

Gripper frame: x the closing axis, y across the fingers, z the approach; the origin is the grasp
centre. The fingertips reach ``tip_beyond_m`` past it along +z (``gripper.finger_tip_beyond_m``);
each finger is a box ``finger_thickness_m`` along x, ``finger_breadth_m`` along y and
``finger_length_m`` back from its tip; the palm sits behind the fingers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SweptBoxes:
    centers: np.ndarray  # (k, 3) in the gripper frame
    halves: np.ndarray  # (k, 3)


@dataclass(frozen=True)
class GripperGeometry:
    max_width_m: float
    finger_thickness_m: float
    finger_breadth_m: float
    finger_length_m: float
    palm_size_m: tuple[float, float, float]
    tip_beyond_m: float
    approach_m: float
    table_offset_m: float

    @classmethod
    def of(cls, spec) -> GripperGeometry:
        """The geometry of a protocol's ``gripper`` section (or anything with its fields)."""
        if isinstance(spec, cls):
            return spec
        return cls(
            max_width_m=spec.max_width_m,
            finger_thickness_m=spec.finger_thickness_m,
            finger_breadth_m=spec.finger_breadth_m,
            finger_length_m=spec.finger_length_m,
            palm_size_m=tuple(spec.palm_size_m),
            tip_beyond_m=spec.finger_tip_beyond_m,
            approach_m=spec.approach_m,
            table_offset_m=spec.table_offset_m,
        )

    @property
    def finger_center_z(self) -> float:
        """A finger box's centre along the approach."""
        return self.tip_beyond_m - self.finger_length_m / 2

    @property
    def palm_center_z(self) -> float:
        """The palm box's centre along the approach (behind the fingers)."""
        return self.tip_beyond_m - self.finger_length_m - self.palm_size_m[2] / 2

    def pad_span_z(self, pad_half_m: float) -> tuple[float, float]:
        """Where a pad of half-size ``pad_half_m`` centred on the grasp centre lies along the
        approach, cut to the finger: (low, high)."""
        return max(-pad_half_m, self.tip_beyond_m - self.finger_length_m), min(pad_half_m, self.tip_beyond_m)

    def swept_boxes(self, opening: float, approach_m: float | None = None) -> SweptBoxes:
        """The finger and palm boxes at ``opening``, swept back over ``approach_m`` (the gripper's
        own approach when None; 0 for the boxes at the pose)."""
        travel = self.approach_m if approach_m is None else approach_m
        t, b, L = self.finger_thickness_m, self.finger_breadth_m, self.finger_length_m
        px, py, pz = self.palm_size_m
        tip = self.tip_beyond_m
        x = opening / 2 + t / 2
        fz_hi, fz_lo = tip, tip - L - travel
        pz_hi, pz_lo = tip - L, tip - L - pz - travel
        centers = np.array([[-x, 0, (fz_hi + fz_lo) / 2], [x, 0, (fz_hi + fz_lo) / 2], [0, 0, (pz_hi + pz_lo) / 2]])
        halves = np.array(
            [
                [t / 2, b / 2, (fz_hi - fz_lo) / 2],
                [t / 2, b / 2, (fz_hi - fz_lo) / 2],
                [px / 2, py / 2, (pz_hi - pz_lo) / 2],
            ]
        )
        return SweptBoxes(centers, halves)

    def lowest_tip_z(self, frame: np.ndarray, opening: float) -> float:
        """The lowest world z of the finger boxes at the grasp pose ``frame`` (4x4, gripper to world):
        the fingertip corner lowest in the world (tip along z, outer faces along x, breadth along y)."""
        t, b = self.finger_thickness_m, self.finger_breadth_m
        x0, x1 = opening / 2, opening / 2 + t
        corners = np.array(
            [[sx * x, sy * b / 2, self.tip_beyond_m] for sx in (-1, 1) for x in (x0, x1) for sy in (-1, 1)]
        )
        return float((corners @ frame[:3, :3].T + frame[:3, 3])[:, 2].min())

    def lowest_tip_zs(self, centers: np.ndarray, axes: np.ndarray, approach: np.ndarray, opening: float) -> np.ndarray:
        """``lowest_tip_z`` of grasps sharing one approach and opening, in closed form: (n, 3)
        centres and closing axes -> (n,) lowest z."""
        centers = np.asarray(centers, dtype=float)
        z = np.asarray(approach, dtype=float)
        z = z / np.linalg.norm(z)
        x = np.asarray(axes, dtype=float)
        x = x - (x @ z)[:, None] * z
        x = x / np.linalg.norm(x, axis=1, keepdims=True)
        y_z = z[0] * x[:, 1] - z[1] * x[:, 0]  # z component of y = z x x, the frame's breadth axis
        x1 = opening / 2 + self.finger_thickness_m
        return centers[:, 2] + self.tip_beyond_m * z[2] - x1 * np.abs(x[:, 2]) - self.finger_breadth_m / 2 * np.abs(y_z)
