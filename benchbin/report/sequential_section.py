"""The report's section on a sequential run: how many trials it took, what was decided, and what a
fixed design would have needed (from run.json's ``sequential``, written by benchbin/run/rounds.py)."""

from __future__ import annotations

from .metric_registry import METRIC


def _per_trial(name: str) -> str:
    """The compared per-trial value in words (the registry's ``per_trial``; else its name as recorded)."""
    m = METRIC.get(name)
    return m.per_trial if m is not None and m.per_trial else name


def _num(x: float) -> str:
    return f"{x:.3g}" if x < 1e6 else f"{x:.2e}"


def _decision(p: dict) -> str:
    if p["decision"] == "policy_better":
        text = f"{p['policy']} better"
    elif p["decision"] == "reference_better":
        text = f"{p['reference']} better"
    elif p["decision"] == "equivalent":
        text = "equivalent within the margin"
    elif p["stopped_by"] == "max_trials":
        return "undecided (all trials used)"
    else:
        return "undecided (still running)"
    return f"{text} (threshold crossed at trial {p['crossed_at']})"


def _difference(p: dict) -> str:
    if p["mean_difference"] is None:
        return "n/a"
    ci = p.get("ci")
    band = f" [{ci[0]:+.2f}, {ci[1]:+.2f}]" if ci else ""
    return f"{p['mean_difference']:+.2f}{band}"


def sequential_markdown(run) -> str | None:
    """Markdown for a run (a RunData, or its meta dict) with a ``sequential`` section; None without."""
    meta = run if isinstance(run, dict) else run.meta
    seq = meta.get("sequential")
    if not seq:
        return None
    used, most = seq["trials_run"], seq["trials_max"]
    if not seq["finished"]:
        status = f"Still running (after round {seq['rounds']}): {used} of at most {most} trials so far."
    elif used < most:
        status = f"Stopped early: {used} of at most {most} trials were run ({100 * used / most:.0f} %)."
    else:
        status = f"Ran all {most} trials."
    margin = f" or shown equivalent within ±{seq['margin']:g}" if seq.get("margin") else ""
    lines = [
        "## Sequential comparison",
        "",
        f"{status} Trials were added in paired rounds of {seq['round_size']} per condition; each policy was "
        f"compared with `{seq['reference']}` on the {_per_trial(seq['metric'])} by "
        f"{seq['test']}, and stopped once the difference was resolved{margin}: family-wise "
        f"alpha {seq['alpha']:g}, {seq['alpha_per_pair']:.3g} per comparison, so a comparison is decided when "
        f"its e-value reaches {_num(seq['threshold'])}.",
        "",
        "| condition | policy | vs | trials | decision | e-value | difference [anytime-valid CI] | fixed design |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in seq["pairs"]:
        fixed = p["fixed_design_trials"]
        lines.append(
            f"| {p['condition']} | {p['policy']} | {p['reference']} | {p['trials']} of {p['max_trials']} | "
            f"{_decision(p)} | {_num(p['e_value'])} | {_difference(p)} | "
            f"{fixed if fixed is not None else 'n/a (no observed difference)'} |"
        )
    lines += [
        "",
        f"*Fixed design*: the paired trials the report's exact paired sign-flip test, two-sided at the "
        f"same alpha per comparison ({seq['alpha_per_pair']:.3g}), would need to detect the observed "
        f"difference, with its observed spread, at {100 * seq['fixed_design_power']:.0f} % power (never "
        "fewer than the pairs whose smallest attainable p reaches that alpha).",
    ]
    return "\n".join(lines) + "\n"
