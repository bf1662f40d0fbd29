"""The report's figures as PNG bytes (matplotlib, Agg; no metadata, so the same run gives the same
bytes): precision-recall curves, success rate and PPH with intervals, clearance curves, planning
times, outcomes (success and each failure reason) by condition and policy."""

from __future__ import annotations

import io
import textwrap
import zlib

import numpy as np

from .cells import Cell
from .metric_registry import PPH, SUCCESS_RATE

DPI = 100

# One colour per outcome (benchbin.types.REASONS), the same in every report whatever outcomes occur:
# success is always green, each failure reason has its own colour and none of them is green.
OUTCOME_COLOURS: dict[str, str] = {
    "success": "#2ca02c",  # green
    "no_grasp": "#7f7f7f",  # grey: the policy returned no grasp
    "policy_error": "#8c564b",  # brown
    "invalid_grasp": "#e377c2",  # pink
    "missed": "#1f77b4",  # blue
    "slipped": "#ff7f0e",  # orange
    "collision": "#d62728",  # red
    "epsilon_below_threshold": "#9467bd",  # purple
    "load_not_held": "#17becf",  # cyan
}
# An outcome outside that list (a backend's own reason) gets one of these, picked by a checksum of
# its name: fixed per name, so it too keeps its colour from one report to the next.
OTHER_OUTCOME_COLOURS = ("#393b79", "#ad494a", "#8c6d31", "#7b4173", "#637939", "#e7969c", "#6b6ecf", "#ce6dbd")

OUTCOME_TITLE = "Outcomes by condition and policy"  # the outcome figure's title; its caption starts with it


def outcome_colour(reason: str) -> str:
    """The colour every figure gives the outcome ``reason`` (see ``OUTCOME_COLOURS``)."""
    if reason in OUTCOME_COLOURS:
        return OUTCOME_COLOURS[reason]
    return OTHER_OUTCOME_COLOURS[zlib.crc32(reason.encode("utf-8")) % len(OTHER_OUTCOME_COLOURS)]


def outcome_order(reasons) -> list[str]:
    """Outcomes in a fixed order: those of ``OUTCOME_COLOURS`` (success first) in its order, then
    any other by name."""
    known = [r for r in OUTCOME_COLOURS if r in reasons]
    return known + sorted(set(reasons) - set(OUTCOME_COLOURS))


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    _plt().close(fig)
    return buf.getvalue()


def _colours(labels: list[str]) -> dict[str, tuple]:
    cmap = _plt().get_cmap("tab10")
    return {lab: cmap(i % 10) for i, lab in enumerate(labels)}


def _axes(n: int, width: float = 4.2, height: float = 3.4):
    fig, axes = _plt().subplots(1, n, figsize=(width * n, height), squeeze=False, layout="constrained", dpi=DPI)
    return fig, list(axes[0])


def _suptitle(fig, text: str, margin: float = 0.96) -> None:
    """``fig.suptitle(text)``, wrapped onto more lines where one line is wider than the figure (a
    figure of one panel); the constrained layout then makes room above the panels for all of them."""
    title = fig.suptitle(text)
    renderer = fig.canvas.get_renderer()
    room = margin * fig.bbox.width
    width = len(text)
    while width > 10 and title.get_window_extent(renderer).width > room:
        width -= 1
        title.set_text("\n".join(textwrap.wrap(text, width)))


def _median_colour(face) -> str:
    """Black or white, whichever stands out more against ``face`` (WCAG contrast ratio)."""
    from matplotlib.colors import to_rgb

    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in to_rgb(face)]
    lum = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
    return "black" if (lum + 0.05) / 0.05 >= 1.05 / (lum + 0.05) else "white"


