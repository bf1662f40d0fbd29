"""The sections of a report, in the order it shows them (``SECTIONS``): the runs, results, clutter
removal, comparisons, details, success by attempt history, objects (by category, per object, the
paper's failure modes), neighbours (what the grasps did to the rest of the heap), figures, model
agreement, across judges (runs of one design under several judges), sequential comparison, where
the protocols differ, and Table 1 of classification runs. A new section is a ``Section``
(``section.py``) in this list; build.py assembles the report from it."""

from __future__ import annotations

from .classification_section import ClassificationSection
from .diff import protocol_differences
from .history import history_note, wants_history
from .metric_registry import METRIC
from .judges_section import JudgesSection
from .neighbours_section import NeighboursSection
from .objects_section import ObjectsSection
from .paper import PAPER_TITLES
from .section import ReportContext, Section
from .stats import MIN_TRIALS
from .sequential_section import sequential_markdown
from .tables import (
    agreement_table,
    comparisons_table,
    detail_table,
    differences_table,
    history_table,
    results_table,
    to_markdown,
)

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
    return (
        [
            f"- **{name}**: `{run.path}` (created {m.get('created', '?')}, git {m.get('git_commit') or 'unknown'}, "
            f"benchbin {(m.get('versions') or {}).get('benchbin', '?')})",
            f"- backend: {be.get('name', p.get('backend', {}).get('name'))} / execution "
            f"`{p.get('backend', {}).get('execution')}`{engine}; objects: {objs.get('set') or objs.get('path')} "
            f"({objs.get('split')}); seed {m.get('seed')}; trials done {len(run.trials)} of {m.get('n_jobs', '?')}",
        ]
        + _machine_line(m.get("machine"))
        + _inference_line(m.get("plugins"))
    )


def _inference_line(plugins: dict | None) -> list[str]:
    """What each GQ-CNN policy's network ran in (runs before run.json recorded it: nothing)."""
    parts = [
        f"{label} {inf['dtype']}{' + compile' if inf.get('compile') else ''} ({inf.get('reason') or 'no reason'})"
        for label, p in sorted((plugins or {}).items())
        if isinstance(p, dict) and isinstance(inf := p.get("inference"), dict) and inf.get("dtype")
    ]
    return [f"- inference: {'; '.join(parts)}"] if parts else []


def _machine_line(machine: dict | None) -> list[str]:
    """The CPU a run ran on (runs before run.json recorded it: nothing)."""
    if not machine:
        return []
    isa = machine.get("isa")
    return [
        f"- machine: {machine.get('cpu') or 'unknown CPU'} ({machine.get('arch')}, {machine.get('cores')} cores; "
        f"{', '.join(isa) if isa else 'instruction sets unknown'})"
    ]


class RunsSection(Section):
    """The title, incomplete runs, each run's folder, backend, objects and machine, and how to read the numbers."""

    title = "Runs"

    def lines(self, ctx: ReportContext) -> list[str]:
        out = [f"# {ctx.title}", ""]
        for run, name in zip(ctx.runs, ctx.names):
            for prob in run.problems:
                out += [f"> incomplete run {name}: {prob}", ""]
        if not ctx.runs:
            return out
        for run, name in zip(ctx.runs, ctx.names):
            out += _run_lines(run, name)
        cycle = sorted({r.protocol["timing"]["robot_cycle_s"] for r in ctx.runs})
        opt = ctx.options
        out += [
            "",
            "Success % and AP are over executed grasps (calls that returned no grasp are counted apart); PPH = "
            f"successes per hour at {', '.join(str(c) for c in cycle)} s of robot motion per attempt plus the measured "
            "planning time. Brackets: 95 % intervals from a cluster bootstrap over trials (attempts on one heap are "
            f"not independent; {opt.bootstrap} resamples, seed {opt.seed}): studentized (bootstrap-t), by delta-method "
            "standard errors for the rates and PPH and by jackknife ones for AP, for paired differences with "
            "quantiles no narrower than t with pairs - 1 degrees of freedom (coverage: docs/findings/statistics.md); "
            "the details table gives the Wilson interval of the success rate for "
            "reference, which treats attempts as independent.",
            "",
        ]
        return out + _small_n_notes(ctx)

    def payload(self, ctx: ReportContext) -> dict:
        return {"runs": ctx.run_info}


