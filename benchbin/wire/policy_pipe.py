"""The pipe protocol between benchbin and an out-of-process policy (version 1).

Every message, both ways, is a *frame*: a 4-byte little-endian unsigned length N, then N bytes of
UTF-8 JSON holding one object. A ``plan`` request's frame is followed at once by ``payload_bytes``
raw bytes: each view's depth image (little-endian float32, row-major, metres, 0 = no return), then
the segmask (uint8, 1 = heap region) when there is one; every array's ``offset`` and ``nbytes`` in
the header say where it lies in the payload. Every request carries ``type`` and ``id`` (and, after
the hello, the negotiated ``version``); every reply
echoes the request's ``id`` and its ``type`` (or ``"error"``). The README's "Out-of-process
policies" section is the user's copy of this contract; ``pipe_client.py`` beside this module is the
reference client.

This module is the pure part: building requests and checking replies. ``child.py`` moves the
bytes; the ``subprocess`` policy drives both.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Callable

import numpy as np

from ..types import Grasp2D, Grasp3D, Observation

PROTOCOL = "benchbin-policy-pipe"
VERSIONS = (1,)  # the versions benchbin speaks, offered in the hello
LENGTH = struct.Struct("<I")
MAX_REPLY_BYTES = 16 * 1024 * 1024


class ReplyError(ValueError):
    """A reply breaks the protocol; the message says how."""


def frame(message: dict, *payload: bytes | memoryview) -> bytes:
    """One frame (length + JSON), with the payload's chunks appended: a single buffer, written in one go."""
    data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
    return b"".join((LENGTH.pack(len(data)), data, *payload))


def hello_request(req_id: int, benchbin_version: str) -> bytes:
    return frame(
        {"type": "hello", "id": req_id, "protocol": PROTOCOL, "versions": list(VERSIONS), "benchbin": benchbin_version}
    )


def reset_request(req_id: int, seed: int, version: int = VERSIONS[-1]) -> bytes:
    return frame({"type": "reset", "version": version, "id": req_id, "seed": int(seed)})


def bye_request(req_id: int, version: int = VERSIONS[-1]) -> bytes:
    return frame({"type": "bye", "version": version, "id": req_id})


def _array(arr: np.ndarray, offset: int) -> dict:
    return {"shape": list(arr.shape), "dtype": arr.dtype.str, "offset": offset, "nbytes": arr.nbytes}


def plan_request(req_id: int, obs: Observation, version: int = VERSIONS[-1]) -> bytes:
    """The header (every view's intrinsics, camera pose and depth layout; the segmask's) and the
    payload (each view's float32 depth, then the uint8 segmask), as one buffer."""
    chunks, views, offset = [], [], 0
    for view in obs.all_views():
        depth = np.ascontiguousarray(view.depth, dtype="<f4")
        pose = None if view.camera_pose is None else np.asarray(view.camera_pose, dtype=float).tolist()
        views.append({"intrinsics": view.intrinsics.to_dict(), "camera_pose": pose, "depth": _array(depth, offset)})
        chunks.append(depth.data.cast("B"))
        offset += depth.nbytes
    mask = None
    if obs.segmask is not None:
        m = np.ascontiguousarray(obs.segmask, dtype=np.uint8)
        mask = _array(m, offset)
        chunks.append(m.data.cast("B"))
        offset += m.nbytes
    return frame(
        {"type": "plan", "version": version, "id": req_id, "payload_bytes": offset, "views": views, "segmask": mask},
        *chunks,
    )


def decode_reply(data: bytes, redact: Callable[[bytes], bytes] | None = None) -> dict:
    """The frame's JSON object; ``redact`` cleans the frame before an error message quotes it."""
    try:
        reply = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReplyError(f"a {len(data)}-byte frame that is not JSON ({exc}): {preview(data, redact=redact)}") from None
    if not isinstance(reply, dict):
        raise ReplyError(
            f"a frame holding a JSON {type(reply).__name__}, not an object: {preview(data, redact=redact)}"
        )
    return reply


def preview(data: bytes, n: int = 120, redact: Callable[[bytes], bytes] | None = None) -> str:
    """The first ``n`` bytes of ``data`` as a bytes literal; ``redact`` is applied to the whole of
    ``data`` first (so a secret that straddles byte ``n`` is still redacted whole)."""
    if redact is not None:
        data = redact(bytes(data))
    return repr(bytes(data[:n])) + ("..." if len(data) > n else "")