def precision_recall_curve(q: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(recall, precision) at each distinct threshold, highest first (the points AP sums over)."""
    order = np.argsort(-q, kind="mergesort")
    q, y = q[order], y[order].astype(float)
    last = np.r_[np.flatnonzero(np.diff(q)), len(q) - 1]
    tp = np.cumsum(y)[last]
    return tp / max(1.0, y.sum()), tp / (last + 1)


def pr_figure(cells: list[Cell], defined: set, conditions: list[str], labels: list[str]) -> bytes:
    colours = _colours(labels)
    fig, axes = _axes(len(conditions))
    for ax, cond in zip(axes, conditions):
        for c in cells:
            if c.condition != cond or (c.condition, c.label) not in defined:
                continue
            rec, prec = precision_recall_curve(c.q, c.y)
            ax.step(np.r_[0.0, rec], np.r_[prec[0], prec], where="pre", color=colours[c.label], label=c.label)
        ax.set(title=cond, xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02))
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="lower left")
        else:
            ax.text(0.5, 0.5, "AP undefined for every policy", ha="center", va="center", fontsize=9)
    _suptitle(fig, "Precision-recall of q against the outcome")
    return _png(fig)


def _bars(ax, rows, conditions, labels, metric, colours):
    width = 0.8 / max(1, len(labels))
    by = {(r["condition"], r["label"]): r for r in rows}
    for j, lab in enumerate(labels):
        xs, ys, lo, hi = [], [], [], []
        for i, cond in enumerate(conditions):
            r = by.get((cond, lab))
            if r is None or r[metric.name] is None:
                continue
            scale = metric.scale
            v = scale * r[metric.name]
            ci = r[metric.ci_key]
            xs.append(i - 0.4 + width * (j + 0.5))
            ys.append(v)
            lo.append(0.0 if ci is None else v - scale * ci[0])
            hi.append(0.0 if ci is None else scale * ci[1] - v)
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=3, color=colours[lab], label=lab)
    ax.set_xticks(range(len(conditions)), conditions)


def success_pph_figure(rows: list[dict], conditions: list[str], labels: list[str]) -> bytes:
    colours = _colours(labels)
    fig, (a, b) = _axes(2, 5.0, 3.6)
    _bars(a, rows, conditions, labels, SUCCESS_RATE, colours)
    a.set(ylabel="success %", ylim=(0, 100), title="Success rate (95 % cluster-bootstrap interval)")
    _bars(b, rows, conditions, labels, PPH, colours)
    b.set(ylabel="picks per hour", title="PPH (95 % cluster-bootstrap interval)")
    a.legend(fontsize=8)
    return _png(fig)


def clearance_curves(attempts, trials, cond: str, label_of) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per policy label: (attempt number 0..K, mean fraction of the initial heap removed after
    that many calls to the policy); a trial that ended keeps its final fraction."""
    t = trials[trials["condition"] == cond].reset_index(drop=True)
    a = attempts[attempts["condition"] == cond]
    horizon = int(a["attempt"].max()) + 1 if len(a) else 0
    row = dict(zip(zip(t["run"], t["trial_uid"]), range(len(t))))
    n0 = t["n_objects_initial"].to_numpy(float)
    final = np.divide(n0 - t["n_objects_remaining"].to_numpy(float), n0, out=np.zeros(len(t)), where=n0 > 0)
    frac = np.zeros((len(t), horizon + 1))
    length = np.zeros(len(t), dtype=int)
    if len(a):
        i = np.array([row[k] for k in zip(a["run"], a["trial_uid"])], dtype=int)
        k = a["attempt"].to_numpy(int)
        frac[i, k + 1] = np.divide(
            n0[i] - a["objects_after"].to_numpy(float), n0[i], out=np.zeros(len(i)), where=n0[i] > 0
        )
        np.maximum.at(length, i, k + 1)
    after = np.arange(horizon + 1)[None, :] > length[:, None]  # past the trial's last attempt
    frac = np.where(after, final[:, None], frac)
    out = {}
    for (run, pol), idx in t.groupby(["run", "policy"], sort=False).indices.items():
        out[label_of(run, pol)] = (np.arange(horizon + 1), frac[idx].mean(axis=0))
    return out


def clearance_figure(attempts, trials, conditions: list[str], labels: list[str], label_of) -> bytes:
    colours = _colours(labels)
    fig, axes = _axes(len(conditions))
    for ax, cond in zip(axes, conditions):
        for lab, (x, f) in clearance_curves(attempts, trials, cond, label_of).items():
            ax.plot(x, 100 * f, color=colours[lab], label=lab, drawstyle="steps-post")
        ax.set(title=cond, xlabel="attempt (calls to the policy)", ylabel="% of the heap cleared", ylim=(0, 102))
        ax.xaxis.get_major_locator().set_params(integer=True)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="lower right")
    _suptitle(fig, "Clearance: mean fraction removed after each attempt")
    return _png(fig)


def plan_time_figure(attempts, labels: list[str], label_of) -> bytes:
    colours = _colours(labels)
    fig, (ax,) = _axes(1, max(4.5, 1.2 * len(labels)), 3.6)
    data, names = [], []
    keyed = attempts.assign(label=[label_of(r, p) for r, p in zip(attempts["run"], attempts["policy"])])
    for lab in labels:
        t = keyed.loc[keyed["label"] == lab, "plan_time_s"].dropna().to_numpy()
        t = t[t > 0]
        if len(t):
            data.append(t)
            names.append(lab)
    if data:
        parts = ax.boxplot(data, patch_artist=True, showfliers=True)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=20, ha="right")
        for patch, median, lab in zip(parts["boxes"], parts["medians"], names):
            patch.set_facecolor(colours[lab])
            line = _median_colour(colours[lab])  # never the box's own colour
            median.set(color=line, linewidth=2.0, solid_capstyle="butt")
            if line == "white":  # edged, so that it also shows where it meets the box's border
                from matplotlib import patheffects

                median.set_path_effects([patheffects.withStroke(linewidth=3.0, foreground="black")])
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "no planning time recorded", ha="center", va="center")
    ax.set(ylabel="planning time per call (s)", title="Planning time per call (all conditions)")
    return _png(fig)


def outcome_figure(rows: list[dict]) -> bytes:
    """Outcomes by condition and policy: per row of the report, the share of its calls to the
    policy that ended in success or in each failure reason (colours: ``OUTCOME_COLOURS``)."""
    reasons = outcome_order({k for r in rows for k in r["reasons"]})
    names = [f"{r['condition']} / {r['label']}" for r in rows]
    fig, (ax,) = _axes(1, 7.0, 0.45 * len(rows) + 1.4)
    left = np.zeros(len(rows))
    totals = np.array([max(1, sum(r["reasons"].values())) for r in rows], dtype=float)
    for reason in reasons:
        share = np.array([r["reasons"].get(reason, 0) for r in rows]) / totals * 100
        ax.barh(names, share, left=left, color=outcome_colour(reason), label=reason)
        left += share
    ax.invert_yaxis()
    ax.set(xlabel="% of calls to the policy", xlim=(0, 100), title=OUTCOME_TITLE)
    if reasons:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        ax.text(50, 0, "no attempt recorded", ha="center", va="center")
    return _png(fig)
