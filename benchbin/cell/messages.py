"""The rig wire protocol, version 2: endpoints, the schemas of requests and answers, and the
observation bundle. The README's "Running on a real robot" section is the reference; this module
is what both ends import, so they cannot drift apart.

    GET  /v2/status                          the rig, its driver, its limits, the current trial
    POST /v2/reset                           start a trial: the operator (or the sim) builds the heap;
                                             the answer holds the trial's lease
    GET  /v2/observe?trial_uid=U&seq=N       one capture, as a zip of meta.json + depth.npy [+ segmask.npy]
    POST /v2/execute                         one grasp, with an id; a repeated id gets the stored answer
    GET  /v2/execute/<id>                    the stored answer of an id (202 while it runs, 404 unknown)
    POST /v2/end                             the trial is over: its lease no longer holds the cell
    POST /v2/stop                            halt motion now

Every request carries ``Authorization: Bearer <token>``; every answer ``Benchbin-Rig-Protocol: 2``.
Every call about a trial after its reset (observe, execute, end, and a reset that moves the owner
on to its next trial) also carries ``Benchbin-Lease: <lease>``: one run owns a trial.
Control messages are JSON (UTF-8; NaN and infinities are refused); errors are
``{"error": code, "message": text}``. Depth images travel as ``.npy`` bytes, never as JSON lists.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import re
import zipfile
from typing import Annotated, Any

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from ..types import CameraIntrinsics

PROTOCOL_VERSION = 2
PREFIX = f"/v{PROTOCOL_VERSION}"
VERSION_HEADER = "Benchbin-Rig-Protocol"
LEASE_HEADER = "Benchbin-Lease"
JSON_TYPE = "application/json"
OBSERVATION_TYPE = "application/zip"
MAX_REQUEST_BYTES = 1 << 20  # control messages are a few hundred bytes; an execute is under 1 KiB
ID_RE = re.compile(r"[A-Za-z0-9_.:\-]{1,128}")
OBS_ENTRIES = ("meta.json", "depth.npy", "segmask.npy")


class Refused(Exception):
    """A request the rig will not carry out, as an HTTP status, an error code and a message. The
    server answers ``{"error": code, "message": message}``; drivers raise it to refuse (a heap they
    cannot build, a grasp their arm cannot reach)."""

    def __init__(self, status: int, code: str, message: str):
        super().__init__(message)
        self.status, self.code, self.message = status, code, message


# -- JSON ------------------------------------------------------------------------------------------
def _reject_constant(name: str):
    raise ValueError(f"{name} is not a number the rig protocol accepts")


def loads(data: bytes) -> Any:
    """Strict JSON: UTF-8, no NaN or infinities (ValueError says where it broke)."""
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except RecursionError:
        raise ValueError("nested too deeply") from None


def _plain(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def plain(obj):
    """``obj`` with numpy values as Python ones, tuples as lists and non-finite floats as None:
    what JSON can carry (outcome and capture ``info`` from drivers go through this)."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj) -> bytes:
    """JSON bytes; numpy scalars become numbers. NaN anywhere raises ValueError (the protocol
    carries only finite numbers), so a caller that forgot to check is caught here."""
    return json.dumps(obj, default=_plain, allow_nan=False, separators=(",", ":")).encode()


# -- schemas ---------------------------------------------------------------------------------------
def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise ValueError("must be finite")
    return v


Finite = Annotated[float, AfterValidator(_finite)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]
Name = Annotated[str, Field(min_length=1, max_length=256)]
Id = Annotated[str, Field(pattern=f"^{ID_RE.pattern}$")]


class Wire(BaseModel):
    model_config = ConfigDict(extra="forbid")


class GraspPose(Wire):
    """A parallel-jaw grasp in the robot frame: the jaw centre, the closing axis, the approach
    direction (from the gripper into the scene) and the opening, SI units."""

    center: Vec3
    axis: Vec3
    approach: Vec3
    width_m: Finite = Field(ge=0.0, le=1.0)


class ImageGrasp(Wire):
    """The policy's 4-DOF grasp in the image it planned on (shown to the operator)."""

    center_px: Annotated[list[Finite], Field(min_length=2, max_length=2)]
    angle_rad: Finite
    depth_m: Finite
    width_m: Finite


class ResetRequest(Wire):
    request_id: Id = Field(description="the client's random id of this reset: a retry carries the same one")
    trial_uid: Id
    trial_key: Name
    condition: Name
    seed: int = Field(ge=0)
    objects: list[Name] = Field(max_length=1000, description="the heap's objects as the protocol sampled them")
    heap_digest: str | None = Field(None, max_length=128, description="heap_digest() of the sampled heap")


