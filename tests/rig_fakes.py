"""A mock robot cell for the rig tests: an ArmDriver whose camera is a synthetic box scene and whose
arm only records what it was told, plus helpers to start a server on an ephemeral loopback port."""

from __future__ import annotations

import http.client
import io
import json

import numpy as np

from benchbin.rig.console import Console
from benchbin.rig.driver import ArmDriver, ArmDriverConfig, Capture
from benchbin.rig.server import open_server
from benchbin.cell.workspace import WorkspaceBox
from benchbin.transforms import invert
from conftest import box_scene

TOKEN = "test-token-0123456789abcdef"
BOX = WorkspaceBox(low=[-0.3, -0.3, -0.05], high=[0.3, 0.3, 0.5])


def camera_pose(height=0.7):
    """robot_T_camera: looking straight down from ``height`` above the table (OpenCV axes)."""
    T = np.eye(4)
    T[:3, :3] = [[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]]
    T[:3, 3] = [0.0, 0.0, height]
    return T


class FakeArm(ArmDriver):
    """A mock arm: every primitive is logged; the jaws stop at ``held_width`` (0 = nothing held)."""

    name = "fake"

    def __init__(self, config=None, console=None, held_width=0.03):
        super().__init__(
            config or ArmDriverConfig(success="jaw_width"), console or Console(io.StringIO("3\n"), io.StringIO())
        )
        self.calls: list[tuple] = []
        self.held_width = held_width
        depth, self.intr, self.inside = box_scene()
        self.depth = depth

    def capture(self):
        self.calls.append(("capture",))
        return Capture(self.depth.copy(), self.intr, camera_pose(), self.inside.copy())

    def move(self, pose, linear):
        self.calls.append(("move", np.round(pose[:3, 3], 6).tolist(), linear))

    def open_jaws(self, width_m):
        self.calls.append(("open", width_m))

    def grasp(self):
        self.calls.append(("grasp",))
        return self.held_width

    def lift(self, height_m):
        self.calls.append(("lift", height_m))
        return self.held_width

    def place(self):
        self.calls.append(("place",))

    def home(self):
        self.calls.append(("home",))

    def motions(self):
        return [c for c in self.calls if c[0] != "capture"]


WIDTHS = (0.0, 0.1)
AUTO = object()
_leases: dict[int, str] = {}  # server port -> the lease of the last reset answered through request()


def serve(driver, state_dir, box=BOX, gripper_width_m=WIDTHS, **kwargs):
    """A started server on 127.0.0.1, any free port."""
    server = open_server(
        driver, TOKEN, state_dir, box, gripper_width_m=gripper_width_m, host="127.0.0.1", port=0, **kwargs
    ).start()
    _leases.pop(server.port, None)
    return server


def request(server, method, path, body=None, token=TOKEN, headers=None, raw: bytes | None = None, lease=AUTO):
    """(status, headers, parsed JSON or raw bytes) of one request on a fresh connection. ``lease``:
    by default the lease of the last reset this helper saw answered by ``server`` (the test plays
    the owning run); None sends no lease (an intruder); a string sends that one."""
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=30)
    h = dict(headers or {})
    if token is not None:
        h["Authorization"] = f"Bearer {token}"
    if lease is AUTO:
        lease = _leases.get(server.port)
    if lease is not None:
        h["Benchbin-Lease"] = lease
    data = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
    if data is not None:
        h.setdefault("Content-Type", "application/json")
    try:
        conn.request(method, path, body=data, headers=h)
        resp = conn.getresponse()
        payload = resp.read()
        ctype = resp.getheader("Content-Type", "")
        out = json.loads(payload) if ctype == "application/json" and payload else payload
        if path.endswith("/reset") and resp.status == 200 and isinstance(out, dict) and "lease" in out:
            _leases[server.port] = out["lease"]
        return resp.status, dict(resp.getheaders()), out
    finally:
        conn.close()


def reset_body(uid="trial0001", key="h3/0/random", objects=("a", "b", "c"), request_id=None):
    return {
        "request_id": request_id or f"r-{uid}",
        "trial_uid": uid,
        "trial_key": key,
        "condition": "h3",
        "seed": 1,
        "objects": list(objects),
    }


def execute_body(id="x-1", uid="trial0001", center=(0.0, 0.0, 0.02), attempt=0):
    return {
        "id": id,
        "trial_uid": uid,
        "attempt": attempt,
        "grasp": {"center": list(center), "axis": [1.0, 0.0, 0.0], "approach": [0.0, 0.0, -1.0], "width_m": 0.05},
        "approach_m": 0.1,
        "lift_m": 0.15,
    }


def robot_point(intr, u, v, depth):
    """The robot-frame point under pixel (u, v) at ``depth`` for camera_pose()."""
    T = camera_pose()
    return T[:3, :3] @ intr.deproject_pixel(u, v, depth) + T[:3, 3]


def console_arm(heaps=20, **kw):
    """A FakeArm whose operator console answers "3" (objects in the heap) to ``heaps`` questions, then has no answer."""
    return FakeArm(console=Console(io.StringIO("3\n" * heaps), io.StringIO()), **kw)


def journal(server):
    """The records of the server's state journal (``state.jsonl``), in order."""
    return [json.loads(l) for l in server.service.state.path.read_text().splitlines()]


__all__ = [
    "TOKEN",
    "BOX",
    "WIDTHS",
    "FakeArm",
    "serve",
    "request",
    "reset_body",
    "execute_body",
    "camera_pose",
    "invert",
    "robot_point",
    "console_arm",
    "journal",
]
