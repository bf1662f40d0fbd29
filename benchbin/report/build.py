"""``benchbin report RUN_DIR [RUN_DIR ...]``: one report of one or several runs.

Trial runs line up by condition and policy (a policy label that appears in several runs is shown
as ``label (run)``); classification runs give Table 1. Every metric gets its 95 % cluster-bootstrap
interval (studentized: delta-method standard errors for the ratio metrics, jackknife ones for AP:
bootstrap.py); every policy is compared with the reference on the heaps both met; Holm's correction
runs over every comparison of the report. The same runs and options give byte-identical files.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from .agreement import agreement_rows
from .bootstrap import cell_intervals, contributing_trials
from .cells import build_cells
from .classification_section import ClassificationSection, classification_rows
from .clutter import clutter_markdown, clutter_rows, wants_clutter
from .compare import compare_cells, family_power
from .history import history_rows
from .html import html_page
from .metric_registry import REGISTRY, SUCCESS_RATE
from .metrics import summarise
from .paper import PAPER_TABLES, paper_row_name, paper_values
from .section import ReportContext, Section
from .sections import FIGURE_CAPTIONS, PAYLOAD_ORDER, SECTIONS
from .run_names import policy_labels, unique_run_names  # re-exported: the report API names them
from .stats import holm, seeded_rng, wilson

# FIGURE_CAPTIONS moved to sections.py (the figures section): tests and users import it from here

__all__ = ["FIGURE_CAPTIONS", "Report", "ReportOptions", "build_report", "policy_labels", "unique_run_names"]
__all__ += ["write_report"]


@dataclass
class ReportOptions:
    reference: str | None = None  # None: the first run's protocol `report.reference`, else its first policy
    bootstrap: int = 2000  # bootstrap replicates per interval
    permutations: int = 2000  # random swaps per permutation test (all of them when 2^pairs is fewer)
    seed: int = 0
    alpha: float = 0.05
    power: float = 0.8
    figures: bool = True  # False: no figures (``report --json`` needs none)


@dataclass
class Report:
    title: str
    markdown: str
    figures: dict[str, bytes]  # path in the report folder -> PNG bytes
    rows: list[dict]
    comparisons: list[dict]
    runs: list[dict]
    classification: list[dict] = field(default_factory=list)
    trial_runs: list = field(default_factory=list, repr=False)  # the frames.Run of each entry of ``runs``
    clutter: list[dict] = field(default_factory=list)  # GSR/DR rows (benchbin/report/clutter.py)
    clutter_markdown: str | None = None  # their section of report.md (None without clutter rows)
    history: list[dict] = field(default_factory=list)  # success by attempt history (benchbin/report/history.py)
    json: dict = field(default_factory=dict, repr=False)  # what every section adds to the JSON
    context: ReportContext | None = field(default=None, repr=False)  # what the sections rendered from
    shown: tuple[Section, ...] = field(default=(), repr=False)  # the sections shown, in order

    def payload(self) -> dict:
        return self.json

    def html(self) -> str:
        return html_page(self.title, [block for s in self.shown for block in s.html(self.context)])


def _open(path: Path):
    # frames pulls in pandas: imported when a report is built, so `import benchbin` stays light
    from ..results.frames import load_run

    res = ClassificationSection.read(path)
    return ("classification", res) if res is not None else ("trials", load_run(path))


def _reference_pairs(runs, names, labels, requested: str | None):
    """(pairs of arms (run index, policy) -> reference arm, how the reference was chosen)."""
    arms = [(i, p) for i, r in enumerate(runs) for p in r.policy_labels()]
    by_label = {labels[a]: a for a in arms}
    first = runs[0].protocol
    name = requested or (first.get("report") or {}).get("reference") or runs[0].policy_labels()[0]
    how = (
        "given with --reference"
        if requested
        else (
            "the protocol's report.reference"
            if (first.get("report") or {}).get("reference")
            else "the default: the first policy of the protocol"
        )
    )
    pairs = []
    if name in by_label:  # one arm by its label in the report (e.g. "random (run-a)"): everyone against it
        ref = by_label[name]
        pairs = [(a, ref) for a in arms if a != ref]
    else:
        holders = [i for i, r in enumerate(runs) if name in r.policy_labels()]
        if not holders:
            known = ", ".join(labels[a] for a in arms)
            raise InputError(f"reference policy {name!r}: no run of this report has it (policies: {known})")
        for a in arms:
            ref = (a[0] if a[0] in holders else holders[0], name)
            if a != ref:
                pairs.append((a, ref))
    seen = set(pairs)
    for pol, n in Counter(p for _, p in arms).items():  # the same policy in several runs: later vs first
        if n > 1:
            same = [a for a in arms if a[1] == pol]
            pairs += [(a, same[0]) for a in same[1:] if (a, same[0]) not in seen]
    return pairs, name, how


def _paper(run, row: dict) -> tuple[dict | None, str | None]:
    spec = run.protocol.get("report") or {}
    table = spec.get("paper")
    if not table or table not in PAPER_TABLES:  # (GIGA's table is the clutter section's)
        return None, None
    entry = next(p for p in run.protocol["policies"] if (p["label"] or p["name"]) == row["policy"])
    name = paper_row_name(entry, spec.get("paper_policies") or {})
    cond = next(c for c in run.protocol["conditions"] if c["name"] == row["condition"])
    values = paper_values(table, name, cond)
    return values, name if values is not None else None


def _wilson(row: dict, k: str, n: str) -> list[float] | None:
    w = wilson(row[k], row[n])
    return None if w is None else list(w)


def build_report(paths: list[str | Path], options: ReportOptions | None = None) -> Report:
    import pandas as pd

    opt = options or ReportOptions()
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("no run folder given")
    opened = [_open(p) for p in paths]
    all_names = unique_run_names(
        [o[1].name if o[0] == "trials" else o[1]["meta"].get("name", p.name) for o, p in zip(opened, paths)], paths
    )
    runs = [o[1] for o in opened if o[0] == "trials"]
    names = [n for n, o in zip(all_names, opened) if o[0] == "trials"]
    classification = [
        row for n, o in zip(all_names, opened) if o[0] == "classification" for row in classification_rows(o[1], n)
    ]
    class_runs = [(n, p, o[1]["meta"]) for n, o, p in zip(all_names, opened, paths) if o[0] == "classification"]
    labels = policy_labels(runs, names)
    index_of = {n: i for i, n in enumerate(names)}

    def label_of(run_name: str, pol: str) -> str:
        return labels[(index_of[run_name], pol)]

    cells, rows = {}, []
    for i, run in enumerate(runs):
        for (cond, pol), cell in build_cells(run, names[i], lambda p, i=i: labels[(i, p)]).items():
            cells[(i, cond, pol)] = cell
        for row in summarise(run.records):
            cell = cells.get((i, row["condition"], row["policy"]))
            cis = (
                cell_intervals(cell, opt.bootstrap, seeded_rng(opt.seed, "interval", row["condition"], row["policy"]))
                if cell is not None
                else dict.fromkeys(m.name for m in REGISTRY)
            )
            paper, paper_row = _paper(run, row)
            rows.append(
                {
                    "run": names[i],
                    "label": labels[(i, row["policy"])],
                    **row,
                    "trials_with_attempts": 0 if cell is None else len(contributing_trials(SUCCESS_RATE, cell)),
                    **{m.ci_key: None if cis[m.name] is None else list(cis[m.name]) for m in REGISTRY},
                    **{m.wilson_key: _wilson(row, *m.wilson) for m in REGISTRY if m.wilson},
                    "paper": paper,
                    "paper_row": paper_row,
                }
            )
    conditions = list(dict.fromkeys(c for r in runs for c in r.condition_names()))
    order = {c: k for k, c in enumerate(conditions)}
    rows.sort(key=lambda r: order[r["condition"]])  # stable: run, then policy order within a condition

    comparisons, ref_name, ref_how = [], None, None
    if runs:
        pairs, ref_name, ref_how = _reference_pairs(runs, names, labels, opt.reference)
        for cond in conditions:
            for a, ref in pairs:
                ca, cr = cells.get((a[0], cond, a[1])), cells.get((ref[0], cond, ref[1]))
                if ca is None or cr is None:
                    continue
                rng = seeded_rng(opt.seed, "compare", cond, ca.label, cr.label)
                comparisons += compare_cells(ca, cr, opt.bootstrap, opt.permutations, rng, opt.alpha, opt.power)
        for c, p in zip(comparisons, holm([c["p_value"] for c in comparisons])):
            c["p_holm"] = p
        comparisons = family_power(comparisons, opt.alpha, opt.power)  # power of the test run, for the family

    attempts = pd.concat([r.attempts.assign(run=n) for r, n in zip(runs, names)], ignore_index=True) if runs else None
    trials = pd.concat([r.trials.assign(run=n) for r, n in zip(runs, names)], ignore_index=True) if runs else None
    agreement = agreement_rows(attempts, label_of) if runs else []
    history = history_rows(runs, names, label_of, conditions, opt.bootstrap, opt.seed)
    figures = (
        _figures(rows, cells, conditions, [labels[k] for k in labels], attempts, trials, label_of)
        if runs and opt.figures
        else {}
    )
    run_info = [{"name": n, "path": str(r.path), "problems": r.problems} for r, n in zip(runs, names)]
    title = " vs ".join(all_names)
    clutter = [
        row
        for i, r in enumerate(runs)
        if wants_clutter(r.protocol)
        for row in clutter_rows(r, names[i], lambda p, i=i: labels[(i, p)], opt.bootstrap, opt.seed)
    ]
    clutter_md = (
        clutter_markdown(
            clutter,
            {
                names[i]: ((r.protocol.get("sim") or {}).get("scene") or "none")
                if (r.protocol.get("report") or {}).get("paper") == "giga"
                else None
                for i, r in enumerate(runs)
                if wants_clutter(r.protocol)
            },
        )
        if clutter
        else None
    )
    ctx = ReportContext(
        title=title,
        options=opt,
        runs=runs,
        names=names,
        run_info=run_info,
        rows=rows,
        comparisons=comparisons,
        reference=ref_name,
        reference_how=ref_how,
        agreement=agreement,
        history=history,
        figures=figures,
        clutter=clutter,
        clutter_markdown=clutter_md,
        classification=classification,
        classification_runs=class_runs,
        label_of=label_of,
    )
    shown = tuple(s for s in SECTIONS if s.applies(ctx))
    md = "\n".join(line for s in shown for line in s.lines(ctx))
    return Report(
        title,
        md,
        figures,
        rows,
        comparisons,
        run_info,
        classification,
        runs,
        clutter,
        clutter_md,
        history,
        _payload(ctx),
        ctx,
        shown,
    )


def _payload(ctx: ReportContext) -> dict:
    """What every section adds to the JSON: the keys of PAYLOAD_ORDER first, in that order."""
    merged = {}
    for section in SECTIONS:
        merged.update(section.payload(ctx))
    return {k: merged.pop(k) for k in PAYLOAD_ORDER if k in merged} | merged


def _figures(rows, cells, conditions, labels, attempts, trials, label_of) -> dict[str, bytes]:
    from . import figures as f

    defined = {(r["condition"], r["label"]) for r in rows if r["ap"] is not None}
    return {
        "figures/success_pph.png": f.success_pph_figure(rows, conditions, labels),
        "figures/precision_recall.png": f.pr_figure(list(cells.values()), defined, conditions, labels),
        "figures/clearance.png": f.clearance_figure(attempts, trials, conditions, labels, label_of),
        "figures/plan_times.png": f.plan_time_figure(attempts, labels, label_of),
        "figures/outcomes.png": f.outcome_figure(rows),
    }


def write_report(report: Report, out_dir: Path) -> list[Path]:
    """report.md, report.html (self-contained), summary.json (the --json payload) and the PNGs."""
    out_dir = Path(out_dir)
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    written = []
    for rel, data in report.figures.items():
        (out_dir / rel).write_bytes(data)
        written.append(out_dir / rel)
    for name, text in (
        ("report.md", report.markdown),
        ("report.html", report.html()),
        ("summary.json", json.dumps(report.payload(), indent=2) + "\n"),
    ):
        (out_dir / name).write_text(text)
        written.append(out_dir / name)
    return written