def check_reply(reply: dict, kind: str, req_id: int) -> dict:
    """The reply to request ``req_id`` of type ``kind``; a child's ``error`` reply raises with its message."""
    if reply.get("id") != req_id:
        raise ReplyError(f"the reply to {kind} request {req_id} carries id {reply.get('id')!r}: {_short(reply)}")
    if reply.get("type") == "error":
        raise ChildReportedError(str(reply.get("message", "(no message)")))
    if reply.get("type") != kind:
        raise ReplyError(
            f"the reply to {kind} request {req_id} has type {reply.get('type')!r}, expected "
            f"{kind!r} or 'error': {_short(reply)}"
        )
    return reply


class ChildReportedError(Exception):
    """The child answered ``{"type": "error", "message": ...}``: it is alive and speaks the protocol."""


def check_hello(reply: dict) -> int:
    """The version the child chose; a version benchbin did not offer is a mismatch."""
    version = reply.get("version")
    if version not in VERSIONS:
        raise VersionMismatch(
            f"version mismatch: benchbin speaks pipe protocol version(s) {list(VERSIONS)}, "
            f"the child answered version {version!r}"
        )
    return version


class VersionMismatch(ReplyError):
    pass


def _number(d: dict, key: str, where: str) -> float:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ReplyError(f"{where}.{key} must be a number (got {v!r})")
    if not math.isfinite(v):
        raise ReplyError(f"{where}.{key} must be finite (got {v!r})")
    return float(v)


def parse_plan(reply: dict) -> tuple[Grasp2D | Grasp3D | None, float | None, dict, str | None]:
    """(grasp, q, info, reason) from a checked plan reply; grasp None means no grasp, with the reason.
    The grasp is a Grasp2D for an image-space reply (``center_px``...) and a Grasp3D for a world-frame
    6-DOF one (``center_m``, ``axis``, ``approach``, ``width_m``)."""
    info = reply.get("info", {})
    if not isinstance(info, dict):
        raise ReplyError(f"info must be an object (got {info!r})")
    if "grasp" not in reply:
        raise ReplyError(f"a plan reply needs 'grasp' (an object, or null with a 'reason'): {_short(reply)}")
    g = reply["grasp"]
    if g is None:
        reason = reply.get("reason", "the child found no grasp")
        if not isinstance(reason, str):
            raise ReplyError(f"reason must be a string (got {reason!r})")
        return None, None, info, reason
    if not isinstance(g, dict):
        raise ReplyError(f"grasp must be an object or null (got {g!r})")
    if "center_m" in g:  # a 6-DOF grasp in the world frame
        return _world_grasp(g), _q(reply), info, None
    c = g.get("center_px")
    if not (isinstance(c, list) and len(c) == 2):
        raise ReplyError(f"grasp.center_px must be [u, v] (got {c!r})")
    u = _number({"u": c[0]}, "u", "grasp.center_px")
    v = _number({"v": c[1]}, "v", "grasp.center_px")
    grasp = Grasp2D(
        (u, v), _number(g, "angle_rad", "grasp"), _number(g, "depth_m", "grasp"), _number(g, "width_m", "grasp")
    )
    return grasp, _q(reply), info, None


def _q(reply: dict) -> float:
    q = _number(reply, "q", "reply")
    if not 0.0 <= q <= 1.0:
        raise ReplyError(f"q must lie in [0, 1] (got {q!r})")
    return q


def _vector(g: dict, key: str, unit: bool) -> np.ndarray:
    v = g.get(key)
    if not (isinstance(v, list) and len(v) == 3):
        raise ReplyError(f"grasp.{key} must be [x, y, z] (got {v!r})")
    out = np.array([_number({"c": x}, "c", f"grasp.{key}") for x in v])
    if unit:
        n = float(np.linalg.norm(out))
        if n < 1e-9:
            raise ReplyError(f"grasp.{key} must not be zero (got {v!r})")
        out = out / n
    return out


def _world_grasp(g: dict) -> Grasp3D:
    """A world-frame grasp: jaw centre (m), closing axis and approach (unit after normalising; the
    approach points from the gripper into the scene), opening width."""
    axis, approach = _vector(g, "axis", True), _vector(g, "approach", True)
    if abs(float(axis @ approach)) > 0.05:
        raise ReplyError(f"grasp.axis and grasp.approach must be perpendicular (cosine {float(axis @ approach):.3f})")
    return Grasp3D(_vector(g, "center_m", False), axis, approach, _number(g, "width_m", "grasp"))


def _short(reply: dict) -> str:
    text = json.dumps(reply)
    return text if len(text) <= 200 else text[:200] + "..."
