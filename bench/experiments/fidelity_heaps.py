"""``bench_fidelity lowmu``, ``heaps`` and ``pairs``: a box at low friction against Coulomb's bound,
the supervisor on heaps under the dynamic gripper, and the same heap grasps executed once per
physics variant."""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

from bench.experiments.fidelity_variants import BACKEND, MODELS, PHYSICS, failure_kind, pct, protocol, rate
from benchbin.backends import make_backend
from benchbin.grasping.judge import judge_grasp
from benchbin.grasping.robust import QualityConfig
from benchbin.objects import open_object_set
from benchbin.policy import PolicyContext, make_policy
from benchbin.sim.camera import sample_camera
from benchbin.sim.heap import HeapSpec, sample_heap
from benchbin.types import Grasp3D


def lift_box(density: float, mu: float, params: dict):
    """The model's judgement and the dynamic outcome of the box grasped through its centre."""
    p = protocol({"set": "primitives", "names": ["box_30x40x60"], "density_kg_m3": density}, params)
    objs = open_object_set(p.objects)
    be = make_backend(p)
    cam = sample_camera(p.camera, np.random.default_rng(0))
    be.reset(
        HeapSpec(0, ["box_30x40x60"], [np.zeros(2)], [np.array([0, 0, 0, 1.0])], mu, cam), [objs.asset("box_30x40x60")]
    )
    st = be.state().objects[0]
    g = Grasp3D(st.pose[:3, 3].copy(), np.array([1.0, 0, 0]), np.array([0, 0, -1.0]), 0.05)
    j = judge_grasp(g, be.state().objects, mu, p.gripper, p.quality, 0.0)
    r = judge_grasp(g, be.state().objects, mu, p.gripper, QualityConfig.model_validate(MODELS["resist"]), 0.0)
    out = be.execute(g)
    be.close()
    return objs.asset("box_30x40x60").mass_kg, j, r, "lifted" if out.success else out.reason


def bench_lowmu(args, fig) -> None:
    """A 30 x 40 x 60 mm box standing on its end, grasped through its centre across the 30 mm side."""
    print(
        "box 30 x 40 x 60 mm, grasped through its centre across 30 mm, 20 N jaws: dynamic lift vs the model; "
        "Coulomb holds it while 2 mu 20 N > m (g + a)"
    )
    print(
        f"{'mass':>6} {'mu':>5} {'epsilon':>8} {'robust eps':>10} {'model':>7} {'holds load':>10} {'resist':>7} "
        f"{'dynamic':>9} {'(no accel limit)':>17}"
    )
    for mass in (0.05, 0.2):
        density = mass / (0.03 * 0.04 * 0.06)
        for mu in (0.05, 0.075, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.5):
            m, j, r, limited = lift_box(density, mu, {})
            _, _, _, unlimited = lift_box(density, mu, {"arm_accel_m_s2": None})
            print(
                f"{1000 * m:>4.0f} g {mu:>5.3g} {j.epsilon:>8.4f} {j.robust_epsilon:>10.4f} "
                f"{'accept' if j.success else 'reject':>7} {r.info['holds_load']:>10.2f} "
                f"{'accept' if r.success else 'reject':>7} {limited:>9} {unlimited:>17}"
            )
            fig.append(
                "boxes",
                {
                    "mass_kg": m,
                    "mu": mu,
                    "epsilon": j.epsilon,
                    "robust_epsilon": j.robust_epsilon,
                    "model_accepts": j.success,
                    "holds_load": r.info["holds_load"],
                    "resist_accepts": r.success,
                    "dynamic": limited,
                    "dynamic_no_accel_limit": unlimited,
                },
            )


def bench_heaps(args, fig) -> None:
    print(
        f"supervisor on heaps of {args.size} (random_urdfs test), dynamic execution, up to {args.attempts} attempts "
        f"per heap, {args.heaps} heaps"
    )
    for physics in args.physics.split(","):
        for model in args.models.split(","):
            p = protocol(
                {"set": "random_urdfs", "split": "test"},
                {**PHYSICS[physics], "model_verdict": True},
                MODELS[model],
                count=args.size,
            )
            objs = open_object_set(p.objects)
            names = objs.valid_names()
            be = make_backend(p)
            pol = make_policy("supervisor", {}, PolicyContext.from_protocol(p))
            outs, cpu, streak = [], [], []
            for h in range(args.heaps):
                heap = sample_heap(p, p.conditions[0], names, 5000 + h)
                obs = be.reset(heap, [objs.asset(n) for n in heap.objects])
                pol.reset(h)
                run = 0
                for _ in range(args.attempts):
                    if be.num_objects() == 0:
                        break
                    obs.state = be.state()
                    plan = pol.plan(obs)
                    if plan is None:
                        break
                    t0 = time.process_time()
                    out = be.execute(plan.grasp.to_3d(obs.intrinsics, obs.camera_pose))
                    cpu.append(time.process_time() - t0)
                    outs.append(out)
                    run = 0 if out.success else run + 1
                    streak.append(run)
                    obs = be.observe()
            be.close()
            ok = np.array([o.success for o in outs])
            verdict = np.array([bool(o.info.get("model_verdict")) for o in outs])
            kinds = Counter(failure_kind(o) for o in outs if not o.success)
            print(
                f"  physics {physics:<8} model {model:<8}: success {pct(ok)}; model accepts {pct(verdict)} of them "
                f"(lift {pct(ok[verdict])}); failures {dict(kinds)}; longest failure run {max(streak, default=0)}; "
                f"CPU {np.median(cpu):.3f} s/attempt"
            )
            fig.append(
                "variants",
                {
                    "physics": physics,
                    "model": model,
                    "success": rate(ok),
                    "model_accepts": rate(verdict),
                    "accepted_lift": rate(ok[verdict]),
                    "failures": dict(kinds),
                    "longest_failure_run": max(streak, default=0),
                    "cpu_s_per_attempt_median": np.median(cpu),
                },
            )


