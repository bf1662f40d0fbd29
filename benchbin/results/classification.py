"""A classification run's results file (``classification.json``: one row per classifier with its
accuracy, AP, split sizes and times, and the paper's Table 1 numbers where it has them), and its
Markdown table."""

from __future__ import annotations

import json
from pathlib import Path

# Table 1 of the paper (Dex-Net 2.1, 90 % noise): accuracy %, AP
PAPER_TABLE1 = {
    "SVM": (91.6, 0.56),
    "RF": (92.0, 0.59),
    "GQ-CNN supervised": (91.3, 0.58),
    "GQ-CNN transfer": (92.4, 0.64),
}
RESULTS = "classification.json"
PREDICTIONS = "predictions.npz"  # each classifier's q per validation row, labels and images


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
