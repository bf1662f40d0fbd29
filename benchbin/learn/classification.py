"""``benchbin run`` of a classification protocol: the paper's Table 1.

Every classifier is scored on the same validation split of one dataset (image-wise 80/20 seeded by
the protocol seed, the split the training protocols use when they share the seed): a ``gqcnn``
entry is a trained GQ-CNN card (built first with its ``build`` training protocol when missing); an
``svm``/``rf`` entry is fitted here, on the training split's fc4 features of the GQ-CNN it names
(100 principal components, then 50 bagged SVMs or a forest of 50 trees of depth 10). The run folder
gets ``run.json`` (the protocol, its hash, versions), ``classification.json`` (one row per
classifier: accuracy, AP, split sizes, fit/score times, the paper's numbers where it has them) and
``report.md``; ``benchbin report RUN_DIR`` prints the table again.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path

from ..errors import InputError, ModelError

log = logging.getLogger("benchbin.learn")

# Table 1 of the paper (Dex-Net 2.1, 90 % noise): accuracy %, AP
PAPER_TABLE1 = {
    "SVM": (91.6, 0.56),
    "RF": (92.0, 0.59),
    "GQ-CNN supervised": (91.3, 0.58),
    "GQ-CNN transfer": (92.4, 0.64),
}
RESULTS = "classification.json"


def _model_card(entry, base: Path, workers: int, executor: str, progress: bool) -> Path:
    from ..protocol import load_protocol
    from .train_protocol import _resolve, run_training

    card = _resolve(base, entry.model)
    if card.is_file():
        return card
    if entry.build is None:
        raise ModelError(f"{card}: model card not found (classifier {entry.label!r} names no 'build' protocol)")
    src = _resolve(base, entry.build)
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
    from ..dataset.reader import Dataset
    from ..protocol.resolve import protocol_hash
    from ..run.runner import _git_commit, _versions
    from .baselines import evaluate, fit_baseline, fit_params
    from .card import load_model
    from .infer import Scorer
    from .train_protocol import array_data, ensure_dataset, split_rows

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
        "protocol": json.loads(protocol.model_dump_json()),
        "protocol_hash": protocol_hash(protocol),
        "dataset": str(ds_path),
        "train_datapoints": len(tr),
        "val_datapoints": len(va),
        "val_positive_rate": float(va.label.mean()),
        "versions": _versions(),
        "git_commit": _git_commit(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    (out_dir / "run.json").write_text(json.dumps(meta, indent=2) + "\n")
    rows = []
    for entry in spec.classifiers:
        card = _model_card(entry, base, workers, executor, progress)
        t0 = time.perf_counter()
        if entry.kind == "gqcnn":
            predictor = Scorer(load_model(card))
            fit_s = 0.0
        else:
            params = fit_params(entry.kind, spec.baseline, protocol.seed, f"{source}: classification.baseline")
            predictor = fit_baseline(entry.kind, card, tr, **params)
            fit_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        scores = evaluate(predictor, va)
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
                "paper_accuracy": None if paper is None else paper[0] / 100.0,
                "paper_ap": None if paper is None else paper[1],
            }
        )
        if progress:
            print(f"{entry.label}: accuracy {scores['accuracy']:.4f}, AP {scores['ap']}", file=sys.stderr, flush=True)
    (out_dir / RESULTS).write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    (out_dir / "report.md").write_text(classification_markdown(meta, rows))
    return rows


def classification_table(rows: list[dict]) -> str:
    def pct(x):
        return "-" if x is None else f"{100 * x:.1f}"

    def ap(x):
        return "N/A" if x is None else f"{x:.2f}"

    lines = ["| Model | Accuracy % | AP | paper Accuracy % | paper AP |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['label']} | {pct(r['accuracy'])} | {ap(r['ap'])} | {pct(r['paper_accuracy'])} | "
            f"{ap(r['paper_ap'])} |"
        )
    return "\n".join(lines)


def classification_markdown(meta: dict, rows: list[dict]) -> str:
    return "\n".join(
        [
            f"# {meta['name']}",
            "",
            f"- dataset `{meta['dataset']}`: {meta['train_datapoints']} training and {meta['val_datapoints']} "
            f"validation datapoints ({100 * meta['val_positive_rate']:.1f} % positive), "
            f"git {meta.get('git_commit') or 'unknown'}",
            "- accuracy at q >= 0.5; AP = area under the precision-recall curve (scikit-learn's average precision)",
            "",
            classification_table(rows),
            "",
        ]
    )


def read_classification(run_dir: Path) -> dict | None:
    path = Path(run_dir) / RESULTS
    return json.loads(path.read_text()) if path.exists() else None
