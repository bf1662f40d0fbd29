"""The protocol section of a dataset protocol: the Dex-Net 2.0 or 2.1 training dataset it makes."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from .cell_spec import PolicyEntry
from .strict import Strict


class DatasetSpec(Strict):
    """What a dataset protocol produces (``benchbin run`` then writes a dataset, not a run).

    ``dexnet-2.0``: singulated objects of the object set in their stable poses on the table, each
    seen by ``cameras_per_pose`` sampled cameras; every grasp near-parallel to the table and
    collision-free (table included) becomes a datapoint labelled robust epsilon > delta.
    ``dexnet-2.1``: ``rollouts`` rollouts of the supervisor in the heap POMDP (Poisson
    ``heap_poisson`` objects, quasi-static transitions, the protocol's ``stop`` rule as the
    horizon) with noise injection ``eps`` = the probability of a random action; every executed
    action becomes a datapoint labelled by its reward."""

    kind: Literal["dexnet-2.0", "dexnet-2.1"]
    max_datapoints: int | None = Field(None, gt=0, description="stop after exactly this many datapoints")
    shard_size: int = Field(10000, gt=0, description="datapoints per shard file")
    # dexnet-2.1
    eps: float = Field(0.9, ge=0, le=1, description="probability of a random action (Table 1's eps)")
    rollouts: int = Field(10000, gt=0)
    heap_poisson: float = Field(5.0, gt=0, description="lambda of the initial heap size")
    image_grasps: int | None = Field(
        None,
        gt=0,
        description="2.1: also this many of the image policies' own "
        "candidates per state, labelled by the quasi-static model, unexecuted "
        "(unset: the paper's dataset, executed actions only)",
    )
    rollout_policy: PolicyEntry | None = Field(
        None,
        description="2.1: roll out this registered policy instead of the noise-injected supervisor "
        "(on-policy data, as DAgger collects it: the learner's own actions, labelled by their reward; "
        "unset: the paper's supervisor rollouts). 'eps' does not apply and may not be set with it",
    )
    # dexnet-2.0
    min_pose_probability: float = Field(0.01, ge=0, le=1)
    max_poses: int = Field(10, gt=0, description="most probable stable poses kept per object")
    cameras_per_pose: int = Field(10, gt=0)
    pose_grasps: int = Field(
        100, ge=0, description="grasps sampled per stable pose with the axis parallel to the table"
    )
    max_axis_tilt_deg: float = Field(
        5.0, ge=0, le=90, description="database grasps kept when this near the table plane"
    )

    @field_validator("rollout_policy", mode="before")
    @classmethod
    def _policy_by_name(cls, v):
        return {"name": v} if isinstance(v, str) else v

    @model_validator(mode="after")
    def _image_grasps_are_rollout_states(self):
        if self.image_grasps is not None and self.kind != "dexnet-2.1":
            raise ValueError(
                f"image_grasps = {self.image_grasps}: only a dexnet-2.1 dataset has rollout states "
                f"to draw image candidates from (kind is {self.kind})"
            )
        if self.rollout_policy is not None:
            if self.kind != "dexnet-2.1":
                raise ValueError(f"rollout_policy: only a dexnet-2.1 dataset has rollouts (kind is {self.kind})")
            if "eps" in self.model_fields_set:
                raise ValueError(
                    f"eps = {self.eps}: the noise injection of the supervisor's rollouts; a dataset "
                    f"with a rollout_policy ({self.rollout_policy.key!r}) rolls out that policy "
                    f"instead: remove one of them"
                )
        return self
