"""``benchbin report RUN_DIR [RUN_DIR ...]``: one report of one or several runs.

Trial runs line up by condition and policy (a policy label that appears in several runs is shown
as ``label (run)``); classification runs give Table 1. Every metric gets its 95 % cluster-bootstrap
interval; every policy is compared with the reference on the heaps both met; Holm's correction
runs over every comparison of the report. The same runs and options give byte-identical files.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError, ResultsError
from .agreement import agreement_rows
from .bootstrap import cell_intervals
from .cells import build_cells
from .compare import compare_cells
from .diff import protocol_differences
from .clutter import clutter_markdown, clutter_rows, wants_clutter
from .history import history_rows, wants_history
from .metric_registry import REGISTRY
from .paper import PAPER_TABLES, PAPER_TITLES, paper_row_name, paper_values
from .stats import holm, seeded_rng, wilson
from .tables import (
    agreement_table,
    comparisons_table,
    detail_table,
    differences_table,
    history_table,
    results_table,
    table1,
    to_markdown,
)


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

    def payload(self) -> dict:
        out = {"rows": self.rows, "comparisons": self.comparisons, "runs": self.runs}
        if self.history:
            out["history"] = self.history
        if self.clutter:
            out["clutter"] = self.clutter
        if self.classification:
            out["classification"] = self.classification
        return out

    def html(self) -> str:
        from .html import markdown_to_html

        return markdown_to_html(self.markdown, self.figures, self.title)


def _open(path: Path):
    from ..learn.classification import read_classification
    from ..results.frames import load_run

    if (path / "classification.json").exists():
        res = read_classification(path)
        for key in ("meta", "rows"):
            if key not in res:
                raise ResultsError(f"{path / 'classification.json'}: field {key!r} is missing")
        return "classification", res
    return "trials", load_run(path)


def unique_run_names(names: list[str], paths: list[Path]) -> list[str]:
    """Run names made unique: a repeated name becomes its folder's name, then gets ``#k``."""
    count = Counter(names)
    out = [n if count[n] == 1 else p.name for n, p in zip(names, paths)]
    count = Counter(out)
    return [n if count[n] == 1 else f"{n} #{i + 1}" for i, n in enumerate(out)]


def policy_labels(runs, names: list[str]) -> dict[tuple[int, str], str]:
    """(run index, policy label) -> the label a report shows: the policy's own, suffixed with its
    run's name when several runs have a policy of that label."""
    count = Counter(p for r in runs for p in r.policy_labels())
    return {(i, p): p if count[p] == 1 else f"{p} ({names[i]})" for i, r in enumerate(runs) for p in r.policy_labels()}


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


def _sequential_sections(runs) -> list[str]:
    """The sequential-trials section of each run that has one (benchbin.report.sequential_section,
    when installed: ``sequential_markdown(run) -> str | None`` with ``run`` a frames.Run)."""
    try:
        from .sequential_section import sequential_markdown
    except ImportError:
        return []
    return [text for run in runs if (text := sequential_markdown(run))]


def _wilson(row: dict, k: str, n: str) -> list[float] | None:
    w = wilson(row[k], row[n])
    return None if w is None else list(w)


def _classification_rows(res: dict, name: str) -> list[dict]:
    n = res["meta"].get("val_datapoints")
    out = []
    for r in res["rows"]:
        acc = r.get("accuracy")
        ci = wilson(round(acc * n), n) if acc is not None and n else None
        out.append({**r, "run": name, "accuracy_wilson": None if ci is None else list(ci)})
    return out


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
        row for n, o in zip(all_names, opened) if o[0] == "classification" for row in _classification_rows(o[1], n)
    ]
    class_lines = [
        _classification_line(o[1]["meta"], n, p)
        for n, o, p in zip(all_names, opened, paths)
        if o[0] == "classification"
    ]
    labels = policy_labels(runs, names)
    index_of = {n: i for i, n in enumerate(names)}

    def label_of(run_name: str, pol: str) -> str:
        return labels[(index_of[run_name], pol)]

    from .metrics import summarise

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
    md = _markdown(
        title,
        runs,
        names,
        rows,
        comparisons,
        ref_name,
        ref_how,
        agreement,
        figures,
        classification,
        class_lines,
        opt,
        _sequential_sections(runs),
        clutter_md,
        history,
    )
    return Report(title, md, figures, rows, comparisons, run_info, classification, runs, clutter, clutter_md, history)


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


