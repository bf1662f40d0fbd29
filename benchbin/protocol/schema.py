"""The typed protocol schema. Defaults are the papers' values (shared/reference/PARAMETERS.md).

Every model forbids unknown keys so that a typo is an error, not a silently ignored setting.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator, model_validator

from ..grasping.mesh_sampler import SamplerConfig
from ..grasping.robust import QualityConfig
from ..versions import CURRENT_PROTOCOL, PROTOCOL_VERSIONS
from .defaults import with_version_defaults

SCHEMA_VERSION = CURRENT_PROTOCOL  # the version of every shipped protocol


class Strict(BaseModel):
    """Base of every section: unknown keys are errors, defaults are validated, and every field is in
    the dump (the resolved protocol that run hashes hold, benchbin/protocol/resolve.py)."""

    model_config = ConfigDict(extra="forbid", validate_default=True)


def _range(lo_min: float | None = None):
    def check(v: list[float]) -> list[float]:
        if len(v) != 2:
            raise ValueError("must be a [low, high] pair")
        if v[0] > v[1]:
            raise ValueError("low must not exceed high")
        if lo_min is not None and v[0] < lo_min:
            raise ValueError(f"values must be >= {lo_min}")
        return v

    return check


class BackendSpec(Strict):
    name: str = "pybullet"
    execution: Literal["dynamic", "quasi_static"] = "dynamic"
    params: dict[str, Any] = Field(default_factory=dict, description="backend-specific settings")


class ObjectsSpec(Strict):
    """Either a registered object set (``set``) or a folder of meshes (``path``)."""

    set: str | None = None
    split: Literal["train", "test", "all"] = "test"
    path: str | None = None
    names: list[str] | None = Field(None, description="use only these objects (errors if one is bad)")
    scale: float | None = Field(None, gt=0, description="uniform scale; None = fit the gripper")
    fit_extent_m: float = Field(0.03, gt=0, description="smallest extent after fitting to the gripper")
    max_extent_m: float = Field(0.12, gt=0, description="largest extent after fitting")
    fit_middle_max_m: float | None = Field(
        0.045,
        gt=0,
        description="middle extent capped here when fitting (null: no cap), so an object "
        "lying on any face has a horizontal extent that fits the 5 cm jaws",
    )
    density_kg_m3: float = Field(400.0, gt=0)
    layout: Literal["urdf"] | None = Field(
        None,
        description="folders only. 'urdf': every object is an X.urdf beside the meshes it names "
        "(VGN/GIGA's layout); a URDF naming a missing mesh, a mesh no URDF names, or no URDF at all is "
        "refused. Unset: any mix of meshes and URDFs (a URDF's own meshes are still not objects)",
    )
    mass_from: Literal["density", "urdf"] | None = Field(
        None,
        description="URDF objects' mass: 'density' (unset: density_kg_m3 x volume) or 'urdf' "
        "(the URDF's <inertial><mass>, unscaled, as pybullet's loadURDF gives it)",
    )

    @model_validator(mode="after")
    def _one_source(self):
        if (self.set is None) == (self.path is None):
            raise ValueError("give exactly one of 'set' (a registered object set) or 'path' (a mesh folder)")
        for key in ("layout", "mass_from"):
            if getattr(self, key) is not None and self.path is None:
                raise ValueError(f"'{key}' applies to a folder's objects: give it with 'path', not with 'set'")
        return self


class HeapSize(Strict):
    count: int | None = Field(None, gt=0, description="fixed number of objects")
    poisson: float | None = Field(None, gt=0, description="Poisson mean (resampled until >= 1)")

    @model_validator(mode="after")
    def _one(self):
        if (self.count is None) == (self.poisson is None):
            raise ValueError("give exactly one of 'count' or 'poisson'")
        return self


class Condition(Strict):
    name: str
    heap: HeapSize
    trials: int = Field(gt=0)
    objects: ObjectsSpec | None = Field(None, description="overrides the protocol's objects")

    @field_validator("name")
    @classmethod
    def _slug(cls, v: str) -> str:
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", v):
            raise ValueError("must be letters, digits, '_', '-' or '.'")
        return v


class StopSpec(Strict):
    consecutive_failures: int = Field(5, gt=0)
    max_attempts: int = Field(50, gt=0, description="the POMDP's time horizon T")
    no_grasp: Literal["attempt", "end"] | None = Field(
        None,
        description="a call that returns no grasp: 'attempt' (unset: recorded, counted apart from executed "
        "grasps, and a failure toward consecutive_failures) or 'end' (recorded the same way, then the trial "
        "ends with stop reason 'no_grasp', as a VGN/GIGA clutter-removal round does)",
    )
    failures_on: Literal["same_object", "any"] = Field(
        "same_object",
        description="how consecutive_failures counts: 'same_object' (the paper: the failures since "
        "the last success, per target object; the trial ends when one object has that many) or 'any' (that many "
        "failed attempts in a row, whatever they target: protocol version 1's default, and VGN's); see "
        "benchbin/sim/stop.py",
    )


class TimingSpec(Strict):
    robot_cycle_s: float = Field(7.2, ge=0, description="robot motion time per attempt (7.2 s is what Table 2 implies)")
    plan_timeout_s: float | None = Field(
        None,
        gt=0,
        description="longest a policy's plan may take; a slower plan is a policy_error attempt "
        "(None: no limit; see benchbin/run/timeout.py)",
    )


class ViewPoseSpec(Strict):
    """One fixed camera on a sphere around ``target_m`` (world frame, table surface z = 0), looking at
    it with world z up: polar 0 deg = straight down, azimuth from the world x axis toward y."""

    distance_m: float = Field(gt=0)
    polar_deg: float = Field(ge=0, lt=90, description="tilt from vertical (90 deg and more would look up)")
    azimuth_deg: float = 0.0
    target_m: list[float] = Field([0.0, 0.0, 0.0], description="[x, y, z] the camera looks at")

    @field_validator("target_m")
    @classmethod
    def _xyz(cls, v: list[float]) -> list[float]:
        if len(v) != 3:
            raise ValueError("must be [x, y, z]")
        return v


# camera.views: a named setting or a list of poses (errors name the branch: camera.views.named / .poses)
ViewsSetting = Annotated[
    Union[Annotated[Literal["giga_side", "vgn_multi"], Tag("named")], Annotated[list[ViewPoseSpec], Tag("poses")]],
    Discriminator(lambda v: "named" if isinstance(v, str) else "poses"),
]


class CameraSpec(Strict):
    """Per-episode camera sampling. Defaults: Dex-Net 2.1 benchmark (polar 1-10 deg, f 520-530 px)
    with the Dex-Net 2.0 camera distance and a Primesense-like 640x480 sensor."""

    distance_m: list[float] = [0.65, 0.75]
    polar_deg: list[float] = [1.0, 10.0]
    azimuth_deg: list[float] = [0.0, 360.0]
    focal_px: list[float] = [520.0, 530.0]
    width_px: int = Field(640, gt=0)
    height_px: int = Field(480, gt=0)
    cx: float | None = None
    cy: float | None = None
    views: ViewsSetting | None = Field(
        None,
        description="several cameras or a fixed one (benchbin/sim/views.py); None: one camera sampled "
        "per episode as above (Dex-Net). 'giga_side': GIGA's single side view (r = 2 s, theta = 60 deg, "
        "phi = -90 deg around the point s/3 above the workspace floor, s = sim.workspace_size_m, 0.30 m "
        "unset); 'vgn_multi': VGN's views on a circle (r = 2 s, theta = 30 deg, phi = 360 deg k/n, "
        "k = 0..n-1, n = view_count, around the workspace floor's centre); or a list of look-at poses "
        "(distance_m, polar_deg, azimuth_deg, target_m). Every view looks at its target with world z "
        "up, uses the episode's sampled intrinsics (focal_px, width_px, height_px, cx, cy) and gets its "
        "own noise draw; the first view is the primary one (Observation.depth)",
    )
    view_count: int | None = Field(None, gt=0, description="views of 'vgn_multi' (VGN's n; unset: 6)")

    @model_validator(mode="after")
    def _view_count_needs_vgn_multi(self):
        if self.view_count is not None and self.views != "vgn_multi":
            raise ValueError(f"view_count is the number of 'vgn_multi' views; views is {self.views!r}")
        return self

    @field_validator("distance_m", "focal_px")
    @classmethod
    def _positive_range(cls, v: list[float]) -> list[float]:
        return _range(1e-6)(v)

    @field_validator("polar_deg", "azimuth_deg")
    @classmethod
    def _angle_range(cls, v: list[float]) -> list[float]:
        return _range()(v)


class NoiseSpec(Strict):
    """Dex-Net 2.0 depth noise: one Gamma multiplicative factor per image, and with probability
    ``gp_prob`` a Gaussian-process field (a grid of N(0, gp_sigma_m) upsampled bicubically) added to
    pixels > 0. ``gp_grid_px`` = 12 px at full resolution matches the 8x8 grid over the 96 px crop
    that becomes the 32x32 network input (grid upsampled x4 at 32 px)."""

    enabled: bool = True
    gamma_shape: float = Field(1000.0, gt=0)
    gamma_scale: float = Field(0.001, gt=0)
    gp_sigma_m: float = Field(0.005, ge=0)
    gp_grid_px: int = Field(12, gt=0)
    gp_prob: float = Field(0.5, ge=0, le=1)
    table_calibration: bool | None = Field(
        None,
        description="the cell divides each observed image by its depth scale measured on the known "
        "background (table, bin) outside the heap's segmask (benchbin/sim/calibration.py); unset/false: "
        "the policy sees the Gamma factor, as in the paper's POMDP",
    )


class FrictionSpec(Strict):
    mean: float = 0.5
    variance: float = Field(0.1, ge=0)
    low: float = Field(0.0, ge=0)
    high: float = Field(1.0, ge=0)


VGN_WORKSPACE_M = 0.30  # VGN's workspace: 6 finger depths of its Panda hand


class BinPoseSpec(Strict):
    xy_m: list[float] = Field([0.0, 0.0], description="[x, y] of the bin's centre on the table")
    yaw_deg: float = 0.0

    @field_validator("xy_m")
    @classmethod
    def _xy(cls, v: list[float]) -> list[float]:
        if len(v) != 2:
            raise ValueError("must be [x, y]")
        return v


class BinSpec(Strict):
    """A bin: four static walls standing on the table around an inner floor of inner_size_m (the table
    itself is its floor). Walls have the trial's friction."""

    inner_size_m: list[float] = Field(
        description="[x, y] inner size (between the walls' inner faces), in the bin frame"
    )
    wall_height_m: float = Field(gt=0)
    wall_thickness_m: float = Field(0.01, gt=0)
    pose: BinPoseSpec = Field(default_factory=BinPoseSpec)

    @field_validator("inner_size_m")
    @classmethod
    def _size(cls, v: list[float]) -> list[float]:
        if len(v) != 2 or min(v) <= 0:
            raise ValueError("must be [x, y], both > 0")
        return v


