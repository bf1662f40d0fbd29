"""The collision boxes of one simulated finger, shared by the engines.

A finger is a box (``gripper.finger_thickness_m`` x ``finger_breadth_m`` x ``finger_length_m``, the
YuMi's) whose inner face lies on the jaw plane. With ``finger_pad_m`` > 0 the face outside a square
pad about the grasp centre (``finger_pad_half_m``; unset, the quasi-static model's pad,
``quality.contacts.pad_half_m``) is set back by ``finger_pad_m``: the finger then touches an object
first where the model takes its contacts, not with the edges of its tip or its sides (README,
"Fidelity of the dynamic gripper"). The pad's face is where the flat face was, so the gap and every
collision envelope (the judge's swept boxes are the whole finger box) stay the same.
"""

from __future__ import annotations

import numpy as np

from ...errors import ProtocolError
from ...gripper_geometry import GripperGeometry


def check_pad(spec, config, file: str | None = None) -> None:
    """A pad no deeper than the finger is thick (ProtocolError naming ``backend.params.finger_pad_m``)."""
    d = getattr(config, "finger_pad_m", 0.0)
    if d >= spec.finger_thickness_m:
        raise ProtocolError(
            file,
            "backend.params.finger_pad_m",
            f"must be less than gripper.finger_thickness_m ({spec.finger_thickness_m})",
            d,
        )


def pad_half_size(config, quality) -> float:
    """The pad's half-size: ``finger_pad_half_m``, or unset the model's ``quality.contacts.pad_half_m``."""
    h = config.finger_pad_half_m
    return quality.contacts.pad_half_m if h is None else h


def finger_boxes(spec, config, pad_half_m: float, inward: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(half extents, centre) of each box of a finger in its own frame: centred on the finger box,
    axes of the gripper frame (x closing, z approach); the pad of half-size ``pad_half_m``;
    ``inward``: +1 or -1, the finger's closing direction along x."""
    check_pad(spec, config)
    t, b, L = spec.finger_thickness_m, spec.finger_breadth_m, spec.finger_length_m
    d, h = config.finger_pad_m, pad_half_m
    if d <= 0:
        return [(np.array([t / 2, b / 2, L / 2]), np.zeros(3))]
    geometry = GripperGeometry.of(spec)
    finger_z = geometry.finger_center_z  # the finger centre along the approach, in the gripper frame
    lo, hi = geometry.pad_span_z(h)  # the pad along the approach, in the gripper frame
    body = (np.array([(t - d) / 2, b / 2, L / 2]), np.array([-inward * d / 2, 0.0, 0.0]))
    pad = (
        np.array([d / 2, min(h, b / 2), (hi - lo) / 2]),
        np.array([inward * (t - d) / 2, 0.0, (lo + hi) / 2 - finger_z]),
    )
    return [body, pad]
