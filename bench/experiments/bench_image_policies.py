"""Where the image policies lose grasps on heaps of 5 (random_urdfs test), one attempt per heap.

    python bench/bench_image_policies.py first [--heaps 30] [--policies P;P...] [--execution quasi_static]
        [--variants noisy,clean,rescaled]
    python bench/bench_image_policies.py single [--objects 100] [--seed 7] [--policies P;P...]
    python bench/bench_image_policies.py seeds [--heaps 20] [--policy dexnet-2.1] [--params '{"eps": 0.9}']
        [--mu-blind K]

``first``: each heap is dropped once (seeds 1000 + i, table2's seed 2) and every policy plans its
first attempt on three versions of the same observation: the noisy image, the noiseless render
(``clean``), and the noisy image divided by its scale on the background (``rescaled``: what
``noise.table_calibration`` does; here the scale is taken against the noiseless render, the
backend takes it against the known background). Each plan is executed on a fresh reset of the
heap; prints success and failure reasons per policy and variant. A policy is ``name`` or
``name:{json params}``, separated by ``;``.

``single``: every ``random_urdfs`` test object is dropped alone on the table (the orientation and
friction of ``bench_fidelity single`` at ``--seed``) and each policy plans once on the cell's
calibrated observation: which objects get no grasp at all, and how high they rest.

``seeds``: Dex-Net 2.1 (or ``--policy``) plans on the rescaled image and each of its 250 CEM seed candidates is
judged by the quasi-static model with full state: the fraction of seeds the model accepts, the
heaps with at least one, whether the network's top-ranked seed and the returned plan are
accepted, and the network's AP over the seeds. ``--mu-blind K`` adds an oracle that knows the heap
but not its friction: each seed scored by its acceptance averaged over K quantiles of the friction
prior; its AP over the seeds and whether its top seed is accepted at the heap's friction bound
what any ranking from the image alone (which cannot see friction) could reach on these seeds.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np

from bench.experiments.fidelity_variants import single_heap
from bench.figures import Figures, add_json_argument
from benchbin.backends import make_backend
from benchbin.grasping.judge import judge_grasp
from benchbin.objects import open_object_set
from benchbin.policy import PolicyContext, make_policy
from benchbin.protocol.schema import Protocol
from benchbin.sim.heap import sample_heap
from benchbin.types import Grasp2D, Observation


def setup(n: int, execution: str):
    p = Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "bench-image-policies",
            "seed": 2,
            "objects": {"set": "random_urdfs", "split": "test"},
            "backend": {"name": "pybullet", "execution": execution},
            "conditions": [{"name": "heap5", "heap": {"count": 5}, "trials": n}],
            "policies": ["random"],
        }
    )
    objs = open_object_set(p.objects)
    return p, objs, make_backend(p), PolicyContext.from_protocol(p)


def heaps(p, objs, be, n: int):
    """(seed, heap, assets, noisy observation, noiseless depth, the image's scale) per heap."""
    names = objs.valid_names()
    for seed in range(n):
        heap = sample_heap(p, p.conditions[0], names, 1000 + seed)
        assets = [objs.asset(x) for x in heap.objects]
        obs = be.reset(heap, assets)
        clean, labels = be.render()
        bg = (labels < 0) & (clean > 0) & (obs.depth > 0)
        yield seed, heap, assets, obs, clean, float(np.median(obs.depth[bg] / clean[bg]))


def bench_first(args, fig) -> None:
    p, objs, be, ctx = setup(args.heaps, args.execution)
    policies = make_policies(args.policies, ctx)
    variants = args.variants.split(",")
    res: dict = {}
    for seed, heap, assets, obs, clean, scale in heaps(p, objs, be, args.heaps):
        images = {
            "noisy": obs.depth,
            "clean": clean.astype(np.float32),
            "rescaled": (obs.depth / scale).astype(np.float32),
        }
        for v in variants:
            o = Observation(images[v], obs.intrinsics, obs.camera_pose, obs.segmask)
            for label, pol in policies.items():
                pol.reset(seed)
                plan = pol.plan(o)
                if plan is None:
                    reason = "no_grasp"
                else:
                    be.reset(heap, assets)
                    out = be.execute(plan.executed(obs.intrinsics, obs.camera_pose))
                    reason = "success" if out.success else out.reason
                res.setdefault((label, v), []).append(reason)
    be.close()
    print(f"first attempts on {args.heaps} heaps of 5, {args.execution}:")
    for (label, v), reasons in res.items():
        c = Counter(reasons)
        print(f"  {label:<50} {v:<9} success {c['success']}/{len(reasons)}  {dict(c)}")
        fig.append("first", {"policy": label, "variant": v, "attempts": len(reasons), "reasons": dict(c)})


def make_policies(specs: str, ctx) -> dict:
    """``name`` or ``name:{json params}``, separated by ``;``."""
    out = {}
    for spec in specs.split(";"):
        name, _, params = spec.partition(":")
        out[spec] = make_policy(name, json.loads(params) if params else {}, ctx)
    return out


def bench_single(args, fig) -> None:
    p = Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "bench-image-policies",
            "objects": {"set": "random_urdfs", "split": "test"},
            "backend": {"name": "pybullet", "execution": "quasi_static"},
            "noise": {"table_calibration": True},
            "conditions": [{"name": "heap1", "heap": {"count": 1}, "trials": 1}],
            "policies": ["random"],
        }
    )
    objs = open_object_set(p.objects)
    be = make_backend(p)
    policies = make_policies(args.policies, PolicyContext.from_protocol(p))
    heights, none = [], {label: [] for label in policies}
    names = objs.valid_names()[: args.objects]
    for i, name in enumerate(names):
        obs = be.reset(single_heap(p, name, i, args.seed), [objs.asset(name)])
        st = be.state().objects[0]
        v = objs.asset(name).mesh.vertices @ st.pose[:3, :3].T + st.pose[:3, 3]
        heights.append(float(v[:, 2].max() - be.state().table_z))
        for label, pol in policies.items():
            pol.reset(i)
            if pol.plan(obs) is None:
                none[label].append(i)
    be.close()
    h = 1000 * np.asarray(heights)
    print(
        f"{len(names)} random_urdfs test objects alone on the table (seed {args.seed}), one plan each; "
        f"resting heights {h.min():.0f}-{h.max():.0f} mm, {np.sum(h < 25)} under 25 mm"
    )
    for label, idx in none.items():
        hh = h[idx]
        span = f", {hh.min():.0f}-{hh.max():.0f} mm high" if len(idx) else ""
        print(f"  {label:<60} no grasp on {len(idx)} objects{span}")
        fig.append("single", {"policy": label, "no_grasp_objects": [names[i] for i in idx], "heights_mm": hh})
    fig["resting_heights_mm"] = dict(zip(names, h))


