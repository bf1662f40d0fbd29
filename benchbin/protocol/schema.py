"""The typed protocol schema. Defaults are the papers' values (shared/reference/PARAMETERS.md).

Every model forbids unknown keys so that a typo is an error, not a silently ignored setting.
``Protocol`` is here; its sections live beside it, a module per family, and are importable from
here as well:

- ``heap_spec.py``: the objects, heap size and conditions;
- ``camera_spec.py``: the camera, its fixed views and the depth noise;
- ``sim_spec.py``: the simulated scene (friction, workspace, bin);
- ``cell_spec.py``: the backend, gripper, stop rule, timing and policy entries;
- ``dataset_spec.py``, ``training_spec.py``: dataset, training and classification protocols;
- ``report_spec.py``: the report and the sequential stop;
- ``strict.py``: their base, ``Strict``.
"""

from __future__ import annotations

from typing import Literal, Union

from pydantic import Field, field_validator, model_validator

from ..grasping.mesh_sampler import SamplerConfig
from ..grasping.robust import QualityConfig
from ..versions import CURRENT_PROTOCOL, PROTOCOL_VERSIONS
from .camera_spec import CameraSpec, NoiseSpec, ViewPoseSpec, ViewsSetting
from .cell_spec import BackendSpec, GripperSpec, PolicyEntry, StopSpec, TimingSpec
from .dataset_spec import DatasetSpec
from .defaults import with_version_defaults
from .heap_spec import Condition, HeapSize, ObjectsSpec
from .report_spec import ReportSpec, SequentialSpec
from .sim_spec import VGN_WORKSPACE_M, BinPoseSpec, BinSpec, FrictionSpec, SimSpec
from .strict import Strict
from .training_spec import ClassificationSpec, ClassifierEntry, TrainDatasetRef, TrainSpec

__all__ = [
    "SCHEMA_VERSION",
    "VGN_WORKSPACE_M",
    "BackendSpec",
    "BinPoseSpec",
    "BinSpec",
    "CameraSpec",
    "ClassificationSpec",
    "ClassifierEntry",
    "Condition",
    "DatasetSpec",
    "FrictionSpec",
    "GripperSpec",
    "HeapSize",
    "NoiseSpec",
    "ObjectsSpec",
    "PolicyEntry",
    "Protocol",
    "ReportSpec",
    "SequentialSpec",
    "SimSpec",
    "StopSpec",
    "Strict",
    "TimingSpec",
    "TrainDatasetRef",
    "TrainSpec",
    "ViewPoseSpec",
    "ViewsSetting",
]

SCHEMA_VERSION = CURRENT_PROTOCOL  # the version of every shipped protocol


