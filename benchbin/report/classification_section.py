"""Table 1 of a report: classification runs (``classification.json``, written by
``benchbin.learn.classification``): accuracy with its Wilson interval over the validation
datapoints and AP per classifier, the paper's numbers beside ours."""

from __future__ import annotations

from pathlib import Path

from ..errors import ResultsError
from ..results.classification import read_classification
from .section import ReportContext, Section
from .stats import wilson
from .tables import table1, to_markdown


def classification_rows(res: dict, name: str) -> list[dict]:
    """A classification run's rows with ``run`` and the Wilson interval of their accuracy."""
    n = res["meta"].get("val_datapoints")
    out = []
    for r in res["rows"]:
        acc = r.get("accuracy")
        ci = wilson(round(acc * n), n) if acc is not None and n else None
        out.append({**r, "run": name, "accuracy_wilson": None if ci is None else list(ci)})
    return out


def _run_line(meta: dict, name: str, path: Path) -> str:
    rate = meta.get("val_positive_rate")
    return (
        f"- **{name}**: `{path}`: dataset `{meta.get('dataset')}`, {meta.get('train_datapoints')} training and "
        f"{meta.get('val_datapoints')} validation datapoints"
        + (f" ({100 * rate:.1f} % positive)" if rate is not None else "")
        + f", git {meta.get('git_commit') or 'unknown'}"
    )


class ClassificationSection(Section):
    title = "Table 1: grasp classifiers"

    @staticmethod
    def read(path: Path) -> dict | None:
        """The classification results of a run folder (``meta``, ``rows``); None for a folder that
        holds none (a trial run)."""
        if not (path / "classification.json").exists():
            return None
        res = read_classification(path)
        for key in ("meta", "rows"):
            if key not in res:
                raise ResultsError(f"{path / 'classification.json'}: field {key!r} is missing")
        return res

    def applies(self, ctx: ReportContext) -> bool:
        return bool(ctx.classification)

    def lines(self, ctx: ReportContext) -> list[str]:
        return [
            "## Table 1: grasp classifiers",
            "",
            *(_run_line(meta, name, path) for name, path, meta in ctx.classification_runs),
            "",
            "Accuracy at q >= 0.5 (Wilson 95 % interval over the validation datapoints) and AP on the validation "
            "split; the paper's Table 1 beside ours where the protocol asks for it.",
            "",
            to_markdown(table1(ctx.classification)),
            "",
        ]

    def payload(self, ctx: ReportContext) -> dict:
        return {"classification": ctx.classification} if ctx.classification else {}
