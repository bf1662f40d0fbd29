"""The stages of ``benchbin reproduce``, in order, each one shipped protocol run through its kind
(``benchbin.kinds``) with the chain's overrides and the scale's (``scales.py``).

| stage | protocol | objects | consumes |
|---|---|---|---|
| ``dataset-dexnet20`` | ``dataset-dexnet20.yaml`` (+ ``train-dexnet20.yaml``'s dataset ``set``) | urdfs train | |
| ``train-dexnet20`` | ``train-dexnet20.yaml`` | (the dataset's) | dataset-dexnet20 |
| ``dataset-dexnet21-epsE`` | ``dataset-dexnet21.yaml`` (+ ``train-dexnet21-epsE.yaml``'s ``set``) | urdfs train | |
| ``train-dexnet21-epsE`` | ``train-dexnet21-epsE.yaml`` (fine-tuned, conv frozen) | | the 2.0 card, its dataset |
| ``train-dexnet21-supervised`` | ``train-dexnet21-supervised.yaml`` (scratch) | | the eps 0.9 dataset |
| ``train-svm``, ``train-rf`` | ``train-svm.yaml``, ``train-rf.yaml`` | | the 2.0 card, the eps 0.9 dataset |
| ``table1`` | ``table1.yaml`` | | the eps 0.9 dataset, the 2.0 card, the scratch and eps 0.9 cards |
| ``table2`` | ``table2.yaml`` | household test | the 2.0 and 2.1 cards |
| ``table2-qs`` | ``table2.yaml``, quasi-static | household test (table2's heaps) | the 2.0 and 2.1 cards |
| ``table2-mu0.5`` | ``table2.yaml``, friction 0.5 | household test (table2's heap seeds) | the 2.0 and 2.1 cards |
| ``table2-uncalibrated`` | ``table2.yaml``, uncalibrated | household test (table2's heaps) | the 2.0 and 2.1 cards |
| ``table2-supervisor`` | ``table2.yaml``, the supervisor alone | household test (table2's heaps) | |
| ``table2-random_urdfs`` | ``table2.yaml`` | random_urdfs test | the 2.0 and 2.1 cards |
| ``table3`` | ``table3.yaml`` | typical | the 2.0 and 2.1 eps 0.9 cards |

(E = 0.1, 0.5, 0.9; "urdfs train": random_urdfs' train split.) The grasp databases are no stage of
their own: the dataset stages build the
entries they need into benchbin's content-addressed cache (``benchbin.grasping.database``, keyed
by mesh and settings), as ``benchbin run`` of a dataset protocol does.

Every stage writes under the chain's folder: a dataset stage's folder is the dataset; a training
stage's folder is its run (checkpoints, ``train.json``) and its card goes to ``OUT/models/``,
never to the shipped ``models/``; a table's folder holds its run (``run/``) and ``report/``
(Table 1: ``classification.json`` and ``report.md``). The training protocols read the chain's
dataset folders (``train.dataset.protocol`` unset: a training stage never builds data itself), the
fine-tunes and baselines start from the chain's 2.0 card, and the tables' Dex-Net policies are
``gqcnn`` policies given the chain's cards (``params.model``), labelled as the shipped protocols
label them and matched to the paper's rows through ``report.paper_policies``.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import InputError
from ..shipped import protocols_dir
from .scales import Scale

DEXNET21_EPS = ("0.1", "0.5", "0.9")
MODELS = "models"  # OUT/models: the chain's model cards


@dataclass
class Chain:
    """One chain: its folder, its scale and stages, and how its stages run."""

    out: Path
    scale: Scale
    stages: list  # of Stage, in order
    workers: int = 1
    executor: str = "local"
    progress: bool = True
    device: str = "cpu"  # where the GQ-CNNs train and plan: cpu, or cuda (--device)
    _memo: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self.out = Path(self.out).resolve()

    def stage(self, name: str) -> "Stage":
        for s in self.stages:
            if s.name == name:
                return s
        raise InputError(f"unknown stage {name!r}; the stages are {', '.join(s.name for s in self.stages)}")

    @property
    def models(self) -> Path:
        return self.out / MODELS


class Stage:
    """One step of a chain. The run loop (``run.py``) uses only this interface, so tests can chain
    stages of their own; the shipped ones are the protocol stages below.

    ``inputs``: the stages whose outputs it consumes (their keys and output fingerprints are part of
    its key); ``family`` and ``unit``: what its estimate is measured in (``estimate.py``);
    ``resumable``: a killed run continues (else it restarts from an empty folder)."""

    name: str = "stage"
    inputs: tuple[str, ...] = ()
    family: str = ""
    unit: str = "unit"
    resumable: bool = True
    objects: str = ""  # which objects it uses, in words

    def work(self, chain: Chain) -> Path:
        return chain.out / self.name

    def key_material(self, chain: Chain) -> dict:
        """What the stage's result depends on besides its inputs (JSON)."""
        raise NotImplementedError

    def outputs(self, chain: Chain) -> list[Path]:
        """The files (or dataset folders) it leaves for later stages and people."""
        raise NotImplementedError

    def run(self, chain: Chain, resume: bool) -> list[str]:
        """Make the outputs; ``resume``: the same stage was killed before, continue it. Returns
        lines worth showing (what it made, warnings)."""
        raise NotImplementedError

    def units(self, chain: Chain) -> float | None:
        """How many ``unit`` it costs (None: not known yet)."""
        return None

    def clean(self, chain: Chain) -> None:
        """Remove what an earlier run of the stage left (its folder and outputs)."""
        for path in [self.work(chain), *self.outputs(chain)]:
            if path.is_dir():
                shutil.rmtree(path)
            elif path.exists():
                path.unlink()


