"""``benchbin agreement RUN_DIR [RUN_DIR ...] [--by policy|condition|friction] [--json]``: how far the
quasi-static model's verdicts agree with the dynamic outcomes of the same grasps."""

from __future__ import annotations

import json


def agreement_of_runs(paths, by: str = "policy") -> list[dict]:
    """Agreement rows (benchbin.report.agreement) of one or more run folders, policies labelled as
    ``benchbin report`` labels them."""
    import pandas as pd

    from ..report.agreement import agreement_rows
    from ..report.build import policy_labels, unique_run_names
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


def cmd_agreement(args) -> int:
    rows = agreement_of_runs(args.runs, args.by)
    if args.json:
        print(json.dumps({"by": args.by, "rows": rows}, indent=2))
    else:
        print(agreement_text(rows, args.by))
    return 0


def add_parser(sub, parser_class) -> None:
    p = sub.add_parser(
        "agreement",
        help="the quasi-static model's verdicts against dynamic outcomes",
        description="Per policy: the confusion table of the model's verdict (info.model_verdict, "
        "recorded on every dynamic attempt) against the lift, agreement, the model's precision "
        "and recall as a predictor of a lift, and the reasons behind disagreements.",
    )
    p.add_argument("runs", nargs="+", help="run folders")
    p.add_argument(
        "--by",
        choices=("policy", "condition", "friction"),
        default="policy",
        help="split each policy's rows by condition or by the trial's friction (default: policy)",
    )
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.set_defaults(func=cmd_agreement)
