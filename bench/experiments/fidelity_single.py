"""``bench_fidelity single``: lifts of single objects by the dynamic gripper, every grasp judged by
each model variant."""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

from bench.experiments.fidelity_variants import (
    DELTA,
    EPS_BINS,
    MODELS,
    MU_BINS,
    PHYSICS,
    failure_kind,
    object_sets,
    pct,
    protocol,
    rate,
    single_heap,
)
from benchbin.backends import make_backend
from benchbin.grasping.judge import judge_grasp
from benchbin.objects import open_object_set
from benchbin.policy import PolicyContext, make_policy
from benchbin.types import Grasp3D


def run_single(args, spec: dict, physics: dict) -> list[dict]:
    """Physical outcomes and every model's verdict for the sampled grasps of every object."""
    p = protocol(spec, physics)
    objs = open_object_set(p.objects)
    names = objs.valid_names()[: args.objects]
    be = make_backend(p)
    models = {m: protocol(spec, physics, q) for m, q in MODELS.items()}
    sup = make_policy("supervisor", {}, PolicyContext.from_protocol(p))
    rows = []
    for i, name in enumerate(names):
        heap = single_heap(p, name, i, args.seed)
        asset = objs.asset(name)
        be.reset(heap, [asset])
        sup.reset(i)
        state = be.state()
        cands = sup.candidates(state)
        rng = np.random.default_rng([args.seed, i, 1])
        picked = []
        for k in rng.permutation(len(cands)):
            j = judge_grasp(cands[k][0], state.objects, state.friction, p.gripper, p.quality, state.table_z)
            if j.reason != "collision":
                picked.append(cands[k])
            if len(picked) >= args.per_object:
                break
        for g, _, _, source in picked:
            row = {"object": name, "mu": heap.friction, "mass": asset.mass_kg, "source": source}
            for m, mp in models.items():
                j = judge_grasp(g, state.objects, state.friction, mp.gripper, mp.quality, state.table_z)
                row[m] = (j.success, j.robust_epsilon or 0.0, j.reason, j.epsilon or 0.0)
            be.reset(heap, [asset])
            t0 = time.process_time()
            out = be.execute(Grasp3D(g.center, g.axis, g.approach, g.width_m))
            row["cpu_s"] = time.process_time() - t0
            row["lifted"], row["kind"] = bool(out.success), failure_kind(out)
            rows.append(row)
    be.close()
    return rows


def report_single(label: str, physics: str, rows: list[dict], fig, list_failures: bool = False) -> None:
    lifted = np.array([r["lifted"] for r in rows])
    mu = np.array([r["mu"] for r in rows])
    print(
        f"\n[{label}] physics {physics}: {len(rows)} grasps on {len({r['object'] for r in rows})} objects, "
        f"all lift {pct(lifted)}, CPU {np.mean([r['cpu_s'] for r in rows]):.3f} s/attempt"
    )
    models = {}
    for m in MODELS:
        acc = np.array([r[m][0] for r in rows])
        eps = np.array([r[m][1] for r in rows])
        kinds = Counter(r["kind"] for r, a in zip(rows, acc) if a and not r["lifted"])
        models[m] = {"accepted_lift": rate(lifted[acc]), "rejected_lift": rate(lifted[~acc]), "failures": dict(kinds)}
        print(
            f"  model {m:<14} accepted lift {pct(lifted[acc])}   rejected lift {pct(lifted[~acc])}   "
            f"failures of accepted: {dict(kinds)}"
        )
        source = np.array([r["source"] for r in rows])
        print(
            "    accepted lift by candidate source: "
            + " | ".join(f"{src}: {pct(lifted[acc & (source == src)])}" for src in sorted(set(source)))
        )
        # the unperturbed epsilon: the contacts as judged, at the heap's own friction (no Monte-Carlo)
        nominal = np.array([r[m][3] for r in rows])
        print(
            f"    accepted lift by unperturbed epsilon: 0 {pct(lifted[acc & (nominal <= 0)])} | (0, delta] "
            f"{pct(lifted[acc & (nominal > 0) & (nominal <= DELTA)])} | > delta {pct(lifted[acc & (nominal > DELTA)])}"
        )
        curve = []
        for lo, hi in zip(EPS_BINS[:-1], EPS_BINS[1:]):
            sel = (eps > lo) & (eps <= hi)
            name = "0" if hi <= 1e-9 else f"({max(lo, 0):g}, {hi:g}]" if hi < 1 else f"> {lo:g}"
            curve.append(f"{name}: {100 * lifted[sel].mean():.0f}% n={sel.sum()}" if sel.any() else f"{name}: -")
        print(f"    lift by robust epsilon: {' | '.join(curve)}")
        by_mu = []
        for lo, hi in zip(MU_BINS[:-1], MU_BINS[1:]):
            sel = (mu >= lo) & (mu < hi)
            by_mu.append(
                f"[{lo:g}, {min(hi, 1):g}): accepts {100 * acc[sel].mean():.0f}%, lift acc {pct(lifted[sel & acc])} "
                f"rej {pct(lifted[sel & ~acc])}"
                if sel.any()
                else f"[{lo:g}, {hi:g}): -"
            )
        print("    by friction: " + "\n                 ".join(by_mu))
    fig.append(
        "variants",
        {"objects": label, "physics": physics, "lift": rate(lifted), "models": models, "grasps": rows},
    )
    if list_failures:
        print("  failures of paper-model-accepted grasps (object, mu, robust eps, unperturbed eps, source, kind):")
        for r in rows:
            if r["paper"][0] and not r["lifted"]:
                print(
                    f"    {r['object']:<28} mu {r['mu']:.2f}  robust {r['paper'][1]:.4f}  unperturbed "
                    f"{r['paper'][3]:.4f}  {r['source']:<14} {r['kind']}"
                )


def bench_single(args, fig) -> None:
    for label, spec in object_sets(args):
        for physics in args.physics.split(","):
            report_single(label, physics, run_single(args, spec, PHYSICS[physics]), fig, args.list_failures)
