"""Plan time of the GQ-CNN cross-entropy-method policy on 640 x 480 images.

    python -m bench.perf.bench_cem [--plans 15] [--heap 5] [--objects primitives] [--threads 2]
                              [--seed-samples 250] [--dtypes fp32,bf16,bf16+compile] [--scorer-grid] [--card C.json]
                              [--symmetries 1] [--baseline models/svm.json,models/rf.json]

A randomly initialised GQ-CNN is saved with ``save_model`` (the weights' values do not change the
work done: the same numbers of candidates, crops and network passes), heaps of ``--heap`` objects
are dropped by the pybullet backend and observed with the camera noise model (640 x 480, with the
heap's segmask; ``--no-segmask`` plans on the table fit instead), and the policy plans once per heap
after two warm-up plans. Printed per dtype: plan time median and p95, and where it goes: network
(``Scorer.predict``), crops (``grasp_crops``), mixture fits, and the rest (hole filling, region,
antipodal sampler, sampling), and the process's CPU time per plan (on a machine shared with other
work, wall time is inflated; CPU time over the thread count bounds what an idle machine gives).
``--scorer-grid`` also times ``Scorer.predict`` alone for the
policy's batch sizes (250 and 50) over micro-batch sizes and memory formats. Last, bf16's cost:
the largest change of a probability against fp32 over one image's candidates (``--card`` for a
trained model; a random one says little). ``--baseline`` times the ``svm`` / ``rf`` policies with
those baseline cards instead (network = the baseline's predict: fc4 features, PCA, classifier).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument


def timed(fn, sink: list):
    def wrapper(*a, **k):
        t0 = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            sink.append(time.perf_counter() - t0)

    return wrapper


def observations(args) -> list:
    from benchbin.backends import make_backend
    from benchbin.objects import open_object_set
    from benchbin.protocol.schema import Protocol
    from benchbin.sim.heap import sample_heap

    p = Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "bench-cem",
            "objects": {"set": args.objects},
            "backend": {"name": "pybullet", "execution": "quasi_static"},
            "conditions": [{"name": "h", "heap": {"count": args.heap}, "trials": 1}],
            "policies": ["random"],
        }
    )
    objs = open_object_set(p.objects)
    names = objs.valid_names()
    be = make_backend(p)
    out = []
    for seed in range(args.plans):
        heap = sample_heap(p, p.conditions[0], names, 5000 + seed)
        obs = be.reset(heap, [objs.asset(x) for x in heap.objects])
        if args.no_segmask:
            obs.segmask = None
        out.append(obs)
    be.close()
    return out


def gqcnn_policy(card: Path, variant: str, args):
    import benchbin_policies.gqcnn.policy as gq

    dtype, _, comp = variant.partition("+")
    return gq.GQCNNPolicy(
        gq.GQCNNConfig.model_validate(
            {
                "model": str(card),
                "dtype": dtype,
                "seed_samples": args.seed_samples,
                "compile": comp == "compile",
                "symmetries": args.symmetries,
            }
        )
    )


def baseline_policy(card: str, args):
    """The svm or rf policy (whichever the baseline card is) with that card."""
    from benchbin.learn.baseline_card import read_baseline_card
    from benchbin_policies.gqcnn.policy import RFPolicy, SVMPolicy

    cls = SVMPolicy if read_baseline_card(card).kind == "svm" else RFPolicy
    return cls(
        cls.Config.model_validate(
            {"model": str(Path(card).resolve()), "seed_samples": args.seed_samples, "symmetries": args.symmetries}
        )
    )


def bench_policy(pol, variant: str, obs_list: list, args, fig) -> None:
    import benchbin_policies.gqcnn.policy as gq
    import benchbin.planning.cem as cem

    net, crops, gmm = [], [], []
    pol.scorer.predict = timed(pol.scorer.predict, net)
    orig_crops, orig_fit = gq.grasp_crops, cem.fit_mixture
    gq.grasp_crops, cem.fit_mixture = timed(orig_crops, crops), timed(orig_fit, gmm)
    try:
        for i in range(2):  # warm-up: oneDNN primitive caches, first-call allocations (and compilation)
            pol.reset(i)
            pol.plan(obs_list[i % len(obs_list)])
        net.clear(), crops.clear(), gmm.clear()
        total, cpu, parts, scored, failed = [], [], [], [], 0
        for i, obs in enumerate(obs_list):
            n0, c0, g0 = len(net), len(crops), len(gmm)
            pol.reset(100 + i)
            t0, cpu0 = time.perf_counter(), time.process_time()
            plan = pol.plan(obs)
            total.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - cpu0)
            parts.append((sum(net[n0:]), sum(crops[c0:]), sum(gmm[g0:])))
            if plan is None:
                failed += 1
            else:
                scored.append(plan.info["n_scored"])
    finally:
        gq.grasp_crops, cem.fit_mixture = orig_crops, orig_fit
    t = np.array(total)
    p = np.array(parts)
    ms = lambda x: f"{1000 * x:.0f}"
    print(
        f"{variant}: plan median {ms(np.median(t))} ms, p95 {ms(np.percentile(t, 95))} ms "
        f"({len(t)} plans, {failed} without a grasp, {int(np.median(scored)) if scored else 0} grasps scored each); "
        f"median split: network {ms(np.median(p[:, 0]))} ms, crops {ms(np.median(p[:, 1]))} ms, "
        f"mixture fits {ms(np.median(p[:, 2]))} ms, rest {ms(np.median(t - p.sum(axis=1)))} ms; "
        f"CPU time median {ms(np.median(cpu))} ms (both cores)"
    )
    fig.append(
        "variants",
        {
            "variant": variant,
            "plans": len(t),
            "without_grasp": failed,
            "plan_s_median": np.median(t),
            "plan_s_p95": np.percentile(t, 95),
            "network_s_median": np.median(p[:, 0]),
            "crops_s_median": np.median(p[:, 1]),
            "mixture_s_median": np.median(p[:, 2]),
            "rest_s_median": np.median(t - p.sum(axis=1)),
            "cpu_s_median": np.median(cpu),
            "plan_s": t,
        },
    )


def bf16_cost(card: Path, obs, fig) -> None:
    """max |p_bf16 - p_fp32| over the seed candidates of one observation."""
    import benchbin_policies.gqcnn.policy as gq
    from benchbin.grasping.image_antipodal import sample_antipodal
    from benchbin.planning.candidates import candidate_features, feature_grasps
    from benchbin.learn.card import load_model
    from benchbin.learn.infer import bf16_prob_delta
    from benchbin.vision.depth import check_depth, fill_holes
    from benchbin.vision.table import heap_mask

    cfg = gq.GQCNNConfig.model_validate({"model": str(card), "dtype": "fp32"})
    rng = np.random.default_rng(0)
    depth = fill_holes(check_depth(obs.depth, obs.intrinsics))
    mask = heap_mask(depth, obs.intrinsics, obs.segmask, rng)
    x = candidate_features(
        sample_antipodal(depth, mask, obs.intrinsics, 0.05, cfg, rng), depth, tuple(cfg.depth_offset_m), rng
    )
    center, angle, z = feature_grasps(x)
    d = bf16_prob_delta(
        load_model(card),
        gq.grasp_crops(depth, center, angle),
        z.astype(np.float32),
        channels_last=gq.CHANNELS_LAST,
        micro_batch=gq.MICRO_BATCH,
    )
    print(f"bf16 vs fp32 on {len(x)} candidates of one image: max |delta p| = {d:.2e}")
    fig["bf16 cost"] = {"candidates": len(x), "max_abs_prob_delta": d}


def bench_scorer_grid(model) -> None:
    from benchbin.learn.infer import Scorer

    rng = np.random.default_rng(0)
    for dtype in ("fp32", "bf16"):
        for channels_last in (False, True):
            for mb in (64, 128, 256):
                s = Scorer(model, dtype=dtype, channels_last=channels_last, micro_batch=mb)
                row = []
                for n in (250, 50):
                    x = (0.68 + rng.normal(0, 0.01, (n, 32, 32))).astype(np.float32)
                    z = np.full(n, 0.68, np.float32)
                    s.predict(x, z)
                    ts = []
                    for _ in range(5):
                        t0 = time.perf_counter()
                        s.predict(x, z)
                        ts.append(time.perf_counter() - t0)
                    row.append(f"{n}: {1000 * np.median(ts):.0f} ms")
                print(f"  Scorer {dtype} channels_last={channels_last!s:5} micro_batch={mb:3}: {', '.join(row)}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plans", type=int, default=15)
    ap.add_argument("--heap", type=int, default=5)
    ap.add_argument("--objects", default="primitives")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed-samples", type=int, default=250)
    ap.add_argument(
        "--dtypes",
        default="fp32,bf16,bf16+compile",
        help="variants: fp32, bf16, and either with +compile (torch.compile, the policy's compile param)",
    )
    ap.add_argument("--no-segmask", action="store_true")
    ap.add_argument("--scorer-grid", action="store_true")
    ap.add_argument("--card", help="a trained model card instead of a randomly initialised GQ-CNN")
    ap.add_argument("--symmetries", type=int, default=1, choices=[1, 2, 4], help="the policy's symmetries param")
    ap.add_argument("--baseline", help="comma-separated SVM/RF baseline cards: time the svm / rf policies instead")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    import torch

    from benchbin.learn.card import save_model
    from benchbin.learn.gqcnn import GQCNN

    torch.set_num_threads(args.threads)
    if args.card:
        from benchbin.learn.card import load_model

        card = Path(args.card).resolve()
        model = load_model(card)
    else:
        model = GQCNN(torch.Generator().manual_seed(0))
        model.set_normalization(0.68, 0.012, 0.68, 0.011)
        card = save_model(model, Path(tempfile.mkdtemp(prefix="bench_cem_")), "random-gqcnn")
    obs_list = observations(args)
    h, w = obs_list[0].depth.shape
    print(
        f"{'svm / rf' if args.baseline else 'GQ-CNN'} CEM policy, {w}x{h} images, heaps of {args.heap} {args.objects}, "
        f"{'table fit' if args.no_segmask else 'segmask'}, {args.seed_samples} seeds + 3 x 50, "
        f"torch threads {torch.get_num_threads()}"
    )
    if args.baseline:  # the svm / rf policies: "network" is the baseline's predict (fc4 features + PCA + classifier)
        for b in args.baseline.split(","):
            pol = baseline_policy(b, args)
            bench_policy(pol, f"{pol.name} ({b}, features {pol.inference_dtype})", obs_list, args, fig)
        return
    for variant in args.dtypes.split(","):
        bench_policy(gqcnn_policy(card, variant, args), variant, obs_list, args, fig)
    from benchbin.learn.auto_dtype import native_bf16

    if native_bf16():
        bf16_cost(card, obs_list[0], fig)
    else:
        print("bf16's accuracy cost: not measured, this CPU has no native bf16 (AVX512-BF16 / AMX)")
    if args.scorer_grid:
        bench_scorer_grid(model)


if __name__ == "__main__":
    main()