FIGURE_CAPTIONS = {
    "figures/success_pph.png": "Success rate and picks per hour with 95 % intervals, per condition",
    "figures/precision_recall.png": "Precision-recall curves of q per policy (where AP is defined)",
    "figures/clearance.png": "Clearance curves: fraction of the heap removed against attempt number",
    "figures/plan_times.png": "Planning time per call, per policy",
    "figures/outcomes.png": "Outcomes by condition and policy: the share of calls to the policy that ended in "
    "success or in each failure reason",
}


def _run_lines(run, name: str) -> list[str]:
    m, p = run.meta, run.protocol
    be = m.get("backend") or {}
    objs = p.get("objects") or {}
    engine = f" / {be.get('engine')} {be.get('version')} / {be.get('renderer')}" if be.get("engine") else ""
    return [
        f"- **{name}**: `{run.path}` (created {m.get('created', '?')}, git {m.get('git_commit') or 'unknown'}, "
        f"benchbin {(m.get('versions') or {}).get('benchbin', '?')})",
        f"- backend: {be.get('name', p.get('backend', {}).get('name'))} / execution "
        f"`{p.get('backend', {}).get('execution')}`{engine}; objects: {objs.get('set') or objs.get('path')} "
        f"({objs.get('split')}); seed {m.get('seed')}; trials done {len(run.trials)} of {m.get('n_jobs', '?')}",
    ] + _machine_line(m.get("machine"))


def _machine_line(machine: dict | None) -> list[str]:
    """The CPU a run ran on (runs before run.json recorded it: nothing)."""
    if not machine:
        return []
    isa = machine.get("isa")
    return [
        f"- machine: {machine.get('cpu') or 'unknown CPU'} ({machine.get('arch')}, {machine.get('cores')} cores; "
        f"{', '.join(isa) if isa else 'instruction sets unknown'})"
    ]


def _classification_line(meta: dict, name: str, path: Path) -> str:
    rate = meta.get("val_positive_rate")
    return (
        f"- **{name}**: `{path}`: dataset `{meta.get('dataset')}`, {meta.get('train_datapoints')} training and "
        f"{meta.get('val_datapoints')} validation datapoints"
        + (f" ({100 * rate:.1f} % positive)" if rate is not None else "")
        + f", git {meta.get('git_commit') or 'unknown'}"
    )