def bench_pairs(args, fig) -> None:
    """The same model-accepted grasps on the same settled heaps, once per physics variant: each grasp
    is executed on a fresh reset of the heap (which settles alike under every variant: the gripper is
    parked), so every variant's outcomes are paired grasp by grasp."""
    variants = args.physics.split(",")
    print(
        f"paired: up to {args.per_object} model-accepted supervisor candidates on each of {args.heaps} heaps of "
        f"{args.size} (random_urdfs test, heaps seeded 5000 + h as `heaps`), each executed on a fresh reset, "
        f"backend {BACKEND['name']}, physics {variants}"
    )
    base = protocol({"set": "random_urdfs", "split": "test"}, {}, count=args.size)
    objs = open_object_set(base.objects)
    names = objs.valid_names()
    bes = {
        v: make_backend(protocol({"set": "random_urdfs", "split": "test"}, dict(PHYSICS[v]), count=args.size))
        for v in variants
    }
    sup = make_policy("supervisor", {}, PolicyContext.from_protocol(base))
    rows = []
    for h in range(args.heaps):
        heap = sample_heap(base, base.conditions[0], names, 5000 + h)
        assets = [objs.asset(n) for n in heap.objects]
        first = bes[variants[0]]
        first.reset(heap, assets)
        state = first.state()
        sup.reset(h)
        cands = sup.candidates(state)
        rng = np.random.default_rng([args.seed, h, 2])
        picked = []
        for k in rng.permutation(len(cands)):
            j = judge_grasp(cands[k][0], state.objects, state.friction, base.gripper, base.quality, state.table_z)
            if j.success:
                picked.append((cands[k][0], j))
            if len(picked) >= args.per_object:
                break
        for g, j in picked:
            row = {"heap": h, "mu": state.friction, "object": j.object_name}
            for v, be in bes.items():
                be.reset(heap, assets)
                moved = max(float(np.abs(o.pose - o0.pose).max()) for o, o0 in zip(be.state().objects, state.objects))
                if moved > 1e-6:
                    raise RuntimeError(f"heap {h} settled differently under physics {v} ({moved:.2e}): not paired")
                out = be.execute(Grasp3D(g.center, g.axis, g.approach, g.width_m))
                row[v] = (bool(out.success), failure_kind(out), len(out.info.get("touched", [])))
            rows.append(row)
    for be in bes.values():
        be.close()
    print(f"  {len(rows)} grasps on {len({r['heap'] for r in rows})} heaps")
    for v in variants:
        ok = np.array([r[v][0] for r in rows])
        multi = np.array([r[v][2] > 1 for r in rows])
        print(
            f"  {v:<10} lift {pct(ok)}; fingers touched more than one object in {pct(multi)} "
            f"(lift {pct(ok[multi])}; one object: {pct(ok[~multi])}); failures "
            f"{dict(Counter(r[v][1] for r in rows if not r[v][0]))}"
        )
        fig.append(
            "variants",
            {
                "physics": v,
                "lift": rate(ok),
                "touched_several": rate(multi),
                "lift_touched_several": rate(ok[multi]),
                "lift_touched_one": rate(ok[~multi]),
                "failures": dict(Counter(r[v][1] for r in rows if not r[v][0])),
            },
        )
    fig["grasps"] = rows
    if len(variants) >= 2:
        a, b = variants[:2]
        both = Counter((r[a][0], r[b][0]) for r in rows)
        print(
            f"  paired {a} / {b}: both lift {both[(True, True)]}, only {a} {both[(True, False)]}, only {b} "
            f"{both[(False, True)]}, neither {both[(False, False)]}"
        )
        fig["paired"] = {
            "a": a,
            "b": b,
            "both_lift": both[(True, True)],
            "only_a": both[(True, False)],
            "only_b": both[(False, True)],
            "neither": both[(False, False)],
        }
        for r in rows:
            if r[a][0] != r[b][0]:
                print(
                    f"    heap {r['heap']:>3} mu {r['mu']:.2f} {r['object']:<26} {a}: {r[a][1]} (touched {r[a][2]})"
                    f"  {b}: {r[b][1]} (touched {r[b][2]})"
                )
