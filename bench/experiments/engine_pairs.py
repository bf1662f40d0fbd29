"""Why pybullet and SAPIEN disagree, grasp by grasp: the same placed heap and the same grasp in both
engines, and which one change of one engine's physics makes them agree.

    benchbin run protocols/table2.yaml --set seed=5 --set backend.name=sapien \\
        --set 'conditions=[{name: heap5, heap: {count: 5}, trials: 60}]' --out results/judges/sapien
    python -m bench.experiments.engine_pairs results/judges/sapien/heaps [--heaps 60] [--workers 2] [--json]

Each manifest (a heap SAPIEN dropped and settled; pybullet holds such heaps within a few mm, its
1 mm collision margin lifting every object) is placed on pybullet, and each of Table 2's policies
(the protocol's own, with their seeds) plans one grasp on that placed heap's first image. Every
grasp is then executed on a fresh placement of the heap under each variant below, so every
variant's outcome is paired grasp by grasp with every other's.

The attribution: a grasp on which pybullet and SAPIEN disagree is *accounted for* by a cause when
the cause's variant, which moves one engine toward the other in that one respect, gives the other
engine's outcome:

- fingertips pressed onto the table: both engines with ``gripper.clip_to_table`` (the grasp raised
  until its fingertips clear the table) agree; counted over the grasps that put the tips below it;
- closing friction: pybullet with Bullet's velocity-level friction on the fingers
  (``finger_friction_anchor: false``) gives SAPIEN's outcome;
- rolling friction: pybullet without rolling and spinning friction (PhysX has none);
- collision margin: SAPIEN with pybullet's 1 mm skin (``rest_offset_m: 0.0005``) gives pybullet's.

The floor: the same grasp moved 0.5 mm sideways in pybullet, a change that stands for none of
the causes; the share of grasps it flips is how often any change flips an outcome by chance. Each
variant's flips of grasps the engines agreed on are the same floor measured on that variant.
"""

from __future__ import annotations

import argparse
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.cache import file_sha256
from benchbin.gripper_geometry import GripperGeometry
from benchbin.protocol.load import load_protocol
from benchbin.run.heap_jobs import HeapSource, placed_heap
from benchbin.run.jobs import TrialJob, policy_seed
from benchbin.run.trial import TrialContext
from benchbin.shipped import protocols_dir
from benchbin.types import Grasp3D

JITTER_M = 0.0005
# name: (engine, backend.params, gripper settings, jitter the grasp)
VARIANTS = {
    "pybullet": ("pybullet", {}, {}, False),
    "sapien": ("sapien", {}, {}, False),
    "pybullet clipped": ("pybullet", {}, {"clip_to_table": True}, False),
    "sapien clipped": ("sapien", {}, {"clip_to_table": True}, False),
    "pybullet velocity friction": ("pybullet", {"finger_friction_anchor": False}, {}, False),
    "pybullet no rolling friction": ("pybullet", {"rolling_friction": 0.0, "spinning_friction": 0.0}, {}, False),
    "sapien 1 mm skin": ("sapien", {"rest_offset_m": 0.0005}, {}, False),
    "pybullet jittered": ("pybullet", {}, {}, True),
}
# cause: (variant, the engine whose outcome it must give, or None: the clipped pair must agree)
CAUSES = {
    "fingertips pressed onto the table": ("pybullet clipped", None),
    "closing friction": ("pybullet velocity friction", "sapien"),
    "rolling friction": ("pybullet no rolling friction", "sapien"),
    "collision margin": ("sapien 1 mm skin", "pybullet"),
    "(floor: a 0.5 mm move)": ("pybullet jittered", "sapien"),
}


def protocol(engine: str, params: dict, gripper: dict, seed: int):
    sets = [f"seed={seed}", f"backend.name={engine}", "conditions=[{name: heap5, heap: {count: 5}, trials: 1}]"]
    sets += [f"backend.params.{k}={v}" for k, v in params.items()]
    sets += [f"gripper.{k}={v}" for k, v in gripper.items()]
    return load_protocol(protocols_dir() / "table2.yaml", sets)


def _job(path: Path) -> TrialJob:
    """The trial job that places the manifest at ``path`` (read once per heap)."""
    from benchbin.heaps.manifest import read_manifest

    m = read_manifest(path)
    src = HeapSource(str(path), file_sha256(path), tolerance_m=1.0, moved="warn")
    return TrialJob(m.condition, m.trial, "", m.heap_seed, src)


def _place(ctx, job):
    heap, assets, _ = placed_heap(ctx, ctx.object_set(ctx.protocol.conditions[0]), job)
    obs = ctx.backend.reset(heap, assets)
    return obs, dict(ctx.backend.stats.get("placed") or {})


def _jittered(g: Grasp3D, rng) -> Grasp3D:
    a = rng.uniform(0, 2 * np.pi)
    return Grasp3D(g.center + JITTER_M * np.array([np.cos(a), np.sin(a), 0.0]), g.axis, g.approach, g.width_m)


_CONTEXTS: dict = {}  # per worker process: one TrialContext per variant (its backend, its policies)


def _contexts(seed: int) -> dict:
    if seed not in _CONTEXTS:
        _CONTEXTS[seed] = {
            v: TrialContext(protocol(e, p, gr, seed), Path(".")) for v, (e, p, gr, _) in VARIANTS.items()
        }
    return _CONTEXTS[seed]


