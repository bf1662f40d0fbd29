"""What the GQ-CNN's faster variants cost in accuracy against fp32, and where int8's time goes.

    python -m bench.perf.bench_int8 --card models/dexnet-2.1-eps0.9.json [--dataset DIR] [--plans 40]
        [--variants bf16,bf16+compile,int8,int8+compile] [--objects random_urdfs] [--stages]

Per variant, against fp32 on the same inputs:

* with ``--dataset``: the validation rows ``benchbin quantize`` measures on (the same split, rows and
  noise): AP of each against the labels, AP difference, max and mean |delta p|;
* on plans: ``--plans`` heaps of 5 (pybullet, 640 x 480, observed with the sensor's noise, their
  segmasks), each planned by the shipped CEM policy in fp32 and in the variant after the same seed.
  A plan agrees when its grasp centre is within 2 px and its axis within 5 degrees (mod 180) of
  fp32's; printed: the share that agree, the median and largest centre distance and angle, the
  largest |delta q| of the planned grasp, and the regret: the fp32 network's q of fp32's grasp less
  its q of the variant's (0: a grasp as good by the reference network). The bounds (issue 38): AP
  within 0.005, 95 % of plans. The first row, ``fp32@seed``, is fp32 again after other seeds: the
  cross-entropy method's own spread, which any change of a probability can bring out.

``--stages`` times each step of the int8 forward pass on 256 crops (eager), the fp32 layers kept
(conv1_1, the LRNs, the pool, the head) included. Set ``ONEDNN_MAX_CPU_ISA=AVX2`` and
``ATEN_CPU_CAPABILITY=avx2`` to run oneDNN's and torch's AVX2 kernels on a newer CPU (bf16 then
runs through emulation: leave it out of ``--variants``).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument


def fp32_q(scorer, obs, plan) -> float:
    """The fp32 network's q of ``plan``'s grasp on the observation (its crop as the policy makes it)."""
    import benchbin_policies.gqcnn.policy as gq
    from benchbin.vision.depth import check_depth, fill_holes

    depth = fill_holes(check_depth(obs.depth, obs.intrinsics))
    g = plan.grasp
    crops = gq.grasp_crops(depth, np.array([g.center_px], dtype=float), np.array([g.angle_rad]))
    return float(scorer.predict(crops, np.array([g.depth_m], dtype=np.float32))[0])


def agreement(ref: list, other: list, obs_list: list, scorer) -> dict:
    """Share of plans within 2 px and 5 degrees of the reference's, the distances, and the regret:
    the fp32 network's q of the reference's grasp less its q of the other's (0: as good)."""
    dist, ang, dq, regret, agree, both = [], [], [], [], 0, 0
    for a, b, obs in zip(ref, other, obs_list):
        if a is None or b is None:
            agree += a is None and b is None
            continue
        both += 1
        regret.append(fp32_q(scorer, obs, a) - fp32_q(scorer, obs, b))
        d = math.dist(a.grasp.center_px, b.grasp.center_px)
        t = abs(a.grasp.angle_rad - b.grasp.angle_rad) % math.pi
        t = math.degrees(min(t, math.pi - t))
        dist.append(d), ang.append(t), dq.append(abs(a.q - b.q))
        agree += d <= 2.0 and t <= 5.0
    return {
        "plans": len(ref),
        "agree": agree,
        "share": agree / len(ref) if ref else float("nan"),
        "centre_px_median": float(np.median(dist)) if dist else None,
        "centre_px_max": float(np.max(dist)) if dist else None,
        "angle_deg_median": float(np.median(ang)) if ang else None,
        "angle_deg_max": float(np.max(ang)) if ang else None,
        "q_abs_delta_max": float(np.max(dq)) if dq else None,
        "fp32_regret_median": float(np.median(regret)) if regret else None,
        "fp32_regret_p95": float(np.percentile(regret, 95)) if regret else None,
        "planned_by_both": both,
    }