def _json(value) -> str:
    return json.dumps(value)  # JSON is YAML: a --set value (a path quoted, whatever it holds)


class ProtocolStage(Stage):
    """A shipped protocol run through its kind, with the chain's overrides then the scale's."""

    def __init__(self, name: str, protocol: str, inputs=(), family="", unit="unit", objects="", overrides=None):
        self.name, self.protocol, self.inputs = name, protocol, tuple(inputs)
        self.family, self.unit, self.objects = family, unit, objects
        self._overrides: Callable[[Chain], list[str]] = overrides or (lambda chain: [])

    @property
    def path(self) -> Path:
        return protocols_dir() / self.protocol

    def overrides(self, chain: Chain) -> list[str]:
        return [*self._overrides(chain), *chain.scale.for_stage(self.name), *self.device_overrides(chain)]

    def device_overrides(self, chain: Chain) -> list[str]:
        """With ``chain.device`` cuda: what puts this stage's networks there (none by default)."""
        return []

    def load(self, chain: Chain):
        """The protocol with every override (schema-checked; plugins are checked before a run)."""
        from ..protocol import load_protocol

        memo_key = ("protocol", self.name)
        if memo_key not in chain._memo:
            chain._memo[memo_key] = load_protocol(self.path, self.overrides(chain))
        return chain._memo[memo_key]

    def key_material(self, chain: Chain) -> dict:
        from ..protocol.resolve import protocol_hash

        return {"protocol": self.protocol, "protocol_hash": protocol_hash(self.load(chain))}

    def run_kind(self, chain: Chain, out: Path, resume: bool) -> list[str]:
        from ..kinds.base import RunOptions
        from ..kinds.check import check_protocol, load_kind

        protocol = self.load(chain)
        check_protocol(protocol, str(self.path))
        if not resume and out.exists():  # nothing to continue: what a killed start left goes
            shutil.rmtree(out)
        opts = RunOptions(
            workers=chain.workers,
            resume=resume,
            overrides=self.overrides(chain),
            progress=chain.progress,
            executor=chain.executor,
        )
        result = load_kind(protocol).run(protocol, str(self.path), out, opts)
        return [*result.lines, *(f"warning: {w}" for w in result.warnings)]


