"""The backend contract: simulators and the physical rig implement the same small interface.

    reset(heap, assets) -> Observation      build the heap of a trial (same HeapSpec for every policy)
    observe() -> Observation                a new (noisy) depth image of the current heap
    execute(grasp3d) -> Outcome             run one grasp with the protocol's execution model
    num_objects() -> int                    objects still in the heap
    state() -> SceneState                   full state, for policies that declare needs_state
    info() -> BackendInfo                   engine, version, renderer; recorded with the run
    close()

A backend whose attempts cannot be redone (a physical rig) also returns, from
``begin_trial(job, uid, run_dir)``, a journal that ``run_trial`` writes every attempt to as it
happens (benchbin/results/journal.py), sets ``max_workers = 1`` (one cell, one trial at a time),
and gives the cell back in ``end_trial()`` once the trial's record is made.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from ..types import CameraIntrinsics, Grasp3D, Observation, Outcome


class BackendConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")


@dataclass
class BackendInfo:
    name: str
    engine: str
    version: str
    renderer: str
    execution: str
    params: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class ObjectState:
    key: int  # backend's handle for the object
    name: str
    pose: np.ndarray  # world_T_body (the body frame of ObjectAsset.mesh)
    asset: Any  # ObjectAsset


@dataclass
class SceneState:
    objects: list[ObjectState]
    friction: float
    camera_pose: np.ndarray
    intrinsics: CameraIntrinsics
    table_z: float = 0.0
    obstacles: list = field(default_factory=list)  # static boxes (sim.bin walls: benchbin.sim.bins.WallBox)


class Backend(ABC):
    Config: ClassVar[type[BackendConfig]] = BackendConfig
    grants_state: ClassVar[bool] = False
    max_workers: ClassVar[int | None] = None  # trials it can run at once (None: any number of workers)
    # what outside this process it needs to run ("a rig server"), None when self-contained; the
    # conformance suite (benchbin.testing) skips backends that name something here
    requires_external: ClassVar[str | None] = None

    def __init__(self, protocol, config: BackendConfig):
        self.protocol = protocol
        self.config = config

    @classmethod
    def check_available(cls) -> None:
        """Raise MissingDependencyError when an optional package the backend needs is missing (say
        which extra installs it). Called before a backend is made and by ``benchbin validate``."""

    def begin_trial(self, job, uid: str, run_dir):
        """Called before ``reset`` with the trial's job, a fresh trial uid and the run folder (None
        outside a run). Simulators keep nothing: None. A backend that journals its attempts returns
        its journal (``uid``, ``n0``, ``attempts``, ``intend``, ``record``),
        holding the attempts a resumed trial already made."""
        return None

    def end_trial(self) -> None:
        """Called once a begun trial's record is made (not when it stops unfinished for
        ``--resume``). Simulators keep nothing; a rig gives its cell back."""

    @abstractmethod
    def reset(self, heap, assets: list) -> Observation: ...

    @abstractmethod
    def observe(self) -> Observation: ...

    @abstractmethod
    def execute(self, grasp: Grasp3D) -> Outcome: ...

    @abstractmethod
    def num_objects(self) -> int: ...

    def state(self) -> SceneState:
        raise NotImplementedError(f"{type(self).__name__} does not grant full state")

    @abstractmethod
    def info(self) -> BackendInfo: ...

    def close(self) -> None:
        pass