def heap_rows(args_tuple) -> list[dict]:
    """Every policy's first grasp on one manifest's heap, executed under every variant."""
    path, seed = args_tuple
    ctxs = _contexts(seed)
    base = ctxs["pybullet"]
    job = _job(path)
    obs, _ = _place(base, job)  # one placement: every policy plans on the same first image and state
    state = base.backend.state()
    geo = GripperGeometry.of(base.protocol.gripper)
    grasps = []
    for label in [e.key for e in base.protocol.policy_entries()]:
        policy = base.policy(label)
        policy.reset(policy_seed(job.seed, label))
        if policy.needs_state:
            obs.state = state
        plan = policy.plan(obs)
        if plan is not None:
            grasps.append((label, plan.executed(obs.intrinsics, obs.camera_pose)))
    rows = []
    for label, g in grasps:
        low = float(geo.lowest_tip_zs(g.center[None], g.axis[None], g.approach, g.width_m)[0])
        tip = low - state.table_z
        row = {"heap": path.name, "trial": job.trial, "policy": label, "tip_above_table_m": tip, "shift": {}}
        rng = np.random.default_rng([seed, job.trial, 7])
        for v, (_, _, _, jitter) in VARIANTS.items():
            ctx = ctxs[v]
            _, placed = _place(ctx, job)
            out = ctx.backend.execute(_jittered(g, rng) if jitter else g)
            row[v] = [bool(out.success), out.reason]
            row["shift"][v] = placed.get("max_shift_m")
        rows.append(row)
    return rows


def attribute(rows: list[dict]) -> dict:
    """Per cause: the disagreements it accounts for, and the agreements its variant breaks."""
    ok = {v: np.array([r[v][0] for r in rows]) for v in VARIANTS}
    below = np.array([r["tip_above_table_m"] < 0 for r in rows])
    differ = ok["pybullet"] != ok["sapien"]
    out = {"grasps": len(rows), "disagree": int(differ.sum()), "tips_below": int(below.sum())}
    out["disagree_tips_below"] = int((differ & below).sum())
    out["jitter_flips_pybullet"] = int((ok["pybullet jittered"] != ok["pybullet"]).sum())
    for cause, (v, target) in CAUSES.items():
        if target is None:  # the two engines with the grasp clipped
            fixed = ok["pybullet clipped"] == ok["sapien clipped"]
            broke = ok["pybullet clipped"] != ok["sapien clipped"]
            scope = below
        else:
            fixed = ok[v] == ok[target]
            broke = ok[v] != ok[target]
            scope = np.ones(len(rows), dtype=bool)
        out[cause] = {
            "variant": v,
            "accounts_for": int((differ & fixed & scope).sum()),
            "of": int((differ & scope).sum()),
            "breaks": int((~differ & broke & scope).sum()),
            "of_agreeing": int((~differ & scope).sum()),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("heaps", help="a folder of heap manifests (a run's heaps/), SAPIEN-settled")
    ap.add_argument("--heaps", dest="count", type=int, default=60, help="the first N manifests")
    ap.add_argument("--seed", type=int, default=5, help="Table 2's seed (the policies' seeds follow it)")
    ap.add_argument("--workers", type=int, default=2)
    add_json_argument(ap)
    args = ap.parse_args()
    paths = sorted(p for p in Path(args.heaps).rglob("*.json") if ".mismatch" not in p.name)[: args.count]
    with Figures(__spec__, args) as fig:
        with ProcessPoolExecutor(args.workers) as pool:
            rows = [r for rs in pool.map(heap_rows, [(p, args.seed) for p in paths]) for r in rs]
        fig["grasps"] = rows
        res = attribute(rows)
        fig["attribution"] = res
        print(f"{len(rows)} grasps (Table 2's policies' first grasps) on {len(paths)} heaps placed from {args.heaps}")
        for v in VARIANTS:
            s = np.array([r[v][0] for r in rows])
            fails = Counter(r[v][1] for r in rows if not r[v][0])
            print(f"  {v:<30} lift {s.mean():6.1%} ({s.sum()}/{len(s)}); failures {dict(fails.most_common(4))}")
        sh = np.array([r["shift"]["pybullet"] for r in rows], dtype=float)
        print(
            f"  pybullet's placement moved objects a median {1000 * np.median(sh):.2f} mm (max {1000 * sh.max():.2f})"
        )
        pairs = Counter((r["pybullet"][0], r["sapien"][0]) for r in rows)
        print(
            f"  pybullet / sapien: both lift {pairs[(True, True)]}, only pybullet {pairs[(True, False)]}, only sapien "
            f"{pairs[(False, True)]}, neither {pairs[(False, False)]}; {res['disagree']} disagree, "
            f"{res['disagree_tips_below']} of them with the fingertips below the table top "
            f"({res['tips_below']} grasps put them there)"
        )
        for policy in sorted({r["policy"] for r in rows}):
            mine = [r for r in rows if r["policy"] == policy]
            pb, sap = (np.array([r[v][0] for r in mine]) for v in ("pybullet", "sapien"))
            print(
                f"    {policy:<22} pybullet {pb.mean():6.1%}  sapien {sap.mean():6.1%}  disagree "
                f"{(pb != sap).sum()}/{len(mine)}"
            )
        print(f"  the 0.5 mm move flips pybullet's own outcome on {res['jitter_flips_pybullet']} of {len(rows)} grasps")
        print("  cause: disagreements its variant accounts for; agreements it breaks (the same change's noise)")
        for cause in CAUSES:
            c = res[cause]
            print(
                f"    {cause:<36} {c['accounts_for']:>3} of {c['of']:<4} breaks {c['breaks']:>3} of "
                f"{c['of_agreeing']:<4} ({c['variant']})"
            )


if __name__ == "__main__":
    main()
