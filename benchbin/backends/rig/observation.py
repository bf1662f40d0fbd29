"""An observation answer of the rig (``GET /v2/observe``) read back: its content type, the
encoded meta, depth and mask (benchbin/cell/messages.py), the depth checked against the intrinsics, and
the mask cut to the rig's bin box.
"""

from __future__ import annotations

import numpy as np
from pydantic import ValidationError

from ...errors import DepthImageError, RigError, first_validation_problem
from ...cell.messages import OBSERVATION_TYPE, ObservationMeta, check_pose, decode_observation
from ...types import Observation
from ...vision.depth import check_depth
from .client import Answer


def decode_observation_answer(ans: Answer, url: str, what: str) -> tuple[ObservationMeta, Observation]:
    """(the meta, the Observation) of a 200 answer to an observe; RigError names what is wrong."""
    if ans.content_type.split(";")[0].strip() != OBSERVATION_TYPE:
        raise RigError(f"rig at {url}: {what} came as {ans.content_type!r}, not {OBSERVATION_TYPE}")
    try:
        meta, depth, mask = decode_observation(ans.body)
        m = ObservationMeta.model_validate(meta)
        pose = check_pose(m.camera_pose, "camera_pose")
    except ValidationError as exc:
        raise RigError(f"rig at {url}: {what}: meta.json: {first_validation_problem(exc)}") from None
    except ValueError as exc:
        raise RigError(f"rig at {url}: {what}: {exc}") from None
    intr = m.intrinsics
    try:
        depth = check_depth(depth, intr, f"rig {what}")
    except DepthImageError as exc:
        raise RigError(str(exc)) from None
    if m.bin_box_px is not None:
        u0, v0, u1, v1 = m.bin_box_px
        box = np.zeros(depth.shape, dtype=bool)
        box[max(v0, 0) : max(v1, 0), max(u0, 0) : max(u1, 0)] = True
        mask = box if mask is None else mask & box
    return m, Observation(depth, intr, pose, mask, info={"n_objects": m.n_objects})
