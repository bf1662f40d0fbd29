"""The ``replay`` driver: recorded depth images served as the camera, outcomes from the operator.

A folder holds the depth images (``*.npy``, metres, H x W; served in natural name order: capture k
of a trial is image k), their intrinsics (``intrinsics.json``, or the folder's one autolab
``.intr`` file), the camera-to-robot transform (``camera_pose.json`` / ``camera_pose.npy``, or the
folder's one autolab ``.tf`` file), and optionally a mask per image (``<name>.mask.png``, or
gqcnn's ``segmask_N.png`` beside ``depth_N.npy``). Every image is checked when the server starts.
Nothing moves: the operator builds nothing and labels each planned grasp at the console.
"""

from __future__ import annotations

import re
from pathlib import Path

from pydantic import Field

from ...errors import InputError
from ...types import Outcome
from ...vision.depth import load_depth, load_intrinsics, load_segmask
from ..calibration import load_camera_pose
from ..driver import Capture, Driver, DriverConfig, GraspCommand, TrialStart
from ...cell.messages import Refused


class ReplayConfig(DriverConfig):
    folder: str = Field(description="the folder of recorded depth images")
    intrinsics: str | None = Field(None, description="intrinsics file (default: found in the folder)")
    camera_pose: str | None = Field(None, description="robot_T_camera file (default: found in the folder)")
    robot_frame: str = Field("world", description="the robot frame's name in a .tf file")
    loop: bool = Field(False, description="start over after the last image instead of refusing")


def _natural(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def _one(folder: Path, names: list[str], pattern: str, what: str) -> Path:
    for n in names:
        if (folder / n).is_file():
            return folder / n
    found = sorted(folder.glob(pattern))
    if len(found) == 1:
        return found[0]
    listing = ", ".join(p.name for p in found) or "none"
    raise InputError(
        f"{folder}: cannot tell which file holds the {what} ({' or '.join(names)}, or one {pattern}; "
        f"found {listing}); name it with --param"
    )


class ReplayDriver(Driver):
    """Recorded depth images as the camera; the operator labels every grasp."""

    name = "replay"
    Config = ReplayConfig

    def __init__(self, config: ReplayConfig, console=None):
        super().__init__(config, console)
        folder = Path(config.folder)
        if not folder.is_dir():
            raise InputError(f"--folder {folder}: not a folder")
        self.folder = folder
        ipath = (
            Path(config.intrinsics) if config.intrinsics else _one(folder, ["intrinsics.json"], "*.intr", "intrinsics")
        )
        self.intrinsics = load_intrinsics(ipath)
        ppath = (
            Path(config.camera_pose)
            if config.camera_pose
            else _one(folder, ["camera_pose.json", "camera_pose.npy"], "*.tf", "camera-to-robot transform")
        )
        self.camera_pose = load_camera_pose(ppath, config.robot_frame)
        self.images = sorted(
            (p for p in folder.glob("*.npy") if p.name != "camera_pose.npy"), key=lambda p: _natural(p.name)
        )
        if not self.images:
            raise InputError(f"{folder}: no depth images (*.npy)")
        self.masks = {}
        for p in self.images:
            load_depth(p, self.intrinsics)  # every image checked now, not in the middle of a trial
            candidates = [p.with_name(p.stem + ".mask.png")]
            if p.stem.startswith("depth"):
                candidates.append(p.with_name("segmask" + p.stem[len("depth") :] + ".png"))
            for m in candidates:
                if m.is_file():
                    load_segmask(m, (self.intrinsics.height, self.intrinsics.width))
                    self.masks[p] = m
                    break
        self.sources = {"intrinsics": str(ipath), "camera_pose": str(ppath)}
        self._k = 0
        self._count = 0

    def start_trial(self, start: TrialStart) -> int:
        self._k = 0
        self._count = self.console.heap_count(start.key, start.objects)
        return self._count

    def _image(self, k: int) -> Path:
        if k >= len(self.images) and not self.config.loop:
            raise Refused(
                409,
                "replay_exhausted",
                f"the replay of {self.folder} has {len(self.images)} images and this "
                f"trial asked for image {k + 1} (--param loop=true starts over)",
            )
        return self.images[k % len(self.images)]

    def capture(self) -> Capture:
        path = self._image(self._k)
        self._k += 1
        self._last = path
        depth = load_depth(path, self.intrinsics)
        mask = self.masks.get(path)
        seg = load_segmask(mask, depth.shape) if mask is not None else None
        return Capture(depth, self.intrinsics, self.camera_pose.copy(), seg, info={"image": path.name})

    def execute(self, grasp: GraspCommand) -> Outcome:
        image = getattr(self, "_last", None)
        where = f" on {image.name}" if image is not None else ""
        outcome = self.console.outcome(
            f"attempt {grasp.attempt}{where}: would the robot pick an object here?", grasp.describe()
        )
        self._count = max(0, self._count - outcome.n_lifted)
        outcome.info = {**outcome.info, "image": image.name if image is not None else None}
        return outcome

    def num_objects(self) -> int:
        return self._count

    def restore(self, start, ops, n_objects) -> None:
        self._k = sum(1 for op in ops if op[0] == "observe")
        self._count = n_objects
        if self._k:
            self._last = self.images[(self._k - 1) % len(self.images)]

    def info(self) -> dict:
        return {
            "name": self.name,
            "description": f"replay of {len(self.images)} depth images in {self.folder}",
            "execution": "operator-labelled",
            "folder": str(self.folder.resolve()),
            **self.sources,
        }
