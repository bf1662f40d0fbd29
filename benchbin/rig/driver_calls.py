"""Calling a rig driver and checking what it gives back: its errors become refusals, its
outcomes are checked before they are journaled, its captures before they are encoded for the wire.
"""

from __future__ import annotations

import logging

import numpy as np

from ..errors import InputError
from ..types import REASONS, Outcome
from .driver import Capture, Driver
from ..cell.messages import Refused, check_pose, encode_observation, plain

log = logging.getLogger("benchbin.rig")


def outcome_dict(o: Outcome) -> dict:
    return {
        "success": bool(o.success),
        "reason": str(o.reason),
        "n_lifted": int(o.n_lifted),
        "lifted": [str(x) for x in o.lifted],
        "info": plain(o.info),
    }


def call_driver(driver: Driver, fn, *args):
    """A driver call; a driver's input error is a refusal (409), anything else a 500."""
    try:
        return fn(*args)
    except Refused:
        raise
    except InputError as exc:
        raise Refused(409, "driver_refused", f"{driver.name}: {exc}") from None
    except Exception as exc:
        log.exception("driver %s failed", driver.name)
        raise Refused(500, "driver_error", f"{driver.name}: {type(exc).__name__}: {exc}") from None


def outcome_problem(driver: Driver, o) -> str | None:
    """What is wrong with the outcome a driver's execute returned (None: nothing)."""
    name = driver.name
    if not isinstance(o, Outcome):
        return f"driver {name!r} execute() returned {type(o).__name__}, expected an Outcome"
    if o.reason not in REASONS or bool(o.success) != (o.reason == "success"):
        return (
            f"driver {name!r} returned success={o.success!r} with reason {o.reason!r}; reasons are "
            f"{', '.join(REASONS)} and only 'success' succeeds"
        )
    if not isinstance(o.n_lifted, (int, np.integer)) or o.n_lifted < 0:
        return f"driver {name!r} returned n_lifted={o.n_lifted!r}"
    return None


def encode_capture(driver: Driver, cap: Capture, trial_uid: str, seq: int) -> bytes:
    """The wire body of a driver's capture (Refused 500 naming what the driver got wrong)."""

    def bad(what: str):
        return Refused(500, "driver_error", f"driver {driver.name!r} capture(): {what}")

    if not isinstance(cap, Capture):
        raise bad(f"returned {type(cap).__name__}, expected Capture")
    depth = np.asarray(cap.depth)
    intr = cap.intrinsics
    if depth.ndim != 2 or depth.dtype.kind != "f":
        raise bad(f"depth must be an H x W float array, got shape {depth.shape} dtype {depth.dtype}")
    if depth.shape != (intr.height, intr.width):
        raise bad(f"depth is {depth.shape[0]}x{depth.shape[1]} but the intrinsics say {intr.height}x{intr.width}")
    try:
        pose = check_pose(cap.camera_pose, "camera_pose")
    except ValueError as exc:
        raise bad(str(exc)) from None
    mask = None if cap.segmask is None else np.asarray(cap.segmask, dtype=bool)
    if mask is not None and mask.shape != depth.shape:
        raise bad(f"segmask shape {mask.shape} differs from the depth's {depth.shape}")
    meta = {
        "trial_uid": trial_uid,
        "seq": seq,
        "intrinsics": intr.to_dict(),
        "camera_pose": pose.tolist(),
        "n_objects": int(driver.num_objects()),
        "bin_box_px": None if cap.bin_box_px is None else [int(x) for x in cap.bin_box_px],
        "info": plain(cap.info),
    }
    try:
        return encode_observation(meta, depth, mask)
    except (TypeError, ValueError) as exc:
        raise bad(f"capture info is not JSON ({exc})") from None
