"""``benchbin agreement RUN_DIR [RUN_DIR ...] [--by policy|condition|friction] [--json]``: how far the
quasi-static model's verdicts agree with the dynamic outcomes of the same grasps.

``benchbin agreement --ranking RUN_A RUN_B [RUN ...] [--reference RUN|paper:table2|paper:table3]
[--metric success|ap|percent_cleared|pph] [--bootstrap N] [--seed S] [--json]``: whether runs of one
protocol under different judges rank the policies the same way (benchbin/report/judge_ranking.py)."""

from __future__ import annotations

import json

from ..errors import InputError


def agreement_of_runs(paths, by: str = "policy") -> list[dict]:
    """Agreement rows (benchbin.report.agreement) of one or more run folders, policies labelled as
    ``benchbin report`` labels them."""
    import pandas as pd

    from ..report.agreement import agreement_rows
    from ..report.run_names import policy_labels, unique_run_names
    from ..results.frames import load_run

    runs = [load_run(p) for p in paths]
    names = unique_run_names([r.name for r in runs], [r.path for r in runs])
    labels = policy_labels(runs, names)
    index_of = {n: i for i, n in enumerate(names)}

    def label_of(run: str, pol: str) -> str:
        return labels[(index_of[run], pol)]

    attempts = pd.concat([r.attempts.assign(run=n) for r, n in zip(runs, names)], ignore_index=True)
    trials = pd.concat([r.trials.assign(run=n) for r, n in zip(runs, names)], ignore_index=True)
    conditions = list(dict.fromkeys(c for r in runs for c in r.condition_names()))
    return agreement_rows(attempts, label_of, by=by, trials=trials, conditions=conditions)


def agreement_text(rows: list[dict], by: str) -> str:
    from ..report.tables import agreement_table, to_markdown

    if not rows:
        return (
            "no attempt carries the model's verdict (info.model_verdict): only `execution: dynamic` "
            "runs with the backend param `model_verdict` on (the default) record it"
        )
    table = agreement_table(rows)
    if by != "policy":
        table.insert(1, by.capitalize(), [str(r[by]) for r in rows])
    out = [
        to_markdown(table),
        "",
        "Precision: of the grasps the model accepts, the fraction that lift. Recall: of the grasps that "
        "lift, the fraction the model accepts. 95 % Wilson intervals in brackets.",
        "",
    ]
    for r in rows:
        key = r["policy"] + (f", {by} {r[by]}" if by != "policy" else "")
        parts = []
        if r["lifted_but_rejected"]:
            parts.append(
                "lifted although the model rejects: "
                + ", ".join(f"{k} {v}" for k, v in r["lifted_but_rejected"].items())
            )
        if r["accepted_but_failed"]:
            parts.append(
                "failed although the model accepts: "
                + ", ".join(f"{k} {v}" for k, v in r["accepted_but_failed"].items())
            )
        if parts:
            out.append(f"- {key}: " + "; ".join(parts))
    return "\n".join(out).rstrip()


RANKING_ONLY = ("reference", "metric", "bootstrap", "seed")  # options of --ranking alone
DEFAULT_BOOTSTRAP = 2000


def cmd_ranking(args) -> int:
    from ..report.judge_ranking import ranking_agreement
    from ..report.judge_ranking_text import ranking_markdown

    if args.by is not None:
        raise InputError("--by splits the per-grasp agreement; --ranking compares the judges per condition")
    result = ranking_agreement(
        args.runs,
        reference=args.reference,
        metric=args.metric or "success_rate",
        bootstrap=DEFAULT_BOOTSTRAP if args.bootstrap is None else args.bootstrap,
        seed=0 if args.seed is None else args.seed,
    )
    if args.json:
        print(json.dumps(result, indent=2, allow_nan=False))
    else:
        print(ranking_markdown(result))
    return 0


def cmd_agreement(args) -> int:
    if args.ranking:
        return cmd_ranking(args)
    given = [f"--{k}" for k in RANKING_ONLY if getattr(args, k) is not None]
    if given:
        raise InputError(f"{', '.join(given)}: only with --ranking")
    by = args.by or "policy"
    rows = agreement_of_runs(args.runs, by)
    if args.json:
        print(json.dumps({"by": by, "rows": rows}, indent=2))
    else:
        print(agreement_text(rows, by))
    return 0


def add_parser(sub, parser_class) -> None:
    from ..report.judge_ranking import METRIC_ALIASES, PAPER_REFERENCES
    from ..report.metric_registry import NAMES
    from .grasps import positive_int

    p = sub.add_parser(
        "agreement",
        help="the quasi-static model's verdicts against dynamic outcomes, or (--ranking) whether "
        "judges rank the policies the same way",
        description="Per policy: the confusion table of the model's verdict (info.model_verdict, "
        "recorded on every dynamic attempt) against the lift, agreement, the model's precision "
        "and recall as a predictor of a lift, and the reasons behind disagreements. With --ranking: "
        "runs of one protocol (the same heaps) under different judges, each compared with the "
        "reference per condition: every policy's metric under each judge, Pearson r, Spearman rho, "
        "Kendall tau_b, MMRV and the share of policy pairs in the same order with 95 % "
        "cluster-bootstrap intervals over the heaps, and which policy orderings each judge resolves.",
    )
    p.add_argument("runs", nargs="+", help="run folders")
    p.add_argument(
        "--by",
        choices=("policy", "condition", "friction"),
        default=None,
        help="split each policy's rows by condition or by the trial's friction (default: policy)",
    )
    p.add_argument("--json", action="store_true", help="print the rows (with --ranking: the whole result) as JSON")
    p.add_argument(
        "--ranking",
        action="store_true",
        help="compare how the runs' judges rank the policies (runs of the same protocol on the same heaps)",
    )
    p.add_argument(
        "--reference",
        metavar="RUN|" + "|".join(PAPER_REFERENCES),
        help="with --ranking: the judge the others are compared with: a run folder, or the paper's "
        "real-robot table (default: the first run)",
    )
    p.add_argument(
        "--metric",
        choices=(*METRIC_ALIASES, *NAMES),
        default=None,
        help="with --ranking: the metric the judges rank the policies by (default: success, the success rate)",
    )
    p.add_argument(
        "--bootstrap",
        type=positive_int,
        default=None,
        help=f"with --ranking: bootstrap replicates per interval (default {DEFAULT_BOOTSTRAP})",
    )
    p.add_argument("--seed", type=int, default=None, help="with --ranking: seed of the resampling (default 0)")
    p.set_defaults(func=cmd_agreement)