def _small_n_notes(ctx: ReportContext) -> list[str]:
    """A note naming the rows and comparisons with 2 to MIN_TRIALS - 1 trials (pairs): their intervals'
    coverage was simulated from MIN_TRIALS up only (docs/findings/statistics.md)."""
    rows = [f"{r['condition']} / {r['policy']} ({r['trials']})" for r in ctx.rows if 2 <= r["trials"] < MIN_TRIALS]
    rows += [  # the success rate's and AP's intervals are over the trials that executed a grasp
        f"{r['condition']} / {r['policy']} (success rate and AP: {r['trials_with_attempts']} of {r['trials']} "
        "trials executed a grasp)"
        for r in ctx.rows
        if r["trials"] >= MIN_TRIALS and 2 <= r.get("trials_with_attempts", r["trials"]) < MIN_TRIALS
    ]
    pairs = sorted(
        {
            f"{c['condition']} / {c['policy']} vs {c['reference']} ({c['n_pairs']} pairs)"
            for c in ctx.comparisons
            if 2 <= c["n_pairs"] < MIN_TRIALS
        }
    )
    if not rows and not pairs:
        return []
    return [
        f"> Fewer than {MIN_TRIALS} trials: {', '.join(rows + pairs)}. Their intervals are shown but n is too small "
        f"for them: coverage is checked from {MIN_TRIALS} trials up (below that the percentile bootstrap covered "
        "0.80-0.85 and these intervals of rates and differences 0.93-0.97 in simulation, but nothing is "
        "promised); with 2-4 trials an interval is often the whole range of the metric, or absent.",
        "",
    ]


class TrialSection(Section):
    """A section of trial runs: shown when the report has one."""

    def applies(self, ctx: ReportContext) -> bool:
        return bool(ctx.runs)


class ResultsSection(TrialSection):
    title = "Results"

    def lines(self, ctx: ReportContext) -> list[str]:
        out = ["## Results", "", to_markdown(results_table(ctx.rows)), ""]
        papers = sorted({(r.protocol.get("report") or {}).get("paper") for r in ctx.runs} & set(PAPER_TITLES))
        for t in papers:
            out += [f"Rows marked (paper): the paper's {PAPER_TITLES[t]}; N/A where the paper prints it.", ""]
        for m in METRIC.values():
            if m.undefined_key:
                out += [
                    f"- {m.short} n/a for {r['label']} on {r['condition']}: {r[m.undefined_key]}"
                    for r in ctx.rows
                    if r[m.name] is None and r[m.undefined_key] and r["trials"]
                ]
        return out

    def payload(self, ctx: ReportContext) -> dict:
        return {"rows": ctx.rows}


class ClutterSection(TrialSection):
    title = "Clutter removal (VGN/GIGA metrics)"

    def applies(self, ctx: ReportContext) -> bool:
        return bool(ctx.clutter)

    def lines(self, ctx: ReportContext) -> list[str]:
        return ["", ctx.clutter_markdown.rstrip()]

    def payload(self, ctx: ReportContext) -> dict:
        return {"clutter": ctx.clutter} if ctx.clutter else {}


class ComparisonsSection(TrialSection):
    title = "Comparisons"

    def lines(self, ctx: ReportContext) -> list[str]:
        opt, comparisons = ctx.options, ctx.comparisons  # family_power ran in build_report
        out = [
            "",
            f"## Comparisons with {ctx.reference}",
            "",
            f"Reference: {ctx.reference} ({ctx.reference_how}). Differences are policy minus reference over the "
            "trials on the same heap (paired by heap seed), with 95 % paired-bootstrap intervals; p: two-sided paired "
            f"permutation test (arms swapped within pairs; every swap enumerated when 2^pairs <= {opt.permutations}, "
            f"marked exact, else {opt.permutations} random swaps); p Holm: Holm's correction over all "
            f"{sum(c['p_value'] is not None for c in comparisons)} tests of this report.",
            "",
        ]
        out += [to_markdown(comparisons_table(comparisons)), ""] if comparisons else ["No comparison to make.", ""]
        return out + _comparison_notes(comparisons, opt)

    def payload(self, ctx: ReportContext) -> dict:
        return {"comparisons": ctx.comparisons}


def _comparison_notes(comparisons, opt) -> list[str]:
    lines = []
    for c in comparisons:
        who = f"{c['condition']}, {c['policy']} vs {c['reference']}"
        if c["note"]:
            lines.append(f"- {who}: {c['note']}")
        lines += _reach_notes(c, who, opt.alpha)
        mdd = c.get("detectable_difference")
        if METRIC[c["metric"]].power and mdd is not None and c["difference"] is not None and abs(c["difference"]) < mdd:
            need = c["trials_needed"]
            lines.append(
                f"- under-powered: {who}: {c['n_pairs']} paired trials detect a success-rate difference of "
                f"{100 * mdd:.1f} points at {100 * opt.power:.0f} % power (exact paired test at alpha "
                f"{opt.alpha} / {c['holm_family']}, Holm's first step over the report's tests); the observed "
                f"{100 * c['difference']:+.1f} would need "
                + (f"{need} paired trials" if need else "no finite number (no difference observed)")
            )
    return lines + [""] if lines else []