class SimSpec(Strict):
    """Initial-state distribution of the heap (Dex-Net 2.1 supplement)."""

    drop_height_m: float = Field(0.2, gt=0)
    planar_range_m: float = Field(0.1, ge=0, description="objects dropped uniformly in [-r, r]^2")
    workspace_radius_m: float = Field(0.2, gt=0, description="W: objects beyond it leave or are re-dropped")
    friction: FrictionSpec = Field(default_factory=FrictionSpec)
    scene: Literal["drop", "pile", "packed"] | None = Field(
        None,
        description="how the heap is made (benchbin/sim/scenes.py): None or 'drop': the Dex-Net 2.1 drop "
        "(drop_height_m, planar_range_m); 'pile': VGN's pile (objects dropped one by one at random poses "
        "into a box that is then removed); 'packed': VGN's packed scene (objects placed upright at random "
        "xy and yaw, a placement that touches a placed object rejected, 12 placement attempts at most). "
        "pile and packed use the square workspace of workspace_size_m (0.30 m when unset)",
    )
    workspace_size_m: float | None = Field(
        None,
        gt=0,
        description="side s of a square workspace [-s/2, s/2]^2 centred on the table origin (VGN: "
        "0.30 m): an object whose centre leaves it, sinks 5 cm below the table or rises above s - 5 cm (VGN's "
        "cube [0, s]^3 with its table 5 cm above the floor) is removed at reset and, after attempts, "
        "re-dropped (drop) or removed (pile, packed, as VGN does), in place of the round workspace_radius_m "
        "rule. Unset: the round rule (pile/packed: 0.30)",
    )
    bin: BinSpec | None = Field(
        None,
        description="a static bin with walls on the table; objects are dropped "
        "inside it; seen by the camera and hit by the gripper (unset: no bin)",
    )

    def workspace_square_m(self) -> float | None:
        """Side of the square workspace in force (None: the round workspace_radius_m rule)."""
        if self.workspace_size_m is not None:
            return self.workspace_size_m
        return VGN_WORKSPACE_M if self.scene in ("pile", "packed") else None