def friction_quantiles(sim, k: int) -> np.ndarray:
    """The heap friction prior's (truncated normal) quantiles at (2 i + 1) / (2 k), i < k."""
    from scipy.stats import truncnorm

    f = sim.friction
    sd = float(np.sqrt(f.variance))
    return truncnorm.ppf(
        (2 * np.arange(k) + 1) / (2 * k), (f.low - f.mean) / sd, (f.high - f.mean) / sd, loc=f.mean, scale=sd
    )


def bench_seeds(args, fig) -> None:
    from sklearn.metrics import average_precision_score

    p, objs, be, ctx = setup(args.heaps, "quasi_static")
    pol = make_policy(args.policy, json.loads(args.params), ctx)
    qs, oks, rows, blind = [], [], [], []
    mus = friction_quantiles(p.sim, args.mu_blind) if args.mu_blind else []
    for seed, heap, assets, obs, clean, scale in heaps(p, objs, be, args.heaps):
        o = Observation((obs.depth / scale).astype(np.float32), obs.intrinsics, obs.camera_pose, obs.segmask)
        pol.reset(seed)
        plan = pol.plan(o)
        if plan is None:
            continue
        st = be.state()
        c = plan.info["candidates"]

        def accepted(g3, mu=st.friction) -> bool:
            return judge_grasp(g3, st.objects, mu, p.gripper, p.quality, st.table_z, st.obstacles).success

        grasps = [
            Grasp2D(
                tuple(c["center_px"][k]), float(c["angle_rad"][k]), float(c["depth_m"][k]), p.gripper.max_width_m
            ).to_3d(obs.intrinsics, obs.camera_pose)
            for k in range(len(c["q"]))
        ]
        ok = np.array([accepted(g) for g in grasps])
        q = np.asarray(c["q"])
        qs += list(q)
        oks += list(ok)
        blind_top = None
        if args.mu_blind:  # each seed's acceptance averaged over the prior's friction quantiles
            score = np.mean([[accepted(g, mu) for g in grasps] for mu in mus], axis=0)
            blind += list(score)
            blind_top = bool(ok[np.lexsort((q, score))[-1]])  # best mean acceptance, ties by the network's q
        rows.append(
            (
                ok.mean(),
                ok[np.argmax(q)],
                accepted(plan.executed(obs.intrinsics, obs.camera_pose)),
                np.nan if blind_top is None else blind_top,
            )
        )
        print(
            f"  heap {seed}: mu {st.friction:.2f}, seeds accepted {ok.mean():.2f}, top-q seed "
            f"{bool(ok[np.argmax(q)])}, "
            f"plan {rows[-1][2]}" + ("" if blind_top is None else f", mu-blind top seed {blind_top}"),
            flush=True,
        )
    be.close()
    r = np.array(rows, dtype=float)
    print(
        f"{len(rows)} heaps: seeds accepted {np.mean(oks):.3f}, AP of q over seeds "
        f"{average_precision_score(oks, qs):.3f}; heaps with an accepted seed {np.mean(r[:, 0] > 0):.2f}, "
        f"top-ranked seed accepted {r[:, 1].mean():.2f}, plan accepted {r[:, 2].mean():.2f}"
    )
    fig.figures.update(
        heaps=len(rows),
        seeds_accepted=np.mean(oks),
        seed_ap=average_precision_score(oks, qs),
        heaps_with_accepted_seed=np.mean(r[:, 0] > 0),
        top_seed_accepted=r[:, 1].mean(),
        plan_accepted=r[:, 2].mean(),
    )
    if args.mu_blind:
        fig["mu_blind"] = {
            "quantiles": mus,
            "seed_ap": average_precision_score(oks, blind),
            "top_seed_accepted": r[:, 3].mean(),
        }
        print(
            f"mu-blind oracle (each seed's acceptance over the friction prior's {args.mu_blind} quantiles "
            f"{', '.join(f'{m:.2f}' for m in mus)}, full state otherwise): AP over seeds "
            f"{average_precision_score(oks, blind):.3f}, its top seed accepted {r[:, 3].mean():.2f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["first", "single", "seeds"])
    ap.add_argument("--objects", type=int, default=100, help="single: objects")
    ap.add_argument("--seed", type=int, default=7, help="single: orientations and frictions")
    ap.add_argument("--heaps", type=int, default=None, help="default 30 (first) / 20 (seeds)")
    ap.add_argument("--policies", default='dexnet-2.1:{"eps": 0.9};force-closure')
    ap.add_argument("--execution", default="quasi_static", choices=["quasi_static", "dynamic"])
    ap.add_argument("--variants", default="noisy,clean,rescaled")
    ap.add_argument("--policy", default="dexnet-2.1", help="seeds: a GQ-CNN policy (dexnet-2.0, dexnet-2.1, gqcnn)")
    ap.add_argument("--params", default='{"eps": 0.9}', help="seeds: the policy's params")
    ap.add_argument(
        "--mu-blind",
        type=int,
        default=0,
        metavar="K",
        help="seeds: also rank the seeds by their acceptance averaged over K quantiles of the heap "
        "friction prior (an oracle that sees the heap but not its friction)",
    )
    add_json_argument(ap)
    args = ap.parse_args()
    args.heaps = args.heaps or (30 if args.what == "first" else 20)
    with Figures(__spec__, args) as fig:
        {"first": bench_first, "single": bench_single, "seeds": bench_seeds}[args.what](args, fig)


if __name__ == "__main__":
    main()
