"""The report's tables as pandas DataFrames of formatted cells, and their Markdown.

``results_table`` is the paper's layout (Tables 2-3: per condition one column per metric of the
registry, ``metric_registry.py``: Success %, AP %, % Cleared, PPH, one line per policy) with 95 %
intervals in brackets and, where the protocol names a paper table, the paper's row under ours;
``table1`` is Table 1 (accuracy, AP per classifier).
"""

from __future__ import annotations

from .metric_registry import METRIC, REGISTRY


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _num(x, fmt="{:.1f}") -> str:
    return "-" if x is None else fmt.format(x)


def value_with_ci(metric: str, x, ci) -> str:
    """``54.0 [48.1, 60.2]``; ``n/a`` where undefined."""
    if x is None:
        return "n/a"
    m = METRIC[metric]
    return m.text(x) if ci is None else f"{m.text(x)} [{m.text(ci[0])}, {m.text(ci[1])}]"


def to_markdown(df) -> str:
    """A GitHub Markdown table of a DataFrame of strings (its index left out)."""

    def cell(v) -> str:
        return str(v).replace("|", "\\|").replace("\n", " ")

    head = "| " + " | ".join(cell(c) for c in df.columns) + " |"
    rule = "|" + "---|" * len(df.columns)
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, rule, *body])


def results_table(rows: list[dict]):
    """Rows of the report (``build``): one line per policy, four columns per condition."""
    import pandas as pd

    conds = list(dict.fromkeys(r["condition"] for r in rows))
    labels = list(dict.fromkeys(r["label"] for r in rows))
    by = {(r["condition"], r["label"]): r for r in rows}
    lines = []
    for lab in labels:
        ours = {"Policy": lab}
        paper = {"Policy": None}
        for c in conds:
            r = by.get((c, lab))
            for m in REGISTRY:
                col = f"{c} {m.label}"
                ours[col] = "" if r is None else value_with_ci(m.name, r[m.name], r[m.ci_key])
                p = None if r is None else r.get("paper")
                if p is not None:
                    paper["Policy"] = f"{r['paper_row']} (paper)"
                    if m.name in p:
                        paper[col] = "N/A" if p[m.name] is None else m.text(p[m.name], whole=True)
        lines.append(ours)
        if paper["Policy"] is not None:
            lines.append({k: paper.get(k, "") for k in ours})
    return pd.DataFrame(lines)


def comparisons_table(comparisons: list[dict]):
    import pandas as pd

    out = []
    for c in comparisons:
        m = METRIC[c["metric"]]
        if c["difference"] is None:
            diff = "n/a"
        else:
            diff = m.difference_text(c["difference"])
            if c["ci"] is not None:
                diff += f" [{m.difference_text(c['ci'][0])}, {m.difference_text(c['ci'][1])}]"
        out.append(
            {
                "Condition": c["condition"],
                "Policy": c["policy"],
                "Reference": c["reference"],
                "Metric": m.label,
                "Difference [95 % CI]": diff,
                "p": _p(c["p_value"]) + (" (exact)" if c.get("exact") else ""),
                "p Holm": _p(c["p_holm"]),
                "Pairs": str(c["n_pairs"]),
            }
        )
    return pd.DataFrame(
        out, columns=["Condition", "Policy", "Reference", "Metric", "Difference [95 % CI]", "p", "p Holm", "Pairs"]
    )


def _p(p) -> str:
    if p is None:
        return "-"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def detail_table(rows: list[dict]):
    import pandas as pd

    def wilson(m, r) -> str:
        w = r.get(m.wilson_key)
        return "-" if w is None else f"{m.text(r[m.name])} [{m.text(w[0])}, {m.text(w[1])}]"

    out = []
    for r in rows:
        out.append(
            {
                "Condition": r["condition"],
                "Policy": r["label"],
                "Trials": str(r["trials"]),
                "Attempts": str(r["attempts"]),
                "No grasp": str(r["no_grasp"]),
                "Successes": str(r["successes"]),
                **{f"{m.label} (Wilson)": wilson(m, r) for m in REGISTRY if m.wilson},
                "Mean plan s": _num(r["mean_plan_time_s"], "{:.3f}"),
                "Trial errors": str(r["trial_errors"]),
                "Outcomes": ", ".join(f"{k} {v}" for k, v in sorted(r["reasons"].items())) or "-",
            }
        )
    return pd.DataFrame(out)


def agreement_table(rows: list[dict]):
    import pandas as pd

    return pd.DataFrame(
        [
            {
                "Policy": r["policy"],
                "Attempts judged": str(r["n"]),
                "success, model accepts": str(r["success_accept"]),
                "success, model rejects": str(r["success_reject"]),
                "failure, model accepts": str(r["failure_accept"]),
                "failure, model rejects": str(r["failure_reject"]),
                "Agreement %": _pct_ci(r["agreement"], r.get("agreement_wilson")),
                "Precision %": _pct_ci(r.get("precision"), r.get("precision_wilson")),
                "Recall %": _pct_ci(r.get("recall"), r.get("recall_wilson")),
            }
            for r in rows
        ]
    )


def history_table(rows: list[dict]):
    """Success by attempt history (``history.py``): fresh heaps against attempts after a failure."""
    import pandas as pd

    return pd.DataFrame(
        [
            {
                "Condition": r["condition"],
                "Policy": r["policy"],
                "Fresh heap: successes / attempts": f"{r['fresh_successes']} / {r['fresh_attempts']}",
                "Fresh heap success %": _pct_ci(r["fresh_rate"], r["fresh_ci"]),
                "After a failure: successes / attempts": (
                    f"{r['after_failure_successes']} / {r['after_failure_attempts']}"
                ),
                "After a failure success %": _pct_ci(r["after_failure_rate"], r["after_failure_ci"]),
                "Attempts after a failure %": _pct(r["after_failure_share"]),
            }
            for r in rows
        ]
    )


def _pct_ci(x, ci) -> str:
    return _pct(x) + ("" if ci is None else f" [{_pct(ci[0])}, {_pct(ci[1])}]")


def table1(rows: list[dict]):
    """Table 1: accuracy and AP per classifier, the paper's numbers beside ours."""
    import pandas as pd

    def ap(x):
        return "N/A" if x is None else f"{x:.2f}"

    return pd.DataFrame(
        [
            {
                "Model": r["label"],
                "Accuracy %": _pct(r["accuracy"])
                + (
                    ""
                    if r.get("accuracy_wilson") is None
                    else f" [{_pct(r['accuracy_wilson'][0])}, {_pct(r['accuracy_wilson'][1])}]"
                ),
                "AP": ap(r["ap"]),
                "paper Accuracy %": _pct(r["paper_accuracy"]),
                "paper AP": ap(r["paper_ap"]),
            }
            for r in rows
        ]
    )


def differences_table(diffs: list[tuple[str, list]], run_names: list[str]):
    import json

    import pandas as pd

    from .diff import MISSING, legacy_value

    def show(path, v) -> str:
        if v is not MISSING:
            return json.dumps(v, sort_keys=True)
        legacy = legacy_value(path)
        return "(absent)" if legacy is MISSING else f"(absent: {json.dumps(legacy)}, as before the setting)"

    return pd.DataFrame(
        [{"Field": path, **{n: show(path, v) for n, v in zip(run_names, vals)}} for path, vals in diffs],
        columns=["Field", *run_names],
    )
