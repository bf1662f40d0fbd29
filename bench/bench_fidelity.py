"""Fidelity of the dynamic gripper, and how well the quasi-static model predicts it.

    python bench/bench_fidelity.py shapes  [--objects 100]                  # collision shapes vs the mesh
    python bench/bench_fidelity.py single  [--objects 100] [--per-object 8]  # lifts of single objects
    python bench/bench_fidelity.py lowmu                                     # a 50 g box at low friction
    python bench/bench_fidelity.py heaps   [--heaps 20] [--size 5]           # the supervisor on heaps
    python bench/bench_fidelity.py pairs   [--heaps 20] [--physics flat,default]  # the same heap grasps per variant
    python bench/bench_fidelity.py cost    [--heaps 10]                      # dynamic attempt cost, heaps of 10
    python bench/bench_fidelity.py profile --physics default,tip10 [--heaps 6] [--bullet-profile]  # where it goes

``single``: each object (``random_urdfs`` test split, then the foreign meshes of
bench/foreign_meshes.py) is dropped alone on the table in a seeded random orientation; among the
supervisor's executable candidates for its resting pose (database + pose-sampled 4-DOF grasps) that
the model does not reject for a collision, ``--per-object`` are drawn uniformly and each is executed
by the dynamic gripper on a fresh copy of that heap. Every grasp is judged by each model variant, so
one set of physical outcomes scores every model; every physics variant (``--physics``) re-runs them.
Prints per variant: the lift rate of model-accepted grasps, the failure reasons, the lift rate by
robust epsilon (the curve) and by friction for accepted and rejected grasps. Figures depend only on
the seed (``--seed``); times are CPU seconds of this process.

Physics variants (``--physics``, PHYSICS below) are backend params and a gripper setting (where
the fingertips end): ``default`` is the current defaults (finger pad, tips 10 mm past the grasp
centre), ``tip5`` the defaults before December 2026 (tips 5 mm past it), ``flat`` the flat finger
face with 5 mm tips (the defaults before ``finger_pad_m``); the other variants the README measured
with 5 mm tips keep them.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from foreign_meshes import make_folder  # noqa: E402
from heap_attempts import heap_attempts  # noqa: E402

from benchbin.backends import make_backend  # noqa: E402
from benchbin.grasping.judge import judge_grasp  # noqa: E402
from benchbin.grasping.robust import QualityConfig  # noqa: E402
from benchbin.protocol.defaults import overlay  # noqa: E402
from benchbin.objects import open_object_set  # noqa: E402
from benchbin.policy import PolicyContext, make_policy  # noqa: E402
from benchbin.protocol.schema import Protocol  # noqa: E402
from benchbin.sim.camera import sample_camera  # noqa: E402
from benchbin.sim.heap import HeapSpec, sample_friction, sample_heap  # noqa: E402
from benchbin.transforms import random_quat  # noqa: E402
from benchbin.types import Grasp3D  # noqa: E402

# physics variants (pybullet backend params, and for some a gripper setting). The fingertips reach
# 10 mm past the grasp centre by default since December 2026 (5 mm before); since 24 December 2026
# the table and bin walls are static rigid bodies (fixed multibodies before) and the close ends when
# the jaw gap stalls (when the joints reported under 1 mm/s before): every variant the README
# measured before keeps its settings (TIP5, TIP10 pin them), so its figures still reproduce;
# "default" is today's defaults, "tip10" those of early December 2026, "tip5" those before.
BULLET_2026 = {"static_maximal_coordinates": False, "close_stop": "joint_velocity"}  # until 24 December 2026
TIP5 = {"gripper": {"finger_tip_beyond_m": 0.005}, **BULLET_2026}
TIP10 = {"gripper": {"finger_tip_beyond_m": 0.01}, **BULLET_2026}
PHYSICS = {
    # "before" is the gripper as it was before this benchmark
    "before": {**TIP5, "finger_friction_anchor": False, "arm_accel_m_s2": None, "finger_pad_m": 0.0},
    "anchors": {**TIP5, "arm_accel_m_s2": None, "finger_pad_m": 0.0},  # + friction anchors on the fingers
    "flat": {**TIP5, "finger_pad_m": 0.0},  # + the arm's acceleration limit (the defaults until the finger pad)
    "tip5": {**TIP5},  # + the finger pad (finger_pad_m 0.004): the defaults until the 10 mm tips
    "default": {},  # the current defaults: the finger pad, fingertips 10 mm past the centre, a rigid-body table
    "step": {**TIP5, "arm_accel_m_s2": None},  # tip5 less the acceleration limit (also on SAPIEN)
    "exact": {**TIP5, "collision": "exact"},
    "flat+exact": {**TIP5, "collision": "exact", "finger_pad_m": 0.0},
    "exact+erp0.2": {**TIP5, "collision": "exact", "contact_erp": 0.2, "finger_pad_m": 0.0},
    "convex_hull": {**TIP5, "collision": "convex_hull", "finger_pad_m": 0.0},
    "close0.05": {**TIP5, "close_speed_m_s": 0.05, "close_max_s": 1.2, "finger_pad_m": 0.0},
    "iters150": {**TIP5, "grasp_solver_iterations": 150, "lift_solver_iterations": 150, "finger_pad_m": 0.0},
    "pad2": {**TIP5, "finger_pad_m": 0.002},  # a shallower pad
    # the pad's compound of boxes with the face set back 0.01 mm only: the flat face's geometry, the
    # pad's collision shapes (does Bullet grip differently with a compound finger?)
    "padtiny": {**TIP5, "finger_pad_m": 0.00001},
    # fingertips 10 mm past the grasp centre: the model's whole pad lies on the finger; a gripper
    # setting, so the model's collision checks (and quasi_static, datasets) change too. "tip10" is
    # the defaults of early December 2026 (10 mm tips, the table a fixed multibody, the joint-velocity
    # stop), kept for the README's commands that name it
    "tip10": {**TIP10},
    "rigid_table": {"close_stop": "joint_velocity"},  # today's defaults less the stall stop: the table's share
    "tip10+flat": {**TIP10, "finger_pad_m": 0.0},
    "tip10+pad2": {**TIP10, "finger_pad_m": 0.002},
}
# model variants (protocol quality overrides); paper2026: the judge's friction draws until 24 December 2026
MODELS = {
    "paper": {},
    "pad_tip": {"contacts": {"pad_tip_m": 0.005}},
    "resist": {"resistance": {}},
    "resist+pad_tip": {"resistance": {}, "contacts": {"pad_tip_m": 0.005}},
    "paper2026": {"uncertainty": dict(overlay(1)["quality"]["uncertainty"])},  # protocol version 1's draws
}
DELTA = QualityConfig().metric.threshold
EPS_BINS = [-1.0, 1e-9, 0.001, 0.002, 0.003, 0.005, 1.0]
MU_BINS = [0.0, 0.2, 0.35, 0.5, 0.7, 1.01]


BACKEND = {"name": "pybullet"}  # --backend
LIST_FAILURES = False  # --list-failures


def protocol(objects: dict, params: dict, quality: dict | None = None, count: int = 1, **extra) -> Protocol:
    params = dict(params)
    if "gripper" in params:  # a physics variant may change the gripper (both judges see it)
        extra["gripper"] = params.pop("gripper")
    if BACKEND["name"] != "pybullet":  # how Bullet holds the table: no other engine has the setting
        params.pop("static_maximal_coordinates", None)
    return Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "fidelity",
            "objects": objects,
            "quality": quality or {},
            "backend": {"name": BACKEND["name"], "execution": "dynamic", "params": {"model_verdict": False, **params}},
            "conditions": [{"name": f"heap{count}", "heap": {"count": count}, "trials": 1}],
            "policies": ["supervisor"],
            **extra,
        }
    )


def object_sets(args) -> list[tuple[str, dict]]:
    foreign = make_folder(Path(tempfile.gettempdir()) / "benchbin_foreign_meshes")
    return [("random_urdfs test", {"set": "random_urdfs", "split": "test"}), ("foreign meshes", {"path": str(foreign)})]


def single_heap(p: Protocol, name: str, index: int, seed: int) -> HeapSpec:
    rng = np.random.default_rng([seed, index])
    friction = sample_friction(p.sim, rng)
    cam = sample_camera(p.camera, rng)
    return HeapSpec(seed * 1000 + index, [name], [np.zeros(2)], [random_quat(rng)], friction, cam)


def failure_kind(out) -> str:
    if out.success:
        return "lifted"
    if out.reason == "slipped":
        return "slipped, jaws closed fully" if out.info.get("gap_m", 1.0) < 0.001 else "slipped, jaws on the object"
    return out.reason


# -- collision shapes ---------------------------------------------------------------------------------
def bench_shapes(args) -> None:
    import trimesh

    print(
        "collision shape vs the mesh the grasp database uses: rays at 400 surface points per object "
        "(within 45 deg of the normal), pybullet ray test vs Embree"
    )
    print(
        f"{'objects':<18} {'collision':<14} {'|offset| median':>15} {'p90':>6} {'normal angle median':>20} {'p90':>6}"
    )
    for label, spec in object_sets(args):
        for mode in ("decomposition", "convex_hull", "exact"):
            p = protocol(spec, {"collision": mode})
            objs = open_object_set(p.objects)
            be = make_backend(p)
            off, ang = [], []
            rng = np.random.default_rng(0)
            for name in objs.valid_names()[: args.objects]:
                a = objs.asset(name)
                be.world.reset(0.5)
                uid = be.world.add(a, [0, 0, 0.5], [0, 0, 0, 1])
                T = be.world.pose(uid)
                pts, _ = trimesh.sample.sample_surface(a.mesh, 400, seed=1)
                d = rng.normal(size=(400, 3))
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                o = pts - d * 2 * (a.bounding_radius + 0.02)
                t_mesh, tri = a.raycaster().first_hits(o, d)
                n_mesh = a.raycaster().face_normals[np.where(tri >= 0, tri, 0)]
                ow, dw = o @ T[:3, :3].T + T[:3, 3], d @ T[:3, :3].T
                L = 4 * (a.bounding_radius + 0.02)
                hits = be.world.client.rayTestBatch(ow.tolist(), (ow + dw * L).tolist())
                t_pb = np.array([h[2] * L if h[0] == uid else np.inf for h in hits])
                n_pb = np.array([h[4] for h in hits]) @ T[:3, :3]
                cos = np.abs(np.einsum("ij,ij->i", n_mesh, d))
                ok = np.isfinite(t_mesh) & np.isfinite(t_pb) & (cos > 0.7)
                off.append(np.median(np.abs(t_mesh - t_pb)[ok] * cos[ok]))
                ang.append(
                    np.median(np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n_mesh[ok], n_pb[ok]), -1, 1))))
                )
            be.close()
            off, ang = 1000 * np.asarray(off), np.asarray(ang)
            print(
                f"{label:<18} {mode:<14} {np.median(off):>12.2f} mm {np.percentile(off, 90):>6.2f} "
                f"{np.median(ang):>17.1f} deg {np.percentile(ang, 90):>6.1f}"
            )
    print("(per object medians; the offset includes pybullet's 1 mm collision margin around mesh shapes)")


# -- single objects -------------------------------------------------------------------------------------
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


def pct(x) -> str:
    x = np.asarray(x, dtype=float)
    return f"{100 * x.mean():5.1f}% ({int(x.sum())}/{len(x)})" if len(x) else "   -   "


def report_single(label: str, physics: str, rows: list[dict]) -> None:
    lifted = np.array([r["lifted"] for r in rows])
    mu = np.array([r["mu"] for r in rows])
    print(
        f"\n[{label}] physics {physics}: {len(rows)} grasps on {len({r['object'] for r in rows})} objects, "
        f"all lift {pct(lifted)}, CPU {np.mean([r['cpu_s'] for r in rows]):.3f} s/attempt"
    )
    for m in MODELS:
        acc = np.array([r[m][0] for r in rows])
        eps = np.array([r[m][1] for r in rows])
        kinds = Counter(r["kind"] for r, a in zip(rows, acc) if a and not r["lifted"])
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
    if LIST_FAILURES:
        print("  failures of paper-model-accepted grasps (object, mu, robust eps, unperturbed eps, source, kind):")
        for r in rows:
            if r["paper"][0] and not r["lifted"]:
                print(
                    f"    {r['object']:<28} mu {r['mu']:.2f}  robust {r['paper'][1]:.4f}  unperturbed "
                    f"{r['paper'][3]:.4f}  {r['source']:<14} {r['kind']}"
                )


def bench_single(args) -> None:
    for label, spec in object_sets(args):
        for physics in args.physics.split(","):
            report_single(label, physics, run_single(args, spec, PHYSICS[physics]))


# -- low friction ---------------------------------------------------------------------------------------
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


def bench_lowmu(args) -> None:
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


# -- heaps ----------------------------------------------------------------------------------------------
def bench_heaps(args) -> None:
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


def bench_pairs(args) -> None:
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
    if len(variants) >= 2:
        a, b = variants[:2]
        both = Counter((r[a][0], r[b][0]) for r in rows)
        print(
            f"  paired {a} / {b}: both lift {both[(True, True)]}, only {a} {both[(True, False)]}, only {b} "
            f"{both[(False, True)]}, neither {both[(False, False)]}"
        )
        for r in rows:
            if r[a][0] != r[b][0]:
                print(
                    f"    heap {r['heap']:>3} mu {r['mu']:.2f} {r['object']:<26} {a}: {r[a][1]} (touched {r[a][2]})"
                    f"  {b}: {r[b][1]} (touched {r[b][2]})"
                )


# -- attempt cost ---------------------------------------------------------------------------------------
def cost_attempts(params: dict, heaps: int):
    """The cost bench's attempts: force-closure on random_urdfs test heaps of 10 (seeds 2000 + h), at most
    3 per heap. Yields (backend, grasp) before each; the caller executes it."""
    return heap_attempts(protocol({"set": "random_urdfs", "split": "test"}, params, count=10), heaps)


def bench_cost(args) -> None:
    print(
        f"dynamic attempt cost on heaps of 10 (random_urdfs test, force-closure grasps, {args.heaps} heaps x 3 "
        "attempts): CPU seconds of execute()"
    )
    for label, params in (
        ("model_verdict off", {"model_verdict": False}),
        ("model_verdict on", {"model_verdict": True}),
        ("on, collision exact", {"model_verdict": True, "collision": "exact"}),
        ("on, flat finger face", {"model_verdict": True, "finger_pad_m": 0.0}),
        ("on, multibody table", {"model_verdict": True, "static_maximal_coordinates": False}),
        ("on, joint-velocity stop", {"model_verdict": True, "close_stop": "joint_velocity"}),
        ("on, both as before", {"model_verdict": True, **BULLET_2026}),
        ("on, as before, 5 mm tips", {"model_verdict": True, **TIP5}),
    ):
        cpu, verdict_cpu = [], []
        for be, g in cost_attempts(params, args.heaps):
            if params["model_verdict"]:
                from benchbin.backends.heap.verdict import quasi_static_verdict

                t0 = time.process_time()
                quasi_static_verdict(be, g)
                verdict_cpu.append(time.process_time() - t0)
            t0 = time.process_time()
            be.execute(g)
            cpu.append(time.process_time() - t0)
        extra = f"; of which the verdict {np.median(verdict_cpu):.4f} s" if verdict_cpu else ""
        print(
            f"  {label:<25} median {np.median(cpu):.3f} s, p90 {np.percentile(cpu, 90):.3f} s ({len(cpu)} "
            f"attempts){extra}"
        )


def bench_profile(args) -> None:
    """Where a dynamic attempt's time goes (pybullet): the cost bench's attempts per physics variant,
    split by phase (approach, close, lift, hold, settling after; steps and CPU per attempt, CPU per
    step); with --bullet-profile also Bullet's own timings (STATE_LOGGING_PROFILE_TIMINGS) summed over
    the attempts: the solver's and collision detection's shares of the step and the contact rows (the
    logging slows every step: read the phase times from a run without it)."""
    import contextlib
    import json
    import os
    import re

    import pybullet

    import benchbin.backends.heap.dynamic as dynamic
    from benchbin.backends.heap.backend import HeapBackend
    from benchbin.backends.pybullet.gripper import Gripper
    from benchbin.backends.pybullet.world import World

    phase = ["other"]
    cpu, steps = Counter(), Counter()

    @contextlib.contextmanager
    def patched(obj, name, wrap):
        real = getattr(obj, name)
        setattr(obj, name, wrap(real))
        try:
            yield
        finally:
            setattr(obj, name, real)

    def in_phase(label_of):
        def wrap(real):
            def run(*a, **k):
                before, phase[0] = phase[0], label_of(*a, **k)
                try:
                    return real(*a, **k)
                finally:
                    phase[0] = {"approach": "close", "lift": "hold"}.get(phase[0], before)

            return run

        return wrap

    def counted(real):
        def step(self, n=1):
            t0 = time.process_time()
            real(self, n)
            cpu[phase[0]] += time.process_time() - t0
            steps[phase[0]] += n

        return step

    def timed(label):  # a phase that does not step (the verdict)
        def wrap(real):
            def run(*a, **k):
                t0 = time.process_time()
                try:
                    return real(*a, **k)
                finally:
                    cpu[label] += time.process_time() - t0

            return run

        return wrap

    def bullet_timings(path: str, into: Counter, calls: Counter) -> None:
        open_ = []
        for e in json.load(open(path))["traceEvents"]:
            name = re.sub(r"\d+$", "", e["name"])  # pybullet numbers repeated names
            if e["ph"] == "B":
                open_.append((name, e["ts"]))
            elif e["ph"] == "E":
                while open_:
                    n, ts = open_.pop()
                    if n == name:
                        into[name] += e["ts"] - ts
                        calls[name] += 1
                        break

    lift_or_approach = lambda self, start, end, *a, **k: "lift" if end[2] > start[2] + 1e-6 else "approach"
    for variant in args.physics.split(","):
        cpu.clear()
        steps.clear()
        bt, bc = Counter(), Counter()
        n = 0
        with (
            patched(World, "step", counted),
            patched(Gripper, "move_linear", in_phase(lift_or_approach)),
            patched(HeapBackend, "after_attempt", in_phase(lambda *a: "settling after")),
            patched(dynamic, "quasi_static_verdict", timed("verdict")),
        ):
            for be, g in cost_attempts({"model_verdict": True, **PHYSICS[variant]}, args.heaps):
                log = None
                if args.bullet_profile:
                    path = os.path.join(tempfile.gettempdir(), f"benchbin_profile_{os.getpid()}.json")
                    log = be.world.client.startStateLogging(pybullet.STATE_LOGGING_PROFILE_TIMINGS, path)
                phase[0] = "execute"
                t0 = time.process_time()
                be.execute(g)
                cpu["execute"] += time.process_time() - t0
                phase[0] = "other"
                n += 1
                if log is not None:
                    be.world.client.stopStateLogging(log)
                    for f in Path(path).parent.glob(Path(path).name + "*"):  # pybullet appends a suffix
                        bullet_timings(str(f), bt, bc)
                        f.unlink()
        print(f"physics {variant}: {n} attempts, execute {1000 * cpu['execute'] / n:.1f} ms CPU per attempt")
        for ph in ("verdict", "approach", "close", "lift", "hold", "settling after"):
            per_step = f", {1e6 * cpu[ph] / steps[ph]:.0f} us per step" if steps[ph] else ""
            print(f"  {ph:<15} {1000 * cpu[ph] / n:6.1f} ms, {steps[ph] / n:6.1f} steps per attempt{per_step}")
        if bt:
            total = bt["internalSingleStepSimulation"]
            print(
                f"  Bullet: steps {total / 1e3:.0f} ms (profiled), solver (processIslands) "
                f"{100 * bt['processIslands'] / total:.0f} %, collision detection "
                f"{100 * bt['performDiscreteCollisionDetection'] / total:.0f} %; contact rows: multibody "
                f"{bc['setupMultiBodyContactConstraint']:,}, multibody rolling friction "
                f"{bc['addMultiBodyRollingFrictionConstraint']:,}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["shapes", "single", "lowmu", "heaps", "pairs", "cost", "profile"])
    ap.add_argument("--objects", type=int, default=100, help="objects per set")
    ap.add_argument("--per-object", type=int, default=8)
    ap.add_argument("--physics", default="flat,tip5,default", help=f"comma-separated, of {list(PHYSICS)}")
    ap.add_argument("--models", default="paper,pad_tip", help=f"comma-separated, of {list(MODELS)} (heaps)")
    ap.add_argument("--heaps", type=int, default=20)
    ap.add_argument("--size", type=int, default=5)
    ap.add_argument("--attempts", type=int, default=5)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--backend",
        default="pybullet",
        help="pybullet or sapien (physics variants: only the params that backend has, e.g. default, step, exact)",
    )
    ap.add_argument(
        "--bullet-profile",
        action="store_true",
        help="profile: also Bullet's own timings (slow: about 40 MB of trace per attempt, read and deleted)",
    )
    ap.add_argument("--list-failures", action="store_true", help="single: list every model-accepted grasp that fails")
    ap.add_argument(
        "--vhacd",
        default=None,
        metavar="HULLS,RESOLUTION,VERTICES",
        help="V-HACD settings of the decompositions instead of benchbin.objects.decompose.VHACD_PARAMS "
        "(cached under their own key)",
    )
    args = ap.parse_args()
    if args.vhacd:
        from benchbin.objects import decompose

        hulls, res, verts = (int(x) for x in args.vhacd.split(","))
        decompose.VHACD_PARAMS = {"maxConvexHulls": hulls, "resolution": res, "maxNumVerticesPerCH": verts}
        print(f"V-HACD: {decompose.VHACD_PARAMS}")
    BACKEND["name"] = args.backend
    global LIST_FAILURES
    LIST_FAILURES = args.list_failures
    {
        "shapes": bench_shapes,
        "single": bench_single,
        "lowmu": bench_lowmu,
        "heaps": bench_heaps,
        "pairs": bench_pairs,
        "cost": bench_cost,
        "profile": bench_profile,
    }[args.what](args)


if __name__ == "__main__":
    main()
