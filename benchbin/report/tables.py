"""``report.md``: the paper's table layout (Success %, AP %, % Cleared, PPH per condition)."""

from __future__ import annotations


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _num(x, fmt="{:.1f}") -> str:
    return "-" if x is None else fmt.format(x)


def paper_table(rows: list[dict]) -> str:
    conds = list(dict.fromkeys(r["condition"] for r in rows))
    pols = list(dict.fromkeys(r["policy"] for r in rows))
    by = {(r["condition"], r["policy"]): r for r in rows}
    head = ["Policy"]
    for c in conds:
        head += [f"{c} Success %", f"{c} AP %", f"{c} % Cleared", f"{c} PPH"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in pols:
        cells = [p]
        for c in conds:
            r = by[(c, p)]
            cells += [_pct(r["success_rate"]), _pct(r["ap"]), _num(r["percent_cleared"]), _num(r["pph"], "{:.0f}")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def detail_table(rows: list[dict]) -> str:
    head = ["Condition", "Policy", "Trials", "Attempts", "No grasp", "Successes", "Mean plan s", "Trial errors",
            "Outcomes"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(r["reasons"].items()))
        lines.append("| " + " | ".join([
            r["condition"], r["policy"], str(r["trials"]), str(r["attempts"]), str(r["no_grasp"]), str(r["successes"]),
            _num(r["mean_plan_time_s"], "{:.3f}"), str(r["trial_errors"]), outcomes or "-",
        ]) + " |")
    return "\n".join(lines)


def report_markdown(run, rows: list[dict]) -> str:
    m = run.meta
    p = m["protocol"]
    be = m.get("backend") or {}
    n_jobs = m.get("n_jobs")
    done = len(run.trials)
    lines = [
        f"# {m['name']}",
        "",
        f"- run: `{run.path}` (created {m.get('created', '?')}, git {m.get('git_commit') or 'unknown'})",
        f"- backend: {be.get('name', p['backend']['name'])} / execution `{p['backend']['execution']}`"
        + (f" / {be.get('engine')} {be.get('version')} / {be.get('renderer')}" if be else ""),
        f"- objects: {p['objects'].get('set') or p['objects'].get('path')} ({p['objects']['split']})",
        f"- seed {m['seed']}; trials done {done} of {n_jobs}",
        f"- Success % and AP over executed grasps (calls that returned no grasp are counted apart); "
        f"PPH = successes per hour at {p['timing']['robot_cycle_s']} s of robot motion per attempt plus the "
        "measured planning time",
        "",
        "## Results",
        "",
        paper_table(rows),
        "",
        "## Details",
        "",
        detail_table(rows),
        "",
    ]
    if done < (n_jobs or 0):
        lines.insert(2, f"> incomplete run: {n_jobs - done} trials missing (finish with `benchbin run ... --resume`)\n")
    return "\n".join(lines)