class Protocol(Strict):
    @model_validator(mode="before")
    @classmethod
    def _version_defaults(cls, data):
        """An older version's defaults laid under what the protocol sets (benchbin/protocol/defaults.py)."""
        if isinstance(data, dict):
            return with_version_defaults(data, BackendSpec.model_fields["name"].default)
        return data

    benchbin: Literal[PROTOCOL_VERSIONS] = Field(
        description="protocol version: the set of defaults the protocol is read with"
    )
    name: str
    description: str | None = None
    seed: int = 0
    backend: BackendSpec = Field(default_factory=BackendSpec)
    objects: ObjectsSpec | None = Field(None, description="required unless 'train'")
    conditions: list[Condition] = Field(default_factory=list, description="at least one unless 'dataset'")
    stop: StopSpec = Field(default_factory=StopSpec)
    timing: TimingSpec = Field(default_factory=TimingSpec)
    policies: list[Union[str, PolicyEntry]] = Field(default_factory=list, description="at least one unless 'dataset'")
    camera: CameraSpec = Field(default_factory=CameraSpec)
    noise: NoiseSpec = Field(default_factory=NoiseSpec)
    sim: SimSpec = Field(default_factory=SimSpec)
    gripper: GripperSpec = Field(default_factory=GripperSpec)
    quality: QualityConfig = Field(default_factory=QualityConfig, description="the wrench-space grasp model")
    grasp_sampler: SamplerConfig = Field(default_factory=SamplerConfig, description="the grasp database's sampler")
    dataset: DatasetSpec | None = Field(None, description="make a training dataset instead of running trials")
    train: TrainSpec | None = Field(None, description="train a GQ-CNN instead of running trials")
    classification: ClassificationSpec | None = Field(None, description="score grasp classifiers on a dataset")
    sequential: SequentialSpec | None = Field(None, description="stop each comparison once it is resolved")
    record: bool = Field(False, description="write a rerun replay (.rrd) of every trial (needs benchbin[record])")
    report: ReportSpec | None = Field(None, description="reference policy and paper table of the report")

    @model_validator(mode="after")
    def _trials_or_dataset(self):
        kinds = [k for k in ("dataset", "train", "classification") if getattr(self, k) is not None]
        if len(kinds) > 1:
            raise ValueError(f"give at most one of 'dataset', 'train' and 'classification' (got {kinds})")
        if self.objects is None and not (self.train or self.classification):
            raise ValueError("'objects' is required (only 'train' and 'classification' protocols go without)")
        if not kinds:
            for key in ("conditions", "policies"):
                if not getattr(self, key):
                    raise ValueError(
                        f"'{key}' needs at least one entry (or give 'dataset', 'train' or 'classification')"
                    )
        return self

    @model_validator(mode="after")
    def _load_test_needs_a_heap(self):
        if self.quality.resistance is not None and self.dataset is not None and self.dataset.kind == "dexnet-2.0":
            raise ValueError(
                "quality.resistance: a dexnet-2.0 dataset is labelled by robust epsilon on stable "
                "poses, without a heap to weigh the object in; the load test judges grasps on a heap "
                "(quasi_static execution, the supervisor, dexnet-2.1 datasets)"
            )
        return self

    @field_validator("name")
    @classmethod
    def _slug(cls, v: str) -> str:
        return Condition._slug(v)

    @model_validator(mode="after")
    def _report_names_policies(self):
        if self.report is not None:
            labels = [p.key for p in self.policy_entries()]
            for name in [self.report.reference, *self.report.paper_policies]:
                if name is not None and name not in labels:
                    raise ValueError(f"report names policy {name!r}, which is not one of {labels}")
            for c in self.conditions:
                if self.report.seeds is not None and c.trials < self.report.seeds:
                    raise ValueError(
                        f"report.seeds ({self.report.seeds}) needs at least that many trials per "
                        f"condition; condition {c.name!r} has {c.trials}"
                    )
        return self

    @field_validator("sequential")
    @classmethod
    def _sequential_fits(cls, v, info):
        if v is None:
            return v
        for kind in ("dataset", "train", "classification"):
            if info.data.get(kind) is not None:
                raise ValueError(f"a {kind} protocol runs no policy comparison; remove 'sequential'")
        if "policies" not in info.data:  # already failed; that error is reported
            return v
        labels = [p.key for p in info.data["policies"]]
        if v.reference not in labels:
            raise ValueError(
                f"reference {v.reference!r} is not a policy label of this protocol "
                f"(labels: {', '.join(labels) or 'none'})"
            )
        if len(labels) < 2:
            raise ValueError(f"needs at least two policies to compare (got {labels})")
        return v

    @field_validator("policies")
    @classmethod
    def _normalise(cls, v: list) -> list:
        out = [PolicyEntry(name=p) if isinstance(p, str) else p for p in v]
        seen = set()
        for p in out:
            if p.key in seen:
                raise ValueError(f"policy label {p.key!r} appears twice; give one of them a 'label'")
            seen.add(p.key)
        return out

    @field_validator("conditions")
    @classmethod
    def _unique(cls, v: list[Condition]) -> list[Condition]:
        names = [c.name for c in v]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"condition names must be unique; repeated: {sorted(dup)}")
        return v

    def policy_entries(self) -> list[PolicyEntry]:
        return list(self.policies)  # normalised by the validator

    def objects_for(self, condition: Condition) -> ObjectsSpec:
        return condition.objects or self.objects