def plans(card: Path, variant: str, obs_list: list) -> list:
    """Each observation's plan by ``variant`` (``fp32@seed`` : fp32 after another seed)."""
    from bench.perf.bench_cem import gqcnn_policy

    variant, _, other_seed = variant.partition("@")
    ns = argparse.Namespace(seed_samples=250, symmetries=1)
    pol = gqcnn_policy(card, variant, ns)
    out = []
    for i, obs in enumerate(obs_list):
        pol.reset(100 + i + (10_000 if other_seed else 0))
        out.append(pol.plan(obs))
    return out


def validation_cost(card: Path, dataset: str, variants: list[str], fig) -> None:
    from benchbin.kinds.quantize import dataset_rows
    from benchbin.learn.card import load_model
    from benchbin.learn.infer import Scorer
    from benchbin.learn.int8_calibration import read_calibration
    from benchbin.report.average_precision import average_precision

    _, (vx, vz, vy), source = dataset_rows(dataset, 2000, 20000, 0)
    m = load_model(card)
    p32 = Scorer(m, dtype="fp32", channels_last=True, micro_batch=256).predict(vx, vz).astype(np.float64)
    ap32 = average_precision(p32, vy)
    print(f"validation: {len(vx)} rows of {dataset} (noise added: {source['depth_noise']}); AP fp32 {ap32:.4f}")
    for v in variants:
        dtype, _, comp = v.partition("+")
        kw = {"int8_maxima": read_calibration(card).maxima} if dtype == "int8" else {}
        s = Scorer(m, dtype=dtype, channels_last=True, micro_batch=64 if comp else 256, compile=bool(comp), **kw)
        p = s.predict(vx, vz).astype(np.float64)
        ap, d = average_precision(p, vy), np.abs(p - p32)
        print(f"  {v}: AP {ap:.4f} ({ap - ap32:+.4f}), max |delta p| {d.max():.4f}, mean {d.mean():.5f}")
        fig.append(
            "validation",
            {"variant": v, "rows": len(vx), "ap_fp32": ap32, "ap": ap, "ap_delta": ap - ap32,
             "max_abs_prob_delta": d.max(), "mean_abs_prob_delta": d.mean()},
        )  # fmt: skip


def stage_times(card: Path, fig, n: int = 256, repeats: int = 6) -> None:
    import torch
    from torch.nn import functional as F

    from benchbin.learn.card import load_model
    from benchbin.learn.gqcnn import GQCNN
    from benchbin.learn.int8 import Int8GQCNN
    from benchbin.learn.int8_calibration import read_calibration

    q = Int8GQCNN(load_model(card), read_calibration(card).maxima).eval()
    f, cl = q.float_model, torch.channels_last
    rng = np.random.default_rng(0)
    x = torch.from_numpy((0.7 - 0.03 * rng.random((n, 1, 32, 32))).astype(np.float32))
    z = torch.full((n,), 0.68)
    xn = ((x - f.im_mean) / f.im_std).contiguous(memory_format=cl)
    zn = (z.reshape(-1, 1) - f.pose_mean) / f.pose_std
    steps = {
        "conv1_1 (fp32)": lambda _: F.relu(f.conv1_1(xn)),
        "quantize conv1_1": lambda h: q._quantize(h, "conv1_1").contiguous(memory_format=cl),
        "conv1_2 (int8)": lambda h: q.conv1_2(h),
        "lrn1 (fp32)": lambda h: f.lrn1(h),
        "pool (fp32)": lambda h: F.max_pool2d(h, 2, 2),
        "quantize pool1": lambda h: q._quantize(h, "pool1").contiguous(memory_format=cl),
        "conv2_1 (int8)": lambda h: q.conv2_1(h),
        "quantize conv2_1": lambda h: q._quantize(h, "conv2_1").contiguous(memory_format=cl),
        "conv2_2 (int8)": lambda h: q.conv2_2(h),
        "lrn2 (fp32)": lambda h: f.lrn2(h),
        "flatten + quantize lrn2": lambda h: q._quantize(GQCNN.flatten_conv(h), "lrn2").contiguous(),
        "fc3 (int8)": lambda h: q.fc3(h),
        "pc1 + fc4 + fc5 (fp32)": lambda a: f.fc5(f.fc4(a, F.relu(f.pc1(zn)))),
    }  # fmt: skip
    total = dict.fromkeys(steps, 0.0)
    with torch.inference_mode():
        for r in range(repeats + 2):
            h = None
            for name, step in steps.items():
                t = time.perf_counter()
                h = step(h)
                if r >= 2:
                    total[name] += time.perf_counter() - t
    print(f"int8 forward, eager, {n} crops, median of {repeats}: ms per step")
    for name, t in total.items():
        print(f"  {name}: {1000 * t / repeats:.1f}")
        fig.append("stages", {"step": name, "ms_per_256": 1000 * t / repeats})
    print(f"  total: {1000 * sum(total.values()) / repeats:.1f}")