def _complete_dataset(path: Path) -> dict | None:
    """The manifest of a complete dataset folder, else None."""
    try:
        manifest = json.loads((path / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    return manifest if manifest.get("complete") else None


class DatasetStage(ProtocolStage):
    def outputs(self, chain: Chain) -> list[Path]:
        return [self.work(chain)]

    def run(self, chain: Chain, resume: bool) -> list[str]:
        return self.run_kind(chain, self.work(chain), resume and (self.work(chain) / "manifest.json").exists())

    def expected_datapoints(self, chain: Chain) -> float | None:
        """The datapoints it makes: counted once made, else what the scale asks for (estimate.py)."""
        from .estimate import expected_datapoints

        made = _complete_dataset(self.work(chain))
        if made is not None:
            return float(made["counts"]["datapoints"])
        return expected_datapoints(self.load(chain).dataset)

    def units(self, chain: Chain) -> float | None:
        d = self.load(chain).dataset
        if d.kind == "dexnet-2.1":
            return float(d.rollouts)
        return None if d.max_datapoints is None else float(d.max_datapoints)


class TrainStage(ProtocolStage):
    """A GQ-CNN trained (or a baseline fitted) on a chain's dataset; its card goes to OUT/models."""

    def __init__(self, *args, dataset: str, **kwargs):
        super().__init__(*args, **kwargs)
        self.dataset = dataset

    def device_overrides(self, chain: Chain) -> list[str]:
        if chain.device == "cpu":
            return []
        from ..protocol import load_protocol

        if load_protocol(self.path).train.kind is not None:  # a baseline: no network to move
            return []
        return [f"train.config.device={chain.device}"]

    def card(self, chain: Chain) -> Path:
        return chain.models / f"{self.load(chain).train.model_name}.json"

    def outputs(self, chain: Chain) -> list[Path]:
        card = self.card(chain)
        companion = ".skops" if self.load(chain).train.kind is not None else ".safetensors"
        return [card, card.with_suffix(companion)]

    def run(self, chain: Chain, resume: bool) -> list[str]:
        work = self.work(chain)
        if self.load(chain).train.kind is not None:  # a baseline fit: --resume fits again
            partial = (work / "train.json").exists()
        else:
            ckpt = work / "checkpoints"
            partial = ckpt.is_dir() and any(ckpt.iterdir())
        return self.run_kind(chain, work, resume and partial)

    def units(self, chain: Chain) -> float | None:
        t = self.load(chain).train
        rows = chain.stage(self.dataset).expected_datapoints(chain)
        if rows is None:
            return None
        rows *= 1 - t.val_fraction
        if t.kind is not None:
            return rows
        return rows * int(t.config.get("epochs", 25))


class ClassificationStage(ProtocolStage):
    resumable = False  # a killed classification starts again (it fits and scores in minutes)

    def __init__(self, *args, dataset: str, **kwargs):
        super().__init__(*args, **kwargs)
        self.dataset = dataset

    def outputs(self, chain: Chain) -> list[Path]:
        from ..results.classification import PREDICTIONS

        return [self.work(chain) / name for name in ("classification.json", PREDICTIONS, "report.md")]

    def run(self, chain: Chain, resume: bool) -> list[str]:
        return self.run_kind(chain, self.work(chain), False)

    def units(self, chain: Chain) -> float | None:
        return chain.stage(self.dataset).expected_datapoints(chain)


class TrialsStage(ProtocolStage):
    """A table: its trials in ``run/``, then its report in ``report/``."""

    def outputs(self, chain: Chain) -> list[Path]:
        return [self.work(chain) / "run" / "run.json", self.work(chain) / "report" / "report.md"]

    def run(self, chain: Chain, resume: bool) -> list[str]:
        from ..report.build import ReportOptions, build_report, write_report

        run_dir = self.work(chain) / "run"
        lines = self.run_kind(chain, run_dir, resume and (run_dir / "run.json").exists())
        report_dir = self.work(chain) / "report"
        write_report(build_report([run_dir], ReportOptions()), report_dir)
        return [*lines, f"report written to {report_dir / 'report.md'}"]

    def units(self, chain: Chain) -> float | None:
        p = self.load(chain)
        return float(sum(c.trials for c in p.conditions) * len(p.policy_entries()))


class ClaimsStage(Stage):
    """The six claims' verdicts (``claims.py``, by the tests of docs/claims.md) from the tables."""

    name = "claims"
    inputs = ("table1", "table2", "table2-qs", "table3")
    family = "claims"
    unit = "claims"
    resumable = False
    objects = "(the tables' results)"

    def key_material(self, chain: Chain) -> dict:
        from .claims import RESAMPLES

        return {"claims": 2, "resamples": RESAMPLES}  # 2: C5's ranking part reads table2-qs

    def outputs(self, chain: Chain) -> list[Path]:
        return [self.work(chain) / "CLAIMS.md", self.work(chain) / "claims.json"]

    def run(self, chain: Chain, resume: bool) -> list[str]:
        from .claims import write_claims

        verdicts = write_claims(chain.out, self.work(chain))
        return [f"{v.claim} {v.verdict}: {v.title}" for v in verdicts]

    def units(self, chain: Chain) -> float | None:
        return 6.0


# --- the shipped chain --------------------------------------------------------------------------

# The paper's models learned from 1,500 meshes scaled to fit the 5 cm gripper (Dex-Net 2.0): the chain
# trains on random_urdfs' train split, fitted the same way. The household set is at real size, most of
# it wider than the jaws: its supervisor rollouts executed 1.1 actions per rollout and its image
# candidates were 0.5 % positive (docs/findings/reproduction.md), so it is evaluated on, not trained on.
TRAIN_OBJECTS = ("objects.set=random_urdfs", "objects.split=train")
HOUSEHOLD_TEST = ("objects.set=household", "objects.split=test")
# table2-qs: table2's protocol, seed and so its heaps (a slot's heap seed, dropped alike whatever
# judges the grasps) under the paper's quasi-static model, for C5's ranking part
QUASI_STATIC = ("backend.execution=quasi_static",)
# Table 2's other variants, with its seed (so its heap seeds): the friction fixed at the prior's mean
# 0.5 (the heaps then settle at that friction), the depth without the table-plane calibration (the
# paper's POMDP as it is; the same heaps), and the supervisor alone as the upper bound (the same heaps)
FIXED_FRICTION = ("sim.friction.variance=0",)
UNCALIBRATED = ("noise.table_calibration=false",)
SUPERVISOR_ONLY = ('policies=[{"name": "supervisor", "label": "Supervisor"}]', "report.reference=Supervisor")


def _with(make: Callable[[Chain], list[str]], extra: tuple[str, ...]) -> Callable[[Chain], list[str]]:
    return lambda chain: [*make(chain), *extra]


def _dataset_of(train_protocol: str) -> tuple[str, list[str]]:
    """The dataset protocol and ``set`` list a shipped training protocol builds its data with."""
    from ..protocol import load_protocol

    path = protocols_dir() / train_protocol
    ref = load_protocol(path).train.dataset
    if ref.protocol is None:
        raise InputError(f"{path}: train.dataset.protocol names no dataset protocol for the chain to build")
    return str((path.parent / ref.protocol).resolve().relative_to(protocols_dir().resolve())), list(ref.set)


def _train_overrides(dataset: str, init: str | None):
    """A training stage reads the chain's dataset (never building one) and writes to OUT/models."""

    def make(chain: Chain) -> list[str]:
        out = [
            f"train.out_dir={_json(str(chain.models))}",
            f"train.dataset.path={_json(str(chain.out / dataset))}",
            "train.dataset.protocol=null",
            "train.dataset.set=[]",
        ]
        if init is not None:
            out.append(f"train.init={_json(str(chain.models / init))}")
        return out

    return make


def _card(name: str) -> Callable[[Chain], str]:
    return lambda chain: str(chain.models / f"{name}.json")


def _policies_overrides(table: str, objects: tuple[str, ...]):
    """A table's policies with the chain's cards: ``dexnet-2.0`` and ``dexnet-2.1`` (eps E) become
    ``gqcnn`` with the chain's card, keeping their labels; the report matches them to the paper's
    rows by label."""

    def make(chain: Chain) -> list[str]:
        from ..protocol import load_protocol
        from ..report.paper import paper_row_name

        shipped = load_protocol(protocols_dir() / table)
        policies, rows = [], {}
        for entry in shipped.policy_entries():
            e = entry.model_dump()
            if e["name"] in ("dexnet-2.0", "dexnet-2.1"):
                rows[entry.key] = paper_row_name(e, {})
                params = dict(e["params"])
                eps = params.pop("eps", 0.9)
                card = "dexnet-2.0" if e["name"] == "dexnet-2.0" else f"dexnet-2.1-eps{float(eps):g}"
                params = {**params, "model": _card(card)(chain)}
                if chain.device != "cpu":
                    params["device"] = chain.device
                e = {"name": "gqcnn", "label": entry.key, "params": params}
            policies.append(e)
        report = shipped.report.model_dump() if shipped.report is not None else {}
        return [
            *objects,
            f"policies={_json(policies)}",
            f"report.paper_policies={_json({**report.get('paper_policies', {}), **rows})}",
        ]

    return make


def _table1_overrides(chain: Chain) -> list[str]:
    model20 = _card("dexnet-2.0")(chain)
    classifiers = [
        {"label": "SVM", "kind": "svm", "model": model20},
        {"label": "RF", "kind": "rf", "model": model20},
        {"label": "GQ-CNN supervised", "kind": "gqcnn", "model": _card("dexnet-2.1-supervised")(chain)},
        {"label": "GQ-CNN transfer", "kind": "gqcnn", "model": _card("dexnet-2.1-eps0.9")(chain)},
    ]
    return [
        f"classification.dataset={_json({'path': str(chain.out / 'dataset-dexnet21-eps0.9'), 'set': []})}",
        f"classification.classifiers={_json(classifiers)}",
    ]


def _household_table2(name: str, objects: str, inputs, extra: tuple[str, ...] = (), family: str = "trials"):
    """Table 2 on the household test split with the chain's cards, plus ``extra`` overrides."""
    return TrialsStage(
        name,
        "table2.yaml",
        inputs=inputs,
        family=family,
        unit="trials",
        objects=objects,
        overrides=_with(_policies_overrides("table2.yaml", HOUSEHOLD_TEST), extra),
    )


def shipped_stages() -> list[Stage]:
    """The chain of ``benchbin reproduce``, in order."""
    d20_protocol, d20_set = _dataset_of("train-dexnet20.yaml")
    stages: list[Stage] = [
        DatasetStage(
            "dataset-dexnet20",
            d20_protocol,
            family="dexnet20-datapoint",
            unit="datapoints",
            objects="random_urdfs train",
            overrides=lambda chain, s=d20_set: [*s, *TRAIN_OBJECTS],
        ),
        TrainStage(
            "train-dexnet20",
            "train-dexnet20.yaml",
            inputs=("dataset-dexnet20",),
            dataset="dataset-dexnet20",
            family="train-scratch",
            unit="crop-epochs",
            objects="random_urdfs train (its dataset)",
            overrides=_train_overrides("dataset-dexnet20", None),
        ),
    ]
    for eps in DEXNET21_EPS:
        protocol, dset = _dataset_of(f"train-dexnet21-eps{eps}.yaml")
        image = any(s.startswith("dataset.image_grasps=") for s in dset)
        stages.append(
            DatasetStage(
                f"dataset-dexnet21-eps{eps}",
                protocol,
                family="dexnet21-rollout+image" if image else "dexnet21-rollout",
                unit="rollouts",
                objects="random_urdfs train",
                overrides=lambda chain, s=dset: [*s, *TRAIN_OBJECTS],
            )
        )
    for eps in DEXNET21_EPS:
        stages.append(
            TrainStage(
                f"train-dexnet21-eps{eps}",
                f"train-dexnet21-eps{eps}.yaml",
                inputs=("train-dexnet20", f"dataset-dexnet21-eps{eps}"),
                dataset=f"dataset-dexnet21-eps{eps}",
                family="train-frozen",
                unit="crop-epochs",
                objects="random_urdfs train (its dataset)",
                overrides=_train_overrides(f"dataset-dexnet21-eps{eps}", "dexnet-2.0.json"),
            )
        )
    stages.append(
        TrainStage(
            "train-dexnet21-supervised",
            "train-dexnet21-supervised.yaml",
            inputs=("dataset-dexnet21-eps0.9",),
            dataset="dataset-dexnet21-eps0.9",
            family="train-scratch",
            unit="crop-epochs",
            objects="random_urdfs train (the eps 0.9 dataset)",
            overrides=_train_overrides("dataset-dexnet21-eps0.9", None),
        )
    )
    for kind in ("svm", "rf"):
        stages.append(
            TrainStage(
                f"train-{kind}",
                f"train-{kind}.yaml",
                inputs=("train-dexnet20", "dataset-dexnet21-eps0.9"),
                dataset="dataset-dexnet21-eps0.9",
                family="baseline-fit",
                unit="training rows",
                objects="random_urdfs train (the eps 0.9 dataset)",
                overrides=_train_overrides("dataset-dexnet21-eps0.9", "dexnet-2.0.json"),
            )
        )
    dexnet_cards = ("train-dexnet20", *(f"train-dexnet21-eps{e}" for e in DEXNET21_EPS))
    stages += [
        ClassificationStage(
            "table1",
            "table1.yaml",
            inputs=("dataset-dexnet21-eps0.9", "train-dexnet20", "train-dexnet21-supervised", "train-dexnet21-eps0.9"),
            dataset="dataset-dexnet21-eps0.9",
            family="classification",
            unit="datapoints",
            objects="random_urdfs train (the eps 0.9 dataset's validation split)",
            overrides=_table1_overrides,
        ),
        _household_table2("table2", "household test", dexnet_cards),
        _household_table2(
            "table2-qs",
            "household test (table2's heaps, the quasi-static judge)",
            dexnet_cards,
            QUASI_STATIC,
            "trials-qs",
        ),
        _household_table2(
            "table2-mu0.5", "household test (table2's heap seeds, friction fixed at 0.5)", dexnet_cards, FIXED_FRICTION
        ),
        _household_table2(
            "table2-uncalibrated",
            "household test (table2's heaps, depth as the camera gives it)",
            dexnet_cards,
            UNCALIBRATED,
        ),
        TrialsStage(
            "table2-supervisor",
            "table2.yaml",
            family="trials",
            unit="trials",
            objects="household test (table2's heaps)",
            overrides=lambda chain: [*HOUSEHOLD_TEST, *SUPERVISOR_ONLY],
        ),
        TrialsStage(
            "table2-random_urdfs",
            "table2.yaml",
            inputs=dexnet_cards,
            family="trials",
            unit="trials",
            objects="random_urdfs test",
            overrides=_policies_overrides("table2.yaml", ()),
        ),
        TrialsStage(
            "table3",
            "table3.yaml",
            inputs=("train-dexnet20", "train-dexnet21-eps0.9"),
            family="trials-typical",
            unit="trials",
            objects="typical",
            overrides=_policies_overrides("table3.yaml", ()),
        ),
        ClaimsStage(),
    ]
    return stages
