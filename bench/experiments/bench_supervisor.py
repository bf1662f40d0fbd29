"""Supervisor clearance under the quasi-static model, against friction, and its plan time.

    python bench/bench_supervisor.py [--objects random_urdfs|foreign] [--trials 30] [--heap 5]
                                     [--workers 2] [--set KEY=VALUE ...]

Runs the supervisor alone (no noise) on heaps of ``--heap`` objects with ``stop.consecutive_failures``
5 and prints: % of objects cleared on trials with friction >= 0.5 (the datasets issue's target),
clearance per friction bucket, whether every executed grasp was accepted by the model, the
reasons trials ended, and plan-time median / p90.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from bench.experiments.foreign_meshes import make_folder
from bench.figures import Figures, add_json_argument


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", default="random_urdfs")
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--heap", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--set", action="append", default=[])
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    from benchbin.protocol import load_protocol
    from benchbin.run.runner import run_protocol

    tmp = Path(tempfile.mkdtemp(prefix="bench_supervisor_"))
    if args.objects == "foreign":
        objects = {"path": str(make_folder(tmp / "foreign"))}
    else:
        objects = {"set": args.objects, "split": "test"}
    proto = {
        "benchbin": 2,
        "name": "bench-supervisor",
        "seed": args.seed,
        "backend": {"name": "pybullet", "execution": "quasi_static"},
        "objects": objects,
        "conditions": [{"name": f"heap{args.heap}", "heap": {"count": args.heap}, "trials": args.trials}],
        "stop": {"consecutive_failures": 5, "max_attempts": 50},
        "policies": ["supervisor"],
    }
    path = tmp / "protocol.yaml"
    path.write_text(yaml.safe_dump(proto))
    protocol = load_protocol(path, args.set)
    t0 = time.perf_counter()
    run = run_protocol(protocol, str(path), tmp / "run", workers=args.workers, progress=False)
    wall = time.perf_counter() - t0
    trials = [json.loads(l) for l in (run / "trials.jsonl").read_text().splitlines()]
    attempts = [json.loads(l) for l in (run / "attempts.jsonl").read_text().splitlines()]
    errors = [t for t in trials if t["stop_reason"] == "error"]
    ok = [t for t in trials if t["stop_reason"] != "error"]
    mu = np.array([t["info"]["friction"] for t in ok])
    n0 = np.array([t["n_objects_initial"] for t in ok])
    left = np.array([t["n_objects_remaining"] for t in ok])
    cleared = n0 - left

    def pct(mask):
        return 100.0 * cleared[mask].sum() / max(n0[mask].sum(), 1)

    hi = mu >= 0.5
    print(
        f"objects={args.objects} heap={args.heap} trials={len(ok)} (errors {len(errors)}) wall {wall:.0f} s "
        f"workers {args.workers} {' '.join(args.set)}"
    )
    print(f"cleared at friction >= 0.5: {pct(hi):.1f} % of {n0[hi].sum()} objects over {hi.sum()} trials")
    print(f"cleared overall: {pct(np.ones_like(hi)):.1f} %")
    for lo, up in [(0, 0.2), (0.2, 0.35), (0.35, 0.5), (0.5, 0.65), (0.65, 1.01)]:
        m = (mu >= lo) & (mu < up)
        if m.any():
            print(f"  friction [{lo:.2f}, {up:.2f}): {m.sum():3d} trials, cleared {pct(m):5.1f} %")
    executed = [a for a in attempts if a["reason"] not in ("no_grasp", "policy_error")]
    acc = sum(a["success"] for a in executed)
    print(f"executed grasps {len(executed)}, accepted by the model {acc} ({100.0 * acc / max(len(executed), 1):.1f} %)")
    reasons = {}
    for t in ok:
        reasons[t["stop_reason"]] = reasons.get(t["stop_reason"], 0) + 1
    print("trial ends:", reasons)
    nog = [a["info"].get("detail", "") for a in attempts if a["reason"] == "no_grasp"]
    kinds = {}
    for d in nog:
        k = d.split(" on ")[0][:60]
        kinds[k] = kinds.get(k, 0) + 1
    print("no-grasp reasons:", kinds)
    pt = np.array([a["plan_time_s"] for a in attempts if a["plan_time_s"] is not None])
    print(
        f"plan time: median {np.median(pt) * 1e3:.0f} ms, p90 {np.percentile(pt, 90) * 1e3:.0f} ms, "
        f"max {pt.max() * 1e3:.0f} ms over {len(pt)} calls"
    )
    fig.figures.update(
        trials=len(ok),
        errors=len(errors),
        wall_s=wall,
        cleared_at_friction_0_5=pct(hi) / 100,
        cleared_overall=pct(np.ones_like(hi)) / 100,
        executed=len(executed),
        accepted=acc,
        trial_ends=reasons,
        no_grasp=kinds,
        plan_s_median=np.median(pt),
        plan_s_p90=np.percentile(pt, 90),
        per_trial=[{"friction": m, "objects": n, "cleared": c} for m, n, c in zip(mu, n0, cleared)],
    )
    if errors:
        print("first error:", errors[0]["error"][:500])


if __name__ == "__main__":
    main()
