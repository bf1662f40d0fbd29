"""The classification kind: the paper's Table 1.

Every classifier is scored on the same validation split of one dataset (image-wise 80/20 seeded by
the protocol seed, the split the training protocols use when they share the seed): a ``gqcnn``
entry is a trained GQ-CNN card (built first with its ``build`` training protocol when missing); an
``svm``/``rf`` entry is fitted here, on the training split's fc4 features of the GQ-CNN it names
(100 principal components, then 50 bagged SVMs or a forest of 50 trees of depth 10; with
``classification.baseline.tune`` on, the settings the paper leaves unsaid are swept on a selection
split of the training split first, ``benchbin.learn.baseline_fit``: the chosen values are printed
and the row records the sweep under ``tuning``). The run folder gets ``run.json`` (the protocol, its
hash, versions), ``classification.json`` (one row per classifier: accuracy, AP, split sizes,
fit/score times, the paper's numbers where it has them, ``benchbin.results.classification``) and
``report.md``; ``benchbin report RUN_DIR`` prints the table again.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from ..dataset.reader import Dataset
from ..errors import InputError, ModelError, ProtocolError
from ..learn.baselines import fit_baseline, fit_params, prediction_scores, predictions
from ..learn.card import load_model
from ..learn.infer import Scorer
from ..protocol import load_protocol
from ..protocol.resolve import protocol_hash, resolve
from ..provenance import git_commit, versions
from ..results.classification import PAPER_TABLE1, PREDICTIONS, RESULTS, classification_markdown
from .base import RunResult, ProtocolKind, RunOptions
from .train import run_training
from .train_inputs import array_data, ensure_dataset, resolve_path, split_rows

log = logging.getLogger("benchbin.learn")


class ClassificationKind(ProtocolKind):
    name = "classification"
    section = "classification"

    def check(self, protocol, file: str, base_dir: Path) -> dict:
        c = protocol.classification
        for kind in sorted({e.kind for e in c.classifiers} - {"gqcnn"}):
            fit_params(kind, c.baseline, protocol.seed, f"{file}: classification.baseline")
        ds = base_dir / c.dataset.path
        if not (ds / "manifest.json").exists() and c.dataset.protocol is None:
            raise ProtocolError(file, "classification.dataset", f"{ds} is not a dataset and no 'protocol' builds it")
        for i, e in enumerate(c.classifiers):
            if not (base_dir / e.model).is_file():
                if e.build is None:
                    raise ProtocolError(
                        file,
                        f"classification.classifiers.{i}.model",
                        "model card not found and no 'build' protocol trains it",
                        e.model,
                    )
                if not (base_dir / e.build).is_file():
                    raise ProtocolError(file, f"classification.classifiers.{i}.build", "file not found", e.build)
        return {}

    def describe(self, protocol, summary: dict) -> list[str]:
        c = protocol.classification
        return [
            f"  name: {summary['name']}, scores {', '.join(e.label for e in c.classifiers)} on the dataset "
            f"{c.dataset.path} ({c.split}-wise {1 - c.val_fraction:.0%}/{c.val_fraction:.0%} split), seed "
            f"{protocol.seed}"
        ]

    def run(self, protocol, source: str, out: Path, opts: RunOptions) -> RunResult:
        t0 = time.perf_counter()
        run_classification(protocol, source, out, workers=opts.workers, progress=opts.progress, executor=opts.executor)
        return RunResult(
            path=Path(out),
            lines=[f"classification run written to {out} in {time.perf_counter() - t0:.1f} s"],
            report_dir=Path(out),
        )


def _model_card(entry, base: Path, workers: int, executor: str, progress: bool) -> Path:
    card = resolve_path(base, entry.model)
    if card.is_file():
        return card
    if entry.build is None:
        raise ModelError(f"{card}: model card not found (classifier {entry.label!r} names no 'build' protocol)")
    src = resolve_path(base, entry.build)
    log.warning("training %s with %s first", card, src)
    proto = load_protocol(src)
    built = run_training(
        proto,
        str(src),
        base / ".." / "results" / f"{proto.name}",
        workers=workers,
        progress=progress,
        executor=executor,
    )
    if built.resolve() != card.resolve():
        raise ModelError(f"{src}: builds {built}, but classifier {entry.label!r} expects {card}")
    return card


def run_classification(
    protocol, source: str, out_dir: Path, workers: int = 1, progress: bool = True, executor: str = "local"
) -> list[dict]:
    spec = protocol.classification
    base = Path(source).resolve().parent
    out_dir = Path(out_dir)
    if (out_dir / RESULTS).exists():
        raise InputError(f"{out_dir}: holds a classification run already; pick another --out")
    out_dir.mkdir(parents=True, exist_ok=True)
    ds_path = ensure_dataset(spec, base, workers, executor, progress)
    ds = Dataset.open(ds_path)
    train_rows, val_rows = split_rows(ds, spec, protocol.seed)
    tr = array_data(ds, train_rows, f"{ds_path} (train)")
    va = array_data(ds, val_rows, f"{ds_path} (validation)")
    meta = {
        "name": protocol.name,
        "kind": "classification",
        "protocol_file": str(Path(source).resolve()),
        "protocol": resolve(protocol),
        "protocol_resolved": True,
        "protocol_hash": protocol_hash(protocol),
        "dataset": str(ds_path),
        "train_datapoints": len(tr),
        "val_datapoints": len(va),
        "val_positive_rate": float(va.label.mean()),
        "versions": versions(),
        "git_commit": git_commit(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    (out_dir / "run.json").write_text(json.dumps(meta, indent=2) + "\n")
    rows, scored = [], []
    for entry in spec.classifiers:
        card = _model_card(entry, base, workers, executor, progress)
        t0 = time.perf_counter()
        tuning = None
        if entry.kind == "gqcnn":
            predictor = Scorer(load_model(card))
            fit_s = 0.0
        else:
            params = fit_params(entry.kind, spec.baseline, protocol.seed, f"{source}: classification.baseline")
            predictor = fit_baseline(entry.kind, card, tr, **params)
            fit_s = time.perf_counter() - t0
            tuning = predictor.fit_info.tuning
            if progress and tuning is not None:
                print(f"{entry.label}: {tuning.summary()}", file=sys.stderr, flush=True)
        t1 = time.perf_counter()
        q = predictions(predictor, va)
        scores = prediction_scores(q, va.label)
        scored.append(q)
        paper = PAPER_TABLE1.get(entry.label) if spec.paper == "table1" else None
        rows.append(
            {
                "label": entry.label,
                "kind": entry.kind,
                "model": str(card),
                "accuracy": scores["accuracy"],
                "ap": scores["ap"],
                "fit_s": fit_s,
                "score_s": time.perf_counter() - t1,
                "tuning": None if tuning is None else tuning.model_dump(mode="json"),
                "paper_accuracy": None if paper is None else paper[0] / 100.0,
                "paper_ap": None if paper is None else paper[1],
            }
        )
        if progress:
            print(f"{entry.label}: accuracy {scores['accuracy']:.4f}, AP {scores['ap']}", file=sys.stderr, flush=True)
    # every classifier's q per validation row, with the rows' labels and images: what a paired
    # bootstrap of AP over images needs (benchbin.reproduce.claims)
    np.savez_compressed(
        out_dir / PREDICTIONS,
        label=va.label,
        group=ds.index["image_id"].to_numpy()[val_rows],
        classifiers=json.dumps([e.label for e in spec.classifiers]),
        **{f"q{i}": q for i, q in enumerate(scored)},
    )
    (out_dir / RESULTS).write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    (out_dir / "report.md").write_text(classification_markdown(meta, rows))
    return rows