def _markdown(
    title,
    runs,
    names,
    rows,
    comparisons,
    ref_name,
    ref_how,
    agreement,
    figures,
    classification,
    class_lines,
    opt,
    sequential,
    clutter_md=None,
    history=(),
) -> str:
    out = [f"# {title}", ""]
    for run, name in zip(runs, names):
        for prob in run.problems:
            out += [f"> incomplete run {name}: {prob}", ""]
    if runs:
        for run, name in zip(runs, names):
            out += _run_lines(run, name)
        cycle = sorted({r.protocol["timing"]["robot_cycle_s"] for r in runs})
        out += [
            "",
            "Success % and AP are over executed grasps (calls that returned no grasp are counted apart); PPH = "
            f"successes per hour at {', '.join(str(c) for c in cycle)} s of robot motion per attempt plus the measured "
            "planning time. Brackets: 95 % intervals from a cluster bootstrap over trials (attempts on one heap are "
            f"not independent; {opt.bootstrap} resamples, percentile method, seed {opt.seed}); "
            "the details table gives the Wilson interval of the success rate for reference, which treats "
            "attempts as independent.",
            "",
            "## Results",
            "",
            to_markdown(results_table(rows)),
            "",
        ]
        papers = sorted({(r.protocol.get("report") or {}).get("paper") for r in runs} & set(PAPER_TITLES))
        for t in papers:
            out += [f"Rows marked (paper): the paper's {PAPER_TITLES[t]}; N/A where the paper prints it.", ""]
        for r in rows:
            if r["ap"] is None and r["ap_reason"] and r["trials"]:
                out.append(f"- AP n/a for {r['label']} on {r['condition']}: {r['ap_reason']}")
        if clutter_md:
            out += ["", clutter_md.rstrip()]
        out += [
            "",
            f"## Comparisons with {ref_name}",
            "",
            f"Reference: {ref_name} ({ref_how}). Differences are policy minus reference over the trials on the same "
            "heap (paired by heap seed), with 95 % paired-bootstrap intervals; p: two-sided paired permutation "
            f"test (arms swapped within pairs; every swap enumerated when 2^pairs <= {opt.permutations}, marked "
            f"exact, else {opt.permutations} random swaps); p Holm: Holm's correction over all "
            f"{sum(c['p_value'] is not None for c in comparisons)} tests of this report.",
            "",
        ]
        out += [to_markdown(comparisons_table(comparisons)), ""] if comparisons else ["No comparison to make.", ""]
        out += _comparison_notes(comparisons, opt)
        out += ["## Details", "", to_markdown(detail_table(rows)), ""]
        if wants_history(history):
            out += [
                "## Success by attempt history",
                "",
                "Executed attempts on a fresh heap (the trial's first, or the one after a success) against those "
                "right after a failed grasp (calls that found no grasp are skipped). Under `quasi_static` a "
                "failed grasp leaves the heap as it was, so a policy's repeats meet the same heap; the overall "
                "success rate mixes both kinds in the share of the last column. Brackets: cluster bootstrap "
                "over trials, as above.",
                "",
                to_markdown(history_table(history)),
                "",
            ]
        out += ["## Figures", ""]
        for path in figures:
            out += [f"![{FIGURE_CAPTIONS[path]}]({path})", ""]
        if agreement:
            out += [
                "## Model agreement",
                "",
                "Executed attempts that carry the quasi-static model's verdict of the same grasp "
                "(`info.model_verdict`): dynamic outcome against the verdict.",
                "",
                to_markdown(agreement_table(agreement)),
                "",
            ]
        for text in sequential:
            out += [text.rstrip(), ""]
        if len(runs) > 1:
            diffs = protocol_differences([r.protocol for r in runs])
            out += ["## Where the protocols differ", ""]
            out += (
                [to_markdown(differences_table(diffs, names)), ""]
                if diffs
                else ["The runs' protocols are the same.", ""]
            )
    if classification:
        out += [
            "## Table 1: grasp classifiers",
            "",
            *class_lines,
            "",
            "Accuracy at q >= 0.5 (Wilson 95 % interval over the validation datapoints) and AP on the validation "
            "split; the paper's Table 1 beside ours where the protocol asks for it.",
            "",
            to_markdown(table1(classification)),
            "",
        ]
    return "\n".join(out)


def _comparison_notes(comparisons, opt) -> list[str]:
    lines = []
    for c in comparisons:
        if c["note"]:
            lines.append(f"- {c['condition']}, {c['policy']} vs {c['reference']}: {c['note']}")
        mdd = c.get("detectable_difference")
        if (
            c["metric"] == "success_rate"
            and mdd is not None
            and c["difference"] is not None
            and abs(c["difference"]) < mdd
        ):
            need = c["trials_needed"]
            lines.append(
                f"- under-powered: {c['condition']}, {c['policy']} vs {c['reference']}: {c['n_pairs']} paired trials "
                f"detect a success-rate difference of {100 * mdd:.1f} points at {100 * opt.power:.0f} % power "
                f"(alpha {opt.alpha}); the observed {100 * c['difference']:+.1f} would need "
                + (f"{need} paired trials" if need else "no finite number (no difference observed)")
            )
    return lines + [""] if lines else []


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
