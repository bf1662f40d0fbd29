"""The ``sim`` driver: a simulator backend behind the wire protocol, so that the whole rig path
(client, server, journal, resume) runs without a robot and gives the results of a direct run.

It loads the protocol given on the server's command line (never one the client names), samples
each trial's heap itself from the condition and seed of the reset request, refuses when the
client's heap digest differs (the client runs another protocol), and executes grasps with the
protocol's execution model. Its heap survives a server restart: the journal's steps are replayed
on a fresh simulator (the simulator is deterministic under the seed), and each replayed outcome is
checked against the recorded one.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from ...backends import make_backend
from ...errors import BackendError, InputError
from ...objects import open_object_set
from ...protocol import load_protocol
from ...protocol.schema import BackendSpec
from ...sim.heap import sample_heap
from ..driver import Capture, Driver, DriverConfig, GraspCommand, TrialStart
from ...cell.messages import Refused, heap_digest
from ...cell.workspace import WorkspaceBox, default_box


class SimConfig(DriverConfig):
    protocol: str = Field(description="the protocol whose heaps, seeds and execution model the sim uses")
    set: list[str] = Field(default_factory=list, description="--set overrides of that protocol")
    backend: str | None = Field(
        None, description="the simulator backend (default: the protocol's; needed when the protocol names 'rig')"
    )
    params: dict = Field(default_factory=dict, description="that backend's params, with 'backend'")


class SimDriver(Driver):
    """A simulator backend behind the wire (the protocol's heaps, seeds and execution model)."""

    name = "sim"
    Config = SimConfig

    def __init__(self, config: SimConfig, console=None):
        super().__init__(config, console)
        protocol = load_protocol(config.protocol, config.set)
        if config.backend is not None:
            protocol = protocol.model_copy(
                update={
                    "backend": BackendSpec(
                        name=config.backend, execution=protocol.backend.execution, params=config.params
                    )
                }
            )
        elif protocol.backend.name == "rig":
            raise InputError(
                f"{config.protocol}: backend.name: the sim driver needs a simulator backend, and this "
                "protocol names 'rig'; pass --param backend=pybullet"
            )
        elif config.params:
            raise InputError("--param params=...: give it together with --param backend=NAME")
        self.protocol = protocol
        self.base_dir = Path(config.protocol).resolve().parent  # where the protocol's object sets are found
        self._backend = None  # made on first use, dropped (closed) before a replay
        self._sets: dict = {}  # object sets by their spec, opened once
        self._pending = None  # the observation the backend made at reset, served by the next capture
        self._backend_info = self.backend.info().to_dict()

    @property
    def backend(self):
        if self._backend is None:
            self._backend = make_backend(self.protocol)
        return self._backend

    def _drop_backend(self) -> None:
        if self._backend is not None:
            try:
                self._backend.close()
            finally:
                self._backend = None

    def _object_set(self, condition):
        spec = self.protocol.objects_for(condition)
        key = spec.model_dump_json()
        if key not in self._sets:
            self._sets[key] = open_object_set(spec, self.base_dir)
        return self._sets[key]

    def start_trial(self, start: TrialStart) -> int:
        cond = next((c for c in self.protocol.conditions if c.name == start.condition), None)
        if cond is None:
            raise Refused(
                409,
                "heap_mismatch",
                f"the sim's protocol {self.protocol.name!r} has no condition "
                f"{start.condition!r} (it has {[c.name for c in self.protocol.conditions]}); start "
                "`rig serve --driver sim` with the run's protocol",
            )
        objset = self._object_set(cond)
        heap = sample_heap(self.protocol, cond, objset.valid_names(), start.seed)
        mine = heap_digest(heap)
        if (start.heap_digest is not None and start.heap_digest != mine) or list(heap.objects) != start.objects:
            raise Refused(
                409,
                "heap_mismatch",
                f"trial {start.key}: the sim's protocol {self.protocol.name!r} samples "
                f"another heap for condition {start.condition!r} seed {start.seed} ({heap.objects}, digest "
                f"{mine}) than the client ({start.objects}, digest {start.heap_digest}); start "
                "`rig serve --driver sim` with the run's protocol and --set values",
            )
        self._pending = self.backend.reset(heap, [objset.asset(n) for n in heap.objects])
        return self.backend.num_objects()

    def capture(self) -> Capture:
        obs, self._pending = (self._pending or self.backend.observe()), None
        return Capture(
            obs.depth, obs.intrinsics, obs.camera_pose, obs.segmask, info={"n_objects": self.backend.num_objects()}
        )

    def execute(self, grasp: GraspCommand):
        return self.backend.execute(grasp.grasp3d())

    def num_objects(self) -> int:
        return self.backend.num_objects()

    def workspace(self) -> WorkspaceBox:
        return default_box(self.protocol)

    def gripper_width_m(self) -> tuple[float, float]:
        return 0.0, float(self.protocol.gripper.max_width_m)

    def restore(self, start: TrialStart, ops: list[tuple], n_objects: int) -> None:
        """Rebuild the heap by replaying the trial on a fresh simulator."""
        self._drop_backend()
        self.start_trial(start)
        for op in ops:
            if op[0] == "observe":
                self.capture()
                continue
            _, cmd, recorded = op
            got = self.execute(cmd)
            if (got.success, got.reason, got.n_lifted) != (
                recorded["success"],
                recorded["reason"],
                recorded["n_lifted"],
            ):
                raise BackendError(
                    f"sim replay of trial {start.key} diverged at execute {cmd.id}: recorded "
                    f"{recorded['reason']}, replayed {got.reason}"
                )
        if self.num_objects() != n_objects:
            raise BackendError(
                f"sim replay of trial {start.key} left {self.num_objects()} objects, the journal says {n_objects}"
            )

    def recover(self, grasp: GraspCommand):
        return self.execute(grasp)  # the heap is restored; the simulator gives the same outcome again

    def info(self) -> dict:
        b = self._backend_info
        return {
            "name": self.name,
            "description": f"{b['engine']} {b['version']}, {b['renderer']}",
            "execution": self.protocol.backend.execution,
            "protocol": self.protocol.name,
            "protocol_file": str(Path(self.config.protocol).resolve()),
            "backend": b,
        }

    def close(self) -> None:
        self._drop_backend()
