"""The driver interface: what a robot cell implements so that ``benchbin rig serve`` can run it.

A driver owns the camera and the arm. The server calls it one request at a time (``stop`` excepted:
it comes from another thread while a grasp runs, and must return at once):

    start_trial(start) -> int     a fresh heap (ask the operator); returns the objects in it
    capture() -> Capture          depth (metres), intrinsics, camera-to-robot transform, optional mask
    execute(grasp) -> Outcome     one grasp in the robot frame; the outcome as sensed or labelled
    num_objects() -> int          objects left in the heap
    stop()                        halt motion now (any thread)
    workspace(), gripper_width_m() the cell's defaults for the server's box and gripper range
    restore(start, ops, n)        a restarted server's current trial (the heap is still there)
    recover(grasp) -> Outcome     a grasp that was running when the server stopped

``ArmDriver`` builds ``execute`` from arm primitives (move, open, grasp, lift, place, home) and a
success test (the jaw width, or the operator); a cell with a camera and an arm implements those.
Drivers register under the ``benchbin.rig_drivers`` entry point group.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from ..types import CameraIntrinsics, Grasp3D, Outcome
from .console import Console
from ..cell.messages import ExecuteRequest, ResetRequest
from ..cell.workspace import WorkspaceBox


class DriverConfig(BaseModel):
    """A driver's settings (``rig serve --param K=V``); unknown keys are errors."""

    model_config = ConfigDict(extra="forbid")


@dataclass
class Capture:
    """One camera frame. ``camera_pose`` is robot_T_camera (the camera-to-robot calibration, OpenCV
    camera axes: x right, y down, z along the optical axis). ``bin_box_px`` = (u0, v0, u1, v1) limits
    the policies to a rectangle of the image when there is no segmask."""

    depth: np.ndarray
    intrinsics: CameraIntrinsics
    camera_pose: np.ndarray
    segmask: np.ndarray | None = None
    bin_box_px: tuple[int, int, int, int] | None = None
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TrialStart:
    uid: str
    key: str
    condition: str
    seed: int
    objects: list[str]
    heap_digest: str | None

    @classmethod
    def from_request(cls, r: ResetRequest) -> "TrialStart":
        return cls(r.trial_uid, r.trial_key, r.condition, r.seed, list(r.objects), r.heap_digest)


@dataclass(frozen=True)
class GraspCommand:
    """An execute request as the driver sees it (robot frame, SI units)."""

    id: str
    attempt: int
    center: np.ndarray
    axis: np.ndarray
    approach: np.ndarray
    width_m: float
    approach_m: float
    lift_m: float
    image_grasp: dict | None = None

    @classmethod
    def from_request(cls, r: ExecuteRequest) -> "GraspCommand":
        g = r.grasp
        return cls(
            r.id,
            r.attempt,
            np.array(g.center),
            np.array(g.axis),
            np.array(g.approach),
            g.width_m,
            r.approach_m,
            r.lift_m,
            r.image_grasp.model_dump() if r.image_grasp else None,
        )

    def grasp3d(self) -> Grasp3D:
        return Grasp3D(self.center.copy(), self.axis.copy(), self.approach.copy(), self.width_m)

    def pose(self) -> np.ndarray:
        """robot_T_gripper at the grasp: x = closing axis, z = approach, origin at the jaw centre."""
        return self.grasp3d().frame()

    def approach_start(self) -> np.ndarray:
        T = self.pose()
        T[:3, 3] -= T[:3, 2] * self.approach_m
        return T

    def lift_top(self) -> np.ndarray:
        T = self.pose()
        T[2, 3] += self.lift_m
        return T

    def describe(self) -> str:
        c = self.center
        text = f"centre ({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) m, opening {self.width_m * 1000:.0f} mm"
        if self.image_grasp:
            u, v = self.image_grasp["center_px"]
            text += f", image pixel (u={u:.0f}, v={v:.0f})"
        return text