class GripperSpec(Strict):
    """ABB YuMi parallel-jaw gripper (``yumi_metal_spline``)."""

    max_width_m: float = Field(0.05, gt=0)
    min_width_m: float = Field(0.0, ge=0)
    finger_thickness_m: float = Field(0.02, gt=0, description="along the closing axis")
    finger_breadth_m: float = Field(0.033, gt=0, description="across the closing axis")
    finger_length_m: float = Field(0.087, gt=0, description="along the approach")
    palm_size_m: list[float] = [0.09, 0.075, 0.03]
    force_n: float = Field(20.0, gt=0)
    approach_m: float = Field(0.1, gt=0, description="linear approach length")
    approach_step_m: float = Field(0.005, gt=0)
    table_offset_m: float = Field(0.005, ge=0, description="fingertips must stay this far above the table")
    finger_tip_beyond_m: float = Field(
        0.01,
        ge=0,
        description="fingertips reach this far past the grasp centre: 0.01 puts the finger under "
        "the whole of the model's 20 mm pad (the paper's finger radius 0.01 m; 0.005 in protocol version 1, "
        "which the shipped models' protocols are)",
    )
    speed_m_s: float = Field(0.5, gt=0)
    lift_m: float = Field(0.15, gt=0)
    hold_s: float = Field(0.1, ge=0)
    clip_to_table: bool | None = Field(
        None,
        description="the cell stops the approach above the table: a grasp whose fingertips would "
        "end below table + table_offset_m is raised along its approach until they end there (simulator "
        "backends; off/null by default, the paper's model judges the grasp as planned)",
    )


