"""Where two engines disagree on the same heaps: a paired per-trial table of two runs of one protocol.

    python -m bench.analysis.sim2sim_trials results/sim2sim-pybullet results/sim2sim-sapien [--out table.md]

Trials pair by (condition, policy, heap seed), so the runs must share the protocol seed and the
conditions (``protocols/sim2sim.yaml`` run with two ``backend.name`` values). For every pair it lists
successes / executed attempts and objects cleared in each run, and marks the trials whose success
counts differ; a summary per condition and policy gives both success rates, their difference and
the share of heaps on which the engines disagree, and the success of each run's grasps by whether
they put the fingertips below the table top. ``benchbin report A B`` has the statistics
(intervals, paired tests); this is the trial-by-trial view behind them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import benchbin
from bench.figures import Figures, add_json_argument


def _per_trial(run) -> dict:
    out = {}
    executed = run.attempts[run.attempts["reason"] != "no_grasp"]
    counts = executed.groupby("trial_uid").size().to_dict()
    for t in run.trials.itertuples():
        key = (t.condition, t.policy, int(t.seed))
        out[key] = {
            "trial": int(t.trial),
            "successes": int(t.n_successes),
            "executed": int(counts.get(t.trial_uid, 0)),
            "cleared": int(t.n_objects_initial - t.n_objects_remaining),
            "n0": int(t.n_objects_initial),
            "stop": t.stop_reason,
        }
    return out


def _by_fingertip_depth(run) -> dict[str, list[bool]]:
    """Executed attempts split by where the planned grasp puts the fingertips: below the table
    (z < 0 at the grasp pose; the heap seed gives the camera the plan was made with) or above it."""
    import numpy as np

    from benchbin.objects import open_object_set
    from benchbin.protocol.schema import Protocol
    from benchbin.sim.heap import sample_heap
    from benchbin.types import Grasp2D

    p = Protocol.model_validate(run.protocol)
    conds = {c.name: c for c in p.conditions}
    sets, cams, out = {}, {}, {"below": [], "above": []}
    for a in run.attempts.itertuples():
        if a.reason == "no_grasp" or not np.isfinite(a.depth_m):
            continue
        if (a.condition, a.seed) not in cams:
            spec = p.objects_for(conds[a.condition])
            objs = sets.setdefault(spec.model_dump_json(), open_object_set(spec))
            cams[(a.condition, a.seed)] = sample_heap(p, conds[a.condition], objs.valid_names(), int(a.seed)).camera
        cam = cams[(a.condition, a.seed)]
        g = Grasp2D((a.center_u_px, a.center_v_px), a.angle_rad, a.depth_m, a.width_m).to_3d(cam.intrinsics, cam.pose)
        tip_z = g.center[2] + g.approach[2] / np.linalg.norm(g.approach) * p.gripper.finger_tip_beyond_m
        out["below" if tip_z < 0 else "above"].append(bool(a.success))
    return out


def table(path_a: str, path_b: str) -> str:
    a, b = benchbin.load_run(path_a), benchbin.load_run(path_b)
    name_a = f"{a.meta['backend']['name']} ({Path(path_a).name})"
    name_b = f"{b.meta['backend']['name']} ({Path(path_b).name})"
    ta, tb = _per_trial(a), _per_trial(b)
    keys = [k for k in ta if k in tb]
    if not keys:
        raise SystemExit(f"{path_a} and {path_b} share no heap (condition, policy, seed): not the same protocol seed?")
    lines = [
        f"# Per-trial comparison: {name_a} vs {name_b}",
        "",
        f"{len(keys)} paired trials; {len(ta) - len(keys)} and {len(tb) - len(keys)} unpaired.",
        "",
        "## Summary",
        "",
        "| condition | policy | trials | success A | success B | B - A | heaps where successes differ |",
        "|---|---|---|---|---|---|---|",
    ]
    groups: dict = {}
    for k in keys:
        groups.setdefault(k[:2], []).append(k)
    for (cond, pol), ks in groups.items():
        sa, ea = sum(ta[k]["successes"] for k in ks), sum(ta[k]["executed"] for k in ks)
        sb, eb = sum(tb[k]["successes"] for k in ks), sum(tb[k]["executed"] for k in ks)
        ra, rb = (sa / ea if ea else float("nan")), (sb / eb if eb else float("nan"))
        differ = sum(ta[k]["successes"] != tb[k]["successes"] for k in ks)
        lines.append(
            f"| {cond} | {pol} | {len(ks)} | {sa}/{ea} = {ra:.2f} | {sb}/{eb} = {rb:.2f} | {rb - ra:+.2f} | "
            f"{differ}/{len(ks)} |"
        )
    lines += [
        "",
        "## By where the grasp puts the fingertips",
        "",
        "Executed attempts whose planned grasp pose has the fingertips below the table top (the arm "
        "then presses the fingers onto the table) or above it.",
        "",
        "| fingertips | A | B |",
        "|---|---|---|",
    ]
    da, db = _by_fingertip_depth(a), _by_fingertip_depth(b)
    for where in ("below", "above"):
        cells = [
            f"{sum(d[where])}/{len(d[where])} = {sum(d[where]) / len(d[where]):.2f}" if d[where] else "-"
            for d in (da, db)
        ]
        lines.append(f"| {where} the table | {cells[0]} | {cells[1]} |")
    lines += [
        "",
        "## Trials",
        "",
        f"A = {name_a}, B = {name_b}; successes / executed attempts, cleared / initial.",
        "",
        "| condition | trial | policy | seed | A | B | cleared A | cleared B | differ |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    order = {c: i for i, c in enumerate(a.condition_names())}
    for k in sorted(keys, key=lambda k: (order.get(k[0], len(order)), ta[k]["trial"], k[1])):
        x, y = ta[k], tb[k]
        mark = "**yes**" if x["successes"] != y["successes"] else ""
        lines.append(
            f"| {k[0]} | {x['trial']} | {k[1]} | {k[2]} | {x['successes']}/{x['executed']} | "
            f"{y['successes']}/{y['executed']} | {x['cleared']}/{x['n0']} | {y['cleared']}/{y['n0']} | {mark} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_a")
    ap.add_argument("run_b")
    ap.add_argument("--out", help="write the table here (markdown) instead of printing it")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        text = table(args.run_a, args.run_b)
        fig.figures.update(run_a=args.run_a, run_b=args.run_b, table_markdown=text)
        if args.out:
            Path(args.out).write_text(text)
        else:
            print(text, end="")


if __name__ == "__main__":
    main()