class Driver(ABC):
    name: ClassVar[str] = "driver"
    Config: ClassVar[type[DriverConfig]] = DriverConfig

    def __init__(self, config: DriverConfig, console: Console | None = None):
        self.config = config
        self.console = console or Console()

    @abstractmethod
    def start_trial(self, start: TrialStart) -> int: ...

    @abstractmethod
    def capture(self) -> Capture: ...

    @abstractmethod
    def execute(self, grasp: GraspCommand) -> Outcome: ...

    @abstractmethod
    def num_objects(self) -> int: ...

    def stop(self) -> None:
        """Halt motion now. Called from another thread than ``execute``; must not block."""

    def workspace(self) -> WorkspaceBox | None:
        """The box the server refuses grasps outside of, when ``rig serve --workspace`` is not
        given; None makes ``--workspace`` required."""
        return None

    def gripper_width_m(self) -> tuple[float, float] | None:
        """The jaw openings (low, high, metres) the server lets a grasp ask for, when ``rig serve
        --gripper-width-m`` is not given; None makes ``--gripper-width-m`` required."""
        return None

    def restore(self, start: TrialStart, ops: list[tuple], n_objects: int) -> None:
        """A restarted server's current trial: ``ops`` are its ("observe",) and ("execute", grasp,
        outcome) steps so far, ``n_objects`` the count after the last. A physical heap is still
        where it was: the default only takes the count back."""
        self._restored_count = n_objects

    def recover(self, grasp: GraspCommand) -> Outcome:
        """The outcome of a grasp that was running when the server stopped: asked from the operator."""
        return self.console.outcome(
            f"the server stopped while attempt {grasp.attempt} ({grasp.id}) was running: look at the cell",
            grasp.describe(),
        )

    def info(self) -> dict:
        """Recorded with the run: at least ``name``, ``description`` and ``execution``."""
        return {
            "name": self.name,
            "description": type(self).__doc__.strip().splitlines()[0] if type(self).__doc__ else self.name,
            "execution": "real",
        }

    def close(self) -> None:
        pass


class ArmDriverConfig(DriverConfig):
    success: str = "operator"  # "operator" (asked at the console) or "jaw_width" (sensed)
    min_held_width_m: float = 0.002  # jaw_width: jaws that stop wider than this hold something


class ArmDriver(Driver):
    """A camera and an arm. ``execute`` opens the jaws, moves to the approach start, moves linearly
    to the grasp, closes, lifts, judges success (the jaw width, or the operator), places what it
    holds, and goes home. A cell implements the primitives below."""

    Config = ArmDriverConfig

    def __init__(self, config: ArmDriverConfig, console: Console | None = None):
        super().__init__(config, console)
        self._count = 0
        self._halt = threading.Event()

    # the primitives a cell implements ------------------------------------------------------------
    @abstractmethod
    def move(self, pose: np.ndarray, linear: bool) -> None:
        """Move the gripper to robot_T_gripper ``pose`` (linearly when ``linear``)."""

    @abstractmethod
    def open_jaws(self, width_m: float) -> None: ...

    @abstractmethod
    def grasp(self) -> float:
        """Close the jaws at the gripper's force; return the jaw opening once they stop (m)."""

    @abstractmethod
    def lift(self, height_m: float) -> float:
        """Raise the gripper by ``height_m``; return the jaw opening at the top (m)."""

    @abstractmethod
    def place(self) -> None:
        """Put what the gripper holds out of the bin (and open the jaws)."""

    @abstractmethod
    def home(self) -> None: ...

    # --------------------------------------------------------------------------------------------
    def sense_success(self, width_m: float) -> bool | None:
        """Success from the jaw opening at the lift top, or None to ask the operator."""
        if self.config.success == "jaw_width":
            return width_m > self.config.min_held_width_m
        return None

    def start_trial(self, start: TrialStart) -> int:
        self._halt.clear()
        self._count = self.console.heap_count(start.key, start.objects)
        return self._count

    def num_objects(self) -> int:
        return self._count

    def restore(self, start, ops, n_objects) -> None:
        self._count = n_objects

    def stop(self) -> None:
        self._halt.set()

    def _step(self, fn, *args):
        if self._halt.is_set():
            from ..cell.messages import Refused

            raise Refused(409, "stopped", "motion halted by POST /v2/stop")
        return fn(*args)

    def execute(self, g: GraspCommand) -> Outcome:
        self._step(self.open_jaws, g.width_m)
        self._step(self.move, g.approach_start(), False)
        self._step(self.move, g.pose(), True)
        closed = self._step(self.grasp)
        top = self._step(self.lift, g.lift_m)
        held = self.sense_success(top)
        if held is None:
            outcome = self.console.outcome(
                f"attempt {g.attempt} ({g.id}): the gripper is at the lift top", g.describe()
            )
        elif held:
            outcome = Outcome(True, "success", n_lifted=1, info={"jaw_width_m": top, "sensed": "jaw_width"})
        else:
            reason = "missed" if closed <= self.config.min_held_width_m else "slipped"
            outcome = Outcome(False, reason, info={"jaw_width_m": top, "sensed": "jaw_width"})
        if outcome.success:
            self._step(self.place)
            self._count = max(0, self._count - outcome.n_lifted)
        else:
            self._step(self.open_jaws, g.width_m)
        self._step(self.home)
        return outcome