class ExecuteRequest(Wire):
    id: Id
    trial_uid: Id
    attempt: int = Field(ge=0)
    grasp: GraspPose
    approach_m: Finite = Field(ge=0.0, le=1.0, description="linear approach length along 'approach'")
    lift_m: Finite = Field(ge=0.0, le=1.0, description="lift height after closing (robot z up)")
    image_grasp: ImageGrasp | None = None


class EndRequest(Wire):
    trial_uid: Id
    reason: Annotated[str, Field(max_length=256)] = ""


class OutcomeWire(Wire):
    success: bool
    reason: Name
    n_lifted: int = Field(0, ge=0)
    lifted: list[str] = Field(default_factory=list)
    info: dict = Field(default_factory=dict)


class ObservationMeta(Wire):
    """``meta.json`` of an observation bundle."""

    trial_uid: Id
    seq: int = Field(ge=0)
    intrinsics: CameraIntrinsics  # benchbin/types.py: its six keys, validated there
    camera_pose: Annotated[
        list[Annotated[list[Finite], Field(min_length=4, max_length=4)]], Field(min_length=4, max_length=4)
    ] = Field(description="robot_T_camera")
    n_objects: int = Field(ge=0)
    bin_box_px: Annotated[list[int], Field(min_length=4, max_length=4)] | None = None
    info: dict = Field(default_factory=dict)


# -- the observation bundle ------------------------------------------------------------------------
def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(arr), allow_pickle=False)
    return buf.getvalue()


def encode_observation(meta: dict, depth: np.ndarray, segmask: np.ndarray | None) -> bytes:
    """An uncompressed zip: ``meta.json``, ``depth.npy`` (H x W, metres, 0 = no return) and, when
    there is one, ``segmask.npy`` (H x W bool, deflated: masks are mostly runs)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        zf.writestr("meta.json", dumps(meta))
        zf.writestr("depth.npy", _npy(depth))
        if segmask is not None:
            zf.writestr("segmask.npy", _npy(segmask), compress_type=zipfile.ZIP_DEFLATED)
    return buf.getvalue()


def _load_npy(zf: zipfile.ZipFile, name: str) -> np.ndarray:
    try:
        return np.load(io.BytesIO(zf.read(name)), allow_pickle=False)
    except (ValueError, OSError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{name} is not a plain .npy array ({exc})") from None


def decode_observation(body: bytes) -> tuple[dict, np.ndarray, np.ndarray | None]:
    """(meta, depth, segmask or None) from an observation bundle; ValueError says what is wrong."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(body))
    except zipfile.BadZipFile as exc:
        raise ValueError(f"not a zip archive ({exc})") from None
    with zf:
        names = zf.namelist()
        unknown = sorted(set(names) - set(OBS_ENTRIES))
        if unknown or "meta.json" not in names or "depth.npy" not in names:
            raise ValueError(f"expected meta.json, depth.npy and optionally segmask.npy, got {names}")
        try:
            meta = loads(zf.read("meta.json"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise ValueError(f"meta.json is not valid JSON ({exc})") from None
        depth = _load_npy(zf, "depth.npy")
        mask = _load_npy(zf, "segmask.npy") if "segmask.npy" in names else None
    if not isinstance(meta, dict):
        raise ValueError("meta.json must be a JSON object")
    if depth.ndim != 2 or depth.dtype.kind != "f":
        raise ValueError(f"depth.npy must be an H x W float array, got shape {depth.shape} dtype {depth.dtype}")
    if mask is not None and (mask.dtype != np.bool_ or mask.shape != depth.shape):
        raise ValueError(
            f"segmask.npy must be a bool array of the depth's shape {depth.shape}, got "
            f"shape {mask.shape} dtype {mask.dtype}"
        )
    return meta, depth, mask


def check_pose(value, what: str) -> np.ndarray:
    """A 4x4 rigid transform (finite, rotation orthonormal with det +1), or ValueError."""
    T = np.asarray(value, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"{what} must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-4 or np.linalg.det(R) < 0 or np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise ValueError(
            f"{what} is not a rigid transform (its rotation must be orthonormal with "
            "determinant +1 and its last row 0 0 0 1)"
        )
    return T


# -- the heap a trial asks for ---------------------------------------------------------------------
def heap_digest(heap) -> str:
    """A digest of a sampled HeapSpec (objects, drop poses, friction, camera): the sim driver
    samples the same trial itself and refuses when the digests differ (another protocol)."""
    cam = heap.camera
    doc = {
        "seed": int(heap.seed),
        "objects": list(heap.objects),
        "drop_xy": [np.asarray(x, dtype=float).tolist() for x in heap.drop_xy],
        "drop_quat": [np.asarray(q, dtype=float).tolist() for q in heap.drop_quat],
        "friction": float(heap.friction),
        "camera_pose": np.asarray(cam.pose, dtype=float).tolist(),
        "intrinsics": cam.intrinsics.to_dict(),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]