class PolicyEntry(Strict):
    name: str
    label: str | None = Field(None, description="name in results; defaults to the policy name")
    params: dict[str, Any] = Field(default_factory=dict)

    @property
    def key(self) -> str:
        return self.label or self.name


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


class TrainDatasetRef(Strict):
    """The dataset a training protocol reads, and the dataset protocol that builds it if missing."""

    path: str = Field(description="dataset folder, relative to the protocol file")
    protocol: str | None = Field(None, description="dataset protocol that builds it when the folder is missing")
    set: list[str] = Field(default_factory=list, description="--set overrides for that protocol")


class TrainSpec(Strict):
    """What a training protocol produces: a GQ-CNN model card + weights (``benchbin run`` then
    trains, checkpointing into ``--out`` and resuming with ``--resume``), or, with ``kind: svm`` or
    ``rf``, a baseline fitted on the fc4 features of the GQ-CNN ``init`` (card + skops parameters)."""

    model_name: str = Field(
        description="the card's name: <out_dir>/<model_name>.json + .safetensors (a baseline: + .skops)"
    )
    out_dir: str = Field("../models", description="where the model goes, relative to the protocol file")
    dataset: TrainDatasetRef
    init: str | None = Field(
        None,
        description="a model card to start from (fine-tuning), relative to the protocol "
        "file; with kind svm or rf the GQ-CNN whose fc4 features the baseline is fitted on",
    )
    split: Literal["image", "object"] = "image"
    val_fraction: float = Field(0.2, gt=0, lt=1)
    max_datapoints: int | None = Field(None, gt=0, description="use only the dataset's first N datapoints")
    config: dict[str, Any] = Field(default_factory=dict, description="benchbin.learn.train.TrainConfig fields")
    weights_dtype: Literal["fp16", "bf16"] = "bf16"
    kind: Literal["svm", "rf"] | None = Field(
        None,
        description="fit this baseline (PCA + bagged SVMs or a "
        "random forest on init's fc4 features) instead of training a GQ-CNN",
    )
    baseline: dict[str, Any] | None = Field(
        None,
        description="with kind: benchbin.learn.baselines.BaselineConfig "
        "fields (n_components 100, n_estimators 50, max_depth 10, ...)",
    )

    @field_validator("model_name")
    @classmethod
    def _slug(cls, v: str) -> str:
        return Condition._slug(v)

    @model_validator(mode="after")
    def _baseline_fields(self):
        if self.kind is None:
            if self.baseline is not None:
                raise ValueError("baseline: settings of an SVM/RF baseline, but kind is unset (svm or rf)")
            return self
        if self.init is None:
            raise ValueError(f"kind {self.kind}: init must name the GQ-CNN card whose fc4 features it is fitted on")
        if self.config:
            raise ValueError(
                f"kind {self.kind}: config holds GQ-CNN training settings ({', '.join(sorted(self.config))}); "
                "a baseline's settings go in 'baseline'"
            )
        return self


