"""The three scales of ``benchbin reproduce``: per stage, the ``--set`` overrides laid over the
shipped protocol (after the chain's own overrides: its object sets, its folders and models).

- ``smoke``: the whole chain in minutes on 2 cores, for tests and a first look: a few objects of each
  set, a few hundred datapoints, a handful of rollouts, 1 epoch, 1 trial per heap size of 2-3
  objects. Its numbers mean nothing; it checks that every stage runs and hands on what the next needs.
- ``reduced``: the shipped protocols as they are (Dex-Net 2.0 on every random_urdfs train object, 5
  cameras and 50 grasps per stable pose: 239,605 datapoints; the 2.1
  datasets at 2,000 / 2,000 / 4,000 rollouts with 5 image candidates per state, 10 epochs, Table 2's
  5 x 20 and 10 x 10 trials, Table 3's 5 + 5): today's shipped scale, on the chain's objects.
- ``paper``: the paper's sizes: Dex-Net 2.0 data toward 6.7 million datapoints (10 stable poses,
  50 cameras a pose, 100 sampled grasps a pose, stopping at 6,700,000) trained 5 epochs; 10,000
  rollouts per eps of the paper's dataset (executed actions only, no image candidates); the
  fine-tunes' 10 epochs and the scratch network's 25 (as the shipped protocols); the tables' trials
  as the paper's (the shipped protocols').

Every scale trains on random_urdfs' train split (fitted to the gripper, as the paper's training
meshes) and evaluates on the household set's test split (Table 2), random_urdfs' test split
(Table 2's second set) and the typical set (Table 3): the stages hold those
(``stages.py``); ``smoke`` narrows each to a few named objects.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from ..errors import InputError


@dataclass(frozen=True)
class Scale:
    name: str
    summary: str
    overrides: dict[str, tuple[str, ...]] = field(default_factory=dict)  # stage name -> --set texts

    def for_stage(self, stage: str) -> list[str]:
        return list(self.overrides.get(stage, ()))


def _names(names: list[str]) -> str:
    return "objects.names=" + json.dumps(names)  # JSON, so that YAML reads '000' as a name, not 0


# smoke's objects: a few of each set (random_urdfs' fitted to the 5 cm jaws), so that a few trials grasp something
SMOKE_TRAIN_OBJECTS = ["001", "002", "003", "004", "005", "006", "007", "009"]
SMOKE_TEST_OBJECTS = ["toothbrush_00", "marker_00", "soap_00", "toy_block_00"]
SMOKE_RANDOM_URDFS = ["000", "010", "020", "030"]
SMOKE_TYPICAL = ["toothbrush", "soap_bar", "toy_block", "tv_remote"]

# fp32: every CPU runs it; batches of 16: the smoke datasets hold a few hundred datapoints
_SMOKE_TRAIN_GQCNN = ("train.config.epochs=1", "train.config.bf16=false", "train.config.batch_size=16")
_SMOKE_FINETUNE = _SMOKE_TRAIN_GQCNN  # the four symmetries cached, as the fine-tunes at every scale
_SMOKE_ROLLOUTS = (
    _names(SMOKE_TRAIN_OBJECTS),
    "dataset.rollouts=16",
    "dataset.heap_poisson=3",
    "stop.max_attempts=10",
)
# 5 SVMs or trees (each SVM on a bootstrap of every training row: max_samples 1000 > the rows)
_SMOKE_BASELINE = ("train.baseline.feature_dtype=fp32", "train.baseline.n_estimators=5")
_SMOKE_TRIALS = (
    'conditions=[{"name": "heap5", "heap": {"count": 2}, "trials": 1}, '
    '{"name": "heap10", "heap": {"count": 3}, "trials": 1}]',
    "stop.max_attempts=2",
)
_SMOKE_TRIALS_T3 = (
    'conditions=[{"name": "heap10", "heap": {"count": 2}, "trials": 1}, '
    '{"name": "heap20", "heap": {"count": 3}, "trials": 1}]',
    "stop.max_attempts=2",
)

SMOKE = Scale(
    "smoke",
    "minutes: a few objects, hundreds of datapoints, 16 rollouts per eps, 1 epoch, 1 trial per heap size",
    {
        "dataset-dexnet20": (
            _names(SMOKE_TRAIN_OBJECTS),
            "dataset.max_poses=2",
            "dataset.cameras_per_pose=3",
            "dataset.pose_grasps=30",
            "dataset.max_datapoints=400",
        ),
        "train-dexnet20": _SMOKE_TRAIN_GQCNN,
        "dataset-dexnet21-eps0.1": _SMOKE_ROLLOUTS,
        "dataset-dexnet21-eps0.5": _SMOKE_ROLLOUTS,
        "dataset-dexnet21-eps0.9": _SMOKE_ROLLOUTS,
        "train-dexnet21-eps0.1": _SMOKE_FINETUNE,
        "train-dexnet21-eps0.5": _SMOKE_FINETUNE,
        "train-dexnet21-eps0.9": _SMOKE_FINETUNE,
        "train-dexnet21-supervised": _SMOKE_TRAIN_GQCNN,
        "train-svm": _SMOKE_BASELINE,
        "train-rf": _SMOKE_BASELINE,
        "table1": ("classification.baseline.n_estimators=5",),
        # Table 2 and its variants on the household test split
        **dict.fromkeys(
            ("table2", "table2-qs", "table2-mu0.5", "table2-uncalibrated", "table2-supervisor"),
            (*_SMOKE_TRIALS, _names(SMOKE_TEST_OBJECTS)),
        ),
        "table2-random_urdfs": (*_SMOKE_TRIALS, _names(SMOKE_RANDOM_URDFS)),
        "table3": (*_SMOKE_TRIALS_T3, _names(SMOKE_TYPICAL)),
    },
)

REDUCED = Scale(
    "reduced",
    "the shipped protocols' sizes: Dex-Net 2.0 on 239,605 datapoints, 2,000 / 2,000 / 4,000 rollouts with "
    "image candidates, 10 epochs, the tables' shipped trials",
)

_PAPER_ROLLOUTS = ("dataset.rollouts=10000", "dataset.image_grasps=null")  # the paper's dataset: actions only

PAPER = Scale(
    "paper",
    "the paper's sizes: Dex-Net 2.0 toward 6.7 million datapoints and 5 epochs, 10,000 rollouts per eps "
    "(executed actions only), 10 fine-tuning and 25 scratch epochs, the paper's trials",
    {
        "dataset-dexnet20": (
            "dataset.max_datapoints=6700000",
            "dataset.max_poses=10",
            "dataset.cameras_per_pose=50",
            "dataset.pose_grasps=100",
        ),
        "train-dexnet20": ("train.config.epochs=5",),
        "dataset-dexnet21-eps0.1": _PAPER_ROLLOUTS,
        "dataset-dexnet21-eps0.5": _PAPER_ROLLOUTS,
        "dataset-dexnet21-eps0.9": _PAPER_ROLLOUTS,
    },
)

SCALES = {s.name: s for s in (SMOKE, REDUCED, PAPER)}


def scale_named(name: str) -> Scale:
    """The scale called ``name``; InputError listing the scales otherwise."""
    try:
        return SCALES[name]
    except KeyError:
        raise InputError(f"unknown scale {name!r}; the scales are {', '.join(SCALES)}") from None
