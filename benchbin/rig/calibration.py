"""Reading the camera-to-robot transform (robot_T_camera, the hand-eye calibration).

Accepted files:
- ``.tf``: autolab_core's RigidTransform text (gqcnn's ``data/calib/*/*.tf``): from-frame, to-frame,
  translation, then the three rotation rows; it maps from-frame points into the to-frame. The
  robot frame is named by ``robot_frame`` (autolab's default "world"): a transform from the camera
  to it is used as it is, one from it to the camera is inverted.
- ``.json``: ``{"robot_T_camera": [[4 x 4]]}`` or a bare 4 x 4 list.
- ``.npy``: a 4 x 4 array.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..transforms import invert
from ..cell.messages import check_pose


def _tf(path: Path, robot_frame: str) -> np.ndarray:
    lines = [line.strip() for line in path.read_text().splitlines() if line.strip()]
    if len(lines) < 6:
        raise InputError(
            f"{path}: an autolab .tf file has 6 lines (from-frame, to-frame, translation, 3 rotation "
            f"rows); this one has {len(lines)}"
        )
    src, dst = lines[0], lines[1]
    try:
        t = [float(x) for x in lines[2].split()]
        R = [[float(x) for x in lines[i].split()] for i in (3, 4, 5)]
    except ValueError as exc:
        raise InputError(f"{path}: translation and rotation rows must be numbers ({exc})") from None
    if len(t) != 3 or any(len(r) != 3 for r in R):
        raise InputError(f"{path}: the translation and each rotation row need 3 numbers")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    if dst == robot_frame:
        return T
    if src == robot_frame:
        return invert(T)
    raise InputError(
        f"{path}: maps frame {src!r} to {dst!r}, neither of which is the robot frame {robot_frame!r} "
        "(--param robot_frame=NAME names it)"
    )


def load_camera_pose(path: str | Path, robot_frame: str = "world") -> np.ndarray:
    """robot_T_camera from a ``.tf``, ``.json`` or ``.npy`` file; InputError names the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: camera pose file not found")
    try:
        if path.suffix == ".tf":
            T = _tf(path, robot_frame)
        elif path.suffix == ".json":
            data = json.loads(path.read_text())
            T = data.get("robot_T_camera") if isinstance(data, dict) else data
            if T is None:
                raise InputError(f'{path}: expected {{"robot_T_camera": [[4 x 4]]}} or a 4 x 4 list')
        elif path.suffix == ".npy":
            T = np.load(path, allow_pickle=False)
        else:
            raise InputError(f"{path}: a camera pose is a .tf, .json or .npy file")
        return check_pose(T, str(path))
    except (ValueError, OSError) as exc:
        raise InputError(f"{path}: {exc}") from None