def weights_size(card: Path, fig) -> None:
    """MB of parameters and buffers: the fp32 network against its int8 form (int8 layers plus the fp32 rest)."""
    from benchbin.learn.card import load_model
    from benchbin.learn.int8 import Int8GQCNN
    from benchbin.learn.int8_calibration import read_calibration

    def size(module) -> float:
        return sum(t.numel() * t.element_size() for t in [*module.parameters(), *module.buffers()]) / 1e6

    model = load_model(card)
    q = Int8GQCNN(model, read_calibration(card).maxima)
    print(f"weights: fp32 network {size(model):.1f} MB; int8 network {size(q):.1f} MB ({size(q.float_model):.1f} fp32)")
    fig["weights_mb"] = {"fp32": size(model), "int8": size(q), "int8_fp32_part": size(q.float_model)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--card", required=True, help="a model card with its <stem>.int8.json calibration")
    ap.add_argument("--dataset", help="a GQ-CNN dataset: the validation rows' AP and |delta p|")
    ap.add_argument("--plans", type=int, default=40)
    ap.add_argument("--objects", default="random_urdfs")
    ap.add_argument("--variants", default="bf16,bf16+compile,int8,int8+compile")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--stages", action="store_true", help="time the int8 forward pass step by step")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        import torch

        torch.set_num_threads(args.threads)
        card = Path(args.card).resolve()
        variants = [v for v in args.variants.split(",") if v]
        weights_size(card, fig)
        if args.stages:
            stage_times(card, fig)
        if args.dataset:
            validation_cost(card, args.dataset, variants, fig)
        if args.plans:
            from bench.perf.bench_cem import observations

            obs = observations(argparse.Namespace(objects=args.objects, heap=5, plans=args.plans, no_segmask=False))
            from benchbin.learn.card import load_model
            from benchbin.learn.infer import Scorer

            scorer = Scorer(load_model(card), dtype="fp32")
            ref = plans(card, "fp32", obs)
            print(f"plans: {args.plans} heaps of 5 ({args.objects}), fp32 planned {sum(p is not None for p in ref)}")
            for v in ["fp32@seed", *variants]:  # fp32 after other seeds: the CEM's own spread
                a = agreement(ref, plans(card, v, obs), obs, scorer)
                print(
                    f"  {v}: {a['agree']} of {a['plans']} plans within 2 px and 5 deg of fp32's ({a['share']:.1%}); "
                    f"centre median {a['centre_px_median']:.2f} px, max {a['centre_px_max']:.1f}; angle median "
                    f"{a['angle_deg_median']:.2f} deg, max {a['angle_deg_max']:.1f}; "
                    f"max |delta q| {a['q_abs_delta_max']:.4f}; fp32's q of fp32's grasp less of this one's: "
                    f"median {a['fp32_regret_median']:+.4f}, p95 {a['fp32_regret_p95']:+.4f}"
                )
                fig.append("plans", {"variant": v, **a})


if __name__ == "__main__":
    main()
