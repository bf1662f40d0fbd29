"""The soak's server side (bench/experiments/soak_rig.py): a recording arm (``SoakArm``: a synthetic depth
image of boxes on a table; every primitive logged) behind the rig server's own code. Its picks go
to an fsync'd log, one line per grasp it carried out, and each arm motion is checked against a
safety rule of its own, independent of the server's: a finite rigid pose, the approach within
45 deg of -z, and the position inside the box. A failure is logged as ``unsafe``.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np

from benchbin.rig.driver import ArmDriver, ArmDriverConfig, Capture
from benchbin.rig.server import open_server
from benchbin.cell.workspace import WorkspaceBox
from benchbin.types import CameraIntrinsics, Outcome

TOKEN = "soak-token-0123456789abcdef"
BOX = ([-0.3, -0.3, -0.05], [0.3, 0.3, 0.5])
WIDTHS = (0.0, 0.085)


def soak_arm(log_path: str):
    class SoakArm(ArmDriver):
        """A recording arm over a synthetic heap: picks and unsafe motions go to an fsync'd log."""

        name = "soak"

        def __init__(self):
            super().__init__(ArmDriverConfig(success="jaw_width"))
            self.intr = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)
            self.pose = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 0.7], [0, 0, 0, 1]])
            depth = np.full((480, 640), 0.7, dtype=np.float32)
            mask = np.zeros((480, 640), dtype=bool)
            for u, v in ((280, 200), (350, 260), (300, 300)):
                mask[v - 25 : v + 25, u - 20 : u + 20] = True
            depth[mask] = 0.66
            self.depth, self.mask = depth, mask
            self.log = open(log_path, "ab")
            self._current = None

        def _write(self, rec: dict) -> None:
            self.log.write(json.dumps(rec).encode() + b"\n")
            self.log.flush()
            os.fsync(self.log.fileno())

        def picks(self) -> dict:
            out = {}
            for line in Path(self.log.name).read_bytes().splitlines():
                rec = json.loads(line)
                if rec["kind"] == "pick":
                    out[rec["id"]] = rec
            return out

        def workspace(self):
            return WorkspaceBox(low=BOX[0], high=BOX[1])

        def gripper_width_m(self):
            return WIDTHS

        def start_trial(self, start):
            self._halt.clear()
            self._count = len(start.objects)
            return self._count

        def capture(self):
            return Capture(self.depth, self.intr, self.pose, self.mask)

        def execute(self, g):
            self._current = g
            outcome = super().execute(g)
            self._write(
                {"kind": "pick", "id": g.id, "attempt": g.attempt, "success": outcome.success, "reason": outcome.reason}
            )
            return outcome

        def recover(self, g):
            rec = self.picks().get(g.id)
            if rec is None:  # the kill came before the pick: carry it out now
                return self.execute(g)
            self._count = max(0, self._count - int(rec["success"]))
            return Outcome(bool(rec["success"]), rec["reason"], n_lifted=int(rec["success"]))

        # the primitives -----------------------------------------------------------------------------
        def move(self, pose, linear):
            T = np.asarray(pose, dtype=float)
            R, p = T[:3, :3], T[:3, 3]
            why = None
            if T.shape != (4, 4) or not np.isfinite(T).all():
                why = "not a finite 4x4 pose"
            elif np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
                why = "not a rotation"
            elif float(R[:, 2] @ [0.0, 0.0, -1.0]) < np.cos(np.radians(45.0)) - 1e-9:
                why = f"approach {R[:, 2].round(3).tolist()} beyond 45 deg of -z"
            elif any(p[i] < BOX[0][i] - 1e-9 or p[i] > BOX[1][i] + 1e-9 for i in range(3)):
                why = f"position {p.round(3).tolist()} outside the box"
            if why:
                self._write({"kind": "unsafe", "id": getattr(self._current, "id", None), "why": why})
            time.sleep(0.01)

        def open_jaws(self, width_m):
            if not WIDTHS[0] <= width_m <= WIDTHS[1]:
                self._write(
                    {
                        "kind": "unsafe",
                        "id": getattr(self._current, "id", None),
                        "why": f"opening {width_m} outside {WIDTHS}",
                    }
                )

        def grasp(self):
            h = int(hashlib.sha256(self._current.id.encode()).hexdigest()[:8], 16)
            self._width = 0.03 if h % 3 else 0.0  # two grasps in three hold something
            return self._width

        def lift(self, height_m):
            time.sleep(0.01)
            return self._width

        def place(self):
            pass

        def home(self):
            pass

    return SoakArm()


def serve(state: str, log: str, port: int) -> None:
    server = open_server(soak_arm(log), TOKEN, state, host="127.0.0.1", port=port)
    print(server.port, flush=True)
    server.serve_forever()