class ClassifierEntry(Strict):
    """One grasp classifier of a classification experiment (Table 1)."""

    label: str
    kind: Literal["gqcnn", "svm", "rf"] = Field(
        description="gqcnn: a trained GQ-CNN; svm/rf: fitted here on its features"
    )
    model: str = Field(description="gqcnn: its card; svm/rf: the card of the GQ-CNN whose fc4 features they use")
    build: str | None = Field(None, description="training protocol that builds 'model' when it is missing")


class ClassificationSpec(Strict):
    """Accuracy and AP of grasp classifiers on a dataset's validation split (the paper's Table 1)."""

    dataset: TrainDatasetRef
    split: Literal["image", "object"] = "image"
    val_fraction: float = Field(0.2, gt=0, lt=1)
    classifiers: list[ClassifierEntry] = Field(min_length=1)
    baseline: dict[str, Any] = Field(default_factory=dict, description="SVM/RF settings (benchbin.learn.baselines)")
    paper: Literal["table1"] | None = Field(None, description="set the paper's numbers beside ours")


class ReportSpec(Strict):
    """How ``benchbin report`` reads a trial protocol's run (all optional)."""

    reference: str | None = Field(
        None, description="policy label the others are compared against (default: the first policy)"
    )
    paper: Literal["table2", "table3", "giga"] | None = Field(
        None,
        description="set the paper's Table 2 or 3 beside ours (conditions matched by heap count), or 'giga': "
        "GIGA's Table I (RSS 2021, single view, 5 objects; GSR/DR of GIGA, VGN, GPD for sim.scene pile or packed)",
    )
    paper_policies: dict[str, str] = Field(
        default_factory=dict,
        description="policy label -> the paper's row "
        "name, where the policy's name does not say it (giga: GIGA, VGN or GPD)",
    )
    seeds: int | None = Field(
        None,
        gt=0,
        description="report GSR/DR as GIGA does, mean and std over this many seeds: each condition's "
        "trials (rounds) split by index into this many groups (trial t of T in group floor(t * seeds / T)); "
        "unset: no clutter-removal section unless paper is 'giga' (then one group)",
    )


class SequentialSpec(Strict):
    """Stop a comparison once it is resolved (benchbin/run/sequential.py): trials run in paired
    rounds of ``round_size`` per condition, each condition's ``trials`` is the most it runs, and a
    policy stops once its anytime-valid test against ``reference`` is decided at ``alpha`` (shared
    by every (condition, policy) pair of the run)."""

    reference: str = Field(description="policy label the others are compared against")
    alpha: float = Field(0.05, gt=0, lt=1, description="family-wise error rate of all the run's decisions")
    round_size: int = Field(5, gt=0, description="paired trials added per round and condition")
    metric: Literal["success_rate", "percent_cleared"] = Field(
        "success_rate",
        description="per-trial value compared: successes / executed attempts, or the fraction of the heap cleared",
    )
    margin: float | None = Field(
        None,
        gt=0,
        lt=1,
        description="equivalence margin: also stop when the difference is shown to lie inside (-margin, margin)",
    )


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