def _reach_notes(c: dict, who: str, alpha: float) -> list[str]:
    """The flags of a comparison whose smallest attainable p (``min_p``) cannot reach alpha, or not
    alpha / family (Holm's first step), whatever its difference."""
    p, fam, name = c.get("min_p"), c.get("holm_family") or 1, METRIC[c["metric"]].short
    if p is None:
        return []
    if p > alpha * (1 + 1e-12):
        return [
            f"- cannot reach p <= {alpha}: {who}, {name}: with {c['n_pairs']} pairs the smallest p is {p:.3g}, "
            "whatever the difference"
        ]
    if fam > 1 and p * fam > alpha * (1 + 1e-12):
        return [
            f"- cannot reach Holm-adjusted p <= {alpha} unless other tests are rejected first: {who}, {name}: with "
            f"{c['n_pairs']} pairs the smallest p is {p:.3g}, {fam} x {p:.3g} = {min(1.0, fam * p):.3g} over the "
            f"{fam} tests"
        ]
    return []


class DetailsSection(TrialSection):
    title = "Details"

    def lines(self, ctx: ReportContext) -> list[str]:
        return ["## Details", "", to_markdown(detail_table(ctx.rows)), ""]


class HistorySection(TrialSection):
    title = "Success by attempt history"

    def applies(self, ctx: ReportContext) -> bool:
        return bool(ctx.runs) and wants_history(ctx.history)

    def lines(self, ctx: ReportContext) -> list[str]:
        return [
            "## Success by attempt history",
            "",
            "Executed attempts on a fresh heap (the trial's first, or the one after a success) against those "
            "right after a failed grasp (calls that found no grasp are skipped). Under `quasi_static` a "
            "failed grasp leaves the heap as it was, so a policy's repeats meet the same heap; the overall "
            "success rate mixes both kinds in the share of the last column. Brackets: studentized cluster "
            "bootstrap over trials, as for the success rate above.",
            "",
            to_markdown(history_table(ctx.history)),
            "",
        ] + history_note(ctx.history)

    def payload(self, ctx: ReportContext) -> dict:
        return {"history": ctx.history} if ctx.history else {}


class FiguresSection(TrialSection):
    title = "Figures"

    def lines(self, ctx: ReportContext) -> list[str]:
        out = ["## Figures", ""]
        for path in ctx.figures:
            out += [f"![{FIGURE_CAPTIONS[path]}]({path})", ""]
        return out


class AgreementSection(TrialSection):
    title = "Model agreement"

    def applies(self, ctx: ReportContext) -> bool:
        return bool(ctx.runs) and bool(ctx.agreement)

    def lines(self, ctx: ReportContext) -> list[str]:
        return [
            "## Model agreement",
            "",
            "Executed attempts that carry the quasi-static model's verdict of the same grasp "
            "(`info.model_verdict`): dynamic outcome against the verdict.",
            "",
            to_markdown(agreement_table(ctx.agreement)),
            "",
        ]


class SequentialSection(TrialSection):
    """Each sequential run's section (``sequential_section.py``)."""

    title = "Sequential comparison"

    def applies(self, ctx: ReportContext) -> bool:
        return any(run.meta.get("sequential") for run in ctx.runs)

    def lines(self, ctx: ReportContext) -> list[str]:
        texts = [text for run in ctx.runs if (text := sequential_markdown(run))]
        return [line for text in texts for line in (text.rstrip(), "")]


class DifferencesSection(TrialSection):
    title = "Where the protocols differ"

    def applies(self, ctx: ReportContext) -> bool:
        return len(ctx.runs) > 1

    def lines(self, ctx: ReportContext) -> list[str]:
        diffs = protocol_differences([r.protocol for r in ctx.runs])
        return ["## Where the protocols differ", ""] + (
            [to_markdown(differences_table(diffs, ctx.names)), ""]
            if diffs
            else ["The runs' protocols are the same.", ""]
        )


SECTIONS: tuple[Section, ...] = (
    RunsSection(),
    ResultsSection(),
    ClutterSection(),
    ComparisonsSection(),
    DetailsSection(),
    HistorySection(),
    ObjectsSection(),
    NeighboursSection(),
    FiguresSection(),
    AgreementSection(),
    JudgesSection(),
    SequentialSection(),
    DifferencesSection(),
    ClassificationSection(),
)
# summary.json's keys in this order first (the order of before), any other section's after them
PAYLOAD_ORDER = ("rows", "comparisons", "runs", "history", "clutter", "classification")
