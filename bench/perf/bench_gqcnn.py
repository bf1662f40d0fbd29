"""GQ-CNN speed on this CPU (2 threads): inference crops/s, training crops/s, and bf16's accuracy cost.

    .venv/bin/python bench/bench_gqcnn.py              # everything (compiles: a few minutes)
    .venv/bin/python bench/bench_gqcnn.py --no-compile # skip torch.compile
    .venv/bin/python bench/bench_gqcnn.py --card models/gq.json   # bf16 cost on a trained model
    .venv/bin/python bench/bench_gqcnn.py --threads 1  # one thread: CPU-time figures without waiting
    .venv/bin/python bench/bench_gqcnn.py --skip inference bf16 training --layers   # fp32 time per layer

Targets (issue): inference >= 2,500 crops/s at batch 512; full training >= 500 crops/s; frozen-conv
fine-tuning >= 2,000 crops/s. Inputs are synthetic depth crops (a table at ~0.7 m with objects);
speed does not depend on the values. After warm-up, calls (or training steps) are timed one by
one; each cell shows ``best / median [cpu]``: the best and the median wall-clock rate, and in
brackets the rate the process's own CPU time implies (crops x threads / CPU seconds: the speed if
each thread had its core to itself and no waiting). On a CPU shared with other work the wall
figures fall with the load (OpenMP threads wait for each other when one is descheduled); the CPU
figure much less. The load average is printed at the start and the end.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import tempfile
import time

import numpy as np
import torch

from bench.figures import Figures, add_json_argument
from benchbin.learn.data import ArrayData
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.infer import Scorer, bf16_prob_delta
from benchbin.learn.train import config_from_dict, train


def synthetic(n: int, seed: int = 0) -> ArrayData:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:32, :32]
    table = 0.7 + rng.normal(0, 0.01, n)
    cy, cx = rng.uniform(8, 24, (2, n))
    r = rng.uniform(3, 10, n)
    h = rng.uniform(0.0, 0.05, n)
    d2 = (yy[None] - cy[:, None, None]) ** 2 + (xx[None] - cx[:, None, None]) ** 2
    blob = np.exp(-d2 / (2 * r[:, None, None] ** 2))
    crops = (table[:, None, None] - h[:, None, None] * blob + rng.normal(0, 0.001, (n, 32, 32))).astype(np.float32)
    label = (h > 0.025).astype(np.uint8)
    return ArrayData(crops, (table - rng.uniform(0.005, 0.04, n)).astype(np.float32), label, name="synthetic")


def rates(scorer: Scorer, data: ArrayData, batch: int, min_time_s: float = 1.5) -> tuple[float, float, float]:
    """(best, median, CPU-time) crops/s of ``scorer.predict`` on ``batch`` crops."""
    x, z = data.crops[:batch], data.depth_m[:batch]
    for _ in range(2):
        scorer.predict(x, z)
    times, cpu = [], []
    start = time.perf_counter()
    while time.perf_counter() - start < min_time_s or len(times) < 5:
        t, c = time.perf_counter(), time.process_time()
        scorer.predict(x, z)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return batch / min(times), batch / statistics.median(times), batch * torch.get_num_threads() / statistics.mean(cpu)


def cell(best: float, median: float, cpu: float) -> str:
    return f"{f'{best:,.0f} / {median:,.0f} [{cpu:,.0f}]':>26s}"


def bench_inference(model: GQCNN, data: ArrayData, compile_: bool, fig) -> None:
    print("\n== inference, crops/s (Scorer.predict, numpy in -> numpy out) ==")
    variants = [
        ("fp32", dict(dtype="fp32"), 64),
        ("fp32, one pass per batch", dict(dtype="fp32"), None),
        ("fp32 + channels_last", dict(dtype="fp32", channels_last=True), 64),
        ("bf16 (cast once)", dict(dtype="bf16"), 64),
        ("bf16 + channels_last", dict(dtype="bf16", channels_last=True), 64),
        ("bf16 + channels_last, one pass per batch", dict(dtype="bf16", channels_last=True), None),
    ]
    if compile_:
        variants += [
            ("bf16 + channels_last + compile", dict(dtype="bf16", channels_last=True, compile=True), 64),
            ("fp32 + channels_last + compile", dict(dtype="fp32", channels_last=True, compile=True), 64),
        ]
    batches = (1, 64, 512)
    print(f"{'variant':42s}" + "".join(f"{'batch ' + str(b):>26s}" for b in batches) + "   (micro-batch)")
    for label, kw, micro in variants:
        cells, firsts = [], []
        for b in batches:
            scorer = Scorer(model, micro_batch=micro or b, **kw)
            t = time.perf_counter()
            scorer.predict(data.crops[:b], data.depth_m[:b])  # the first call compiles, when compiling
            firsts.append(time.perf_counter() - t)
            best, median, cpu = rates(scorer, data, b)
            cells.append(cell(best, median, cpu))
            fig.append(
                "inference",
                {"variant": label, "micro_batch": micro, "batch": b, "best": best, "median": median, "cpu": cpu},
            )
        note = f"   ({micro or 'batch'})"
        if kw.get("compile"):
            note += "  first call " + ", ".join(f"{f:.1f} s" for f in firsts)
        print(f"{label:42s}{''.join(cells)}{note}", flush=True)


def bench_layers(model: GQCNN, data: ArrayData, batch: int = 64) -> None:
    """fp32 eager, channels-last: median time of each layer of the image stream on one batch, and of the
    whole forward pass, with each convolution's multiply-accumulate rate (how near the CPU's peak it runs)."""
    import torch.nn.functional as F

    print(f"\n== fp32 time per layer, channels-last, batch {batch} (median of 20) ==")
    m = copy.deepcopy(model).eval().requires_grad_(False).to(memory_format=torch.channels_last)
    x = torch.from_numpy(data.crops[:batch]).unsqueeze(1).contiguous(memory_format=torch.channels_last)
    z = torch.from_numpy(data.depth_m[:batch])

    def median_ms(fn, *a):
        for _ in range(3):
            fn(*a)
        ts = []
        for _ in range(20):
            t = time.perf_counter()
            fn(*a)
            ts.append(time.perf_counter() - t)
        return 1000 * statistics.median(ts)

    with torch.inference_mode():
        a = F.relu(m.conv1_1((x - m.im_mean) / m.im_std))
        b = F.relu(m.conv1_2(a))
        c = F.max_pool2d(m.lrn1(b), 2, 2)
        d = F.relu(m.conv2_1(c))
        e = F.relu(m.conv2_2(d))
        flat = m.flatten_conv(m.lrn2(e))
        layers = [
            ("conv1_1", m.conv1_1, x, 7 * 7 * 1 * 64 * 32 * 32),
            ("conv1_2", m.conv1_2, a, 5 * 5 * 64 * 64 * 32 * 32),
            ("lrn1", m.lrn1, b, None),
            ("conv2_1", m.conv2_1, c, 3 * 3 * 64 * 64 * 16 * 16),
            ("conv2_2", m.conv2_2, d, 3 * 3 * 64 * 64 * 16 * 16),
            ("lrn2", m.lrn2, e, None),
            ("fc3", m.fc3, flat, 16384 * 1024),
        ]
        for name, layer, inp, macs in layers:
            ms = median_ms(layer, inp)
            rate = "" if macs is None else f"   {macs * batch / ms / 1e6:6.1f} GMAC/s"
            print(f"{name:10s}{ms:8.1f} ms{rate}")
        ms = median_ms(m, x, z)
        print(f"{'forward':10s}{ms:8.1f} ms   ({batch / ms * 1000:,.0f} crops/s)")


def bench_bf16_cost(model: GQCNN, data: ArrayData, which: str, fig) -> None:
    print(f"\n== bf16 accuracy cost ({which}) ==")
    d = bf16_prob_delta(model, data.crops, data.depth_m)
    p = Scorer(model).predict(data.crops, data.depth_m)
    print(
        f"max |P_bf16 - P_fp32| over {len(data)} crops: {d:.2e} (fp32 probabilities span "
        f"[{p.min():.3f}, {p.max():.3f}], mean {p.mean():.3f})"
    )
    fig["bf16 cost"] = {"model": which, "crops": len(data), "max_abs_prob_delta": d}


def bench_training(data: ArrayData, val: ArrayData, compile_: bool, fig) -> None:
    print("\n== training, crops/s (train(): augmentation + forward + backward + SGD step) ==")
    frozen = dict(frozen_conv=True, bf16=True, channels_last=True)
    runs = [
        ("full fp32", dict(), 64, 14),
        ("full bf16 autocast + channels_last", dict(bf16=True, channels_last=True), 64, 14),
        ("full bf16 autocast", dict(bf16=True), 64, 14),
        *(
            [
                (
                    "full bf16 autocast + channels_last + compile",
                    dict(bf16=True, channels_last=True, compile=True),
                    64,
                    14,
                )
            ]
            if compile_
            else []
        ),
        # channels_last only speeds up computing the feature cache here
        ("frozen conv, cached bf16 features, fp32 head", dict(frozen, bf16=False), 64, 40),
        ("frozen conv, cached bf16 features, bf16 head", frozen, 64, 40),
        ("frozen conv, cached bf16 features, bf16 head", frozen, 128, 30),
        ("frozen conv, cached bf16 features, bf16 head", frozen, 256, 20),
    ]
    for label, kw, batch, steps in runs:
        n = batch * steps
        sub = ArrayData(data.crops[:n], data.depth_m[:n], data.label[:n], name="synthetic")
        config = config_from_dict(
            {"epochs": 1, "batch_size": batch, "checkpoint_every_s": 1e9, "decay_epochs": 1.0, **kw}
        )
        stamps, cpu_stamps, cache_times = [], [], []
        t0 = [time.perf_counter()]

        def log(event):
            now = time.perf_counter()
            if event["event"] == "step":
                stamps.append(now)
                cpu_stamps.append(time.process_time())
            elif event["event"] == "features_cached":
                cache_times.append((event["samples"] * event["copies"], now - t0[0]))
                t0[0] = now

        model = GQCNN(torch.Generator().manual_seed(0))
        model.set_normalization(0.69, 0.015, 0.68, 0.011)
        with tempfile.TemporaryDirectory() as folder:
            t0[0] = time.perf_counter()
            train(model, sub, val, config, folder, log=log)
        steps_s = np.diff(stamps)[3:]  # after 3 warm-up steps
        cpu_rate = batch * len(steps_s) * torch.get_num_threads() / (cpu_stamps[-1] - cpu_stamps[3])
        extra = ""
        if cache_times:
            samples, secs = cache_times[0]
            extra = f"   (caching the conv features: {samples / secs:,.0f} crops/s)"
        rate = cell(batch / steps_s.min(), batch / np.median(steps_s), cpu_rate)
        print(f"{label:48s} batch {batch:4d}: {rate} crops/s{extra}", flush=True)
        fig.append(
            "training",
            {
                "variant": label,
                "batch": batch,
                "best": batch / steps_s.min(),
                "median": batch / np.median(steps_s),
                "cpu": cpu_rate,
                "feature_cache_crops_s": cache_times[0][0] / cache_times[0][1] if cache_times else None,
            },
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--no-compile", action="store_true", help="skip the torch.compile variants")
    ap.add_argument("--card", help="a model card: measure the bf16 accuracy cost on that model")
    ap.add_argument("--skip", nargs="*", default=[], choices=["inference", "bf16", "training"])
    ap.add_argument(
        "--threads",
        type=int,
        default=2,
        choices=[1, 2],
        help="torch threads (2, the project's budget; 1 gives CPU-time figures free of OpenMP waiting)",
    )
    ap.add_argument("--layers", action="store_true", help="also time each fp32 layer (profile of a forward pass)")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    torch.set_num_threads(args.threads)
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, "
        f"bf16 native: {torch.ops.mkldnn._is_mkldnn_bf16_supported()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f} (other work on the CPUs slows every figure)"
    )
    data = synthetic(8192)
    model = GQCNN(torch.Generator().manual_seed(0))
    model.set_normalization(0.69, 0.015, 0.68, 0.011)
    if "inference" not in args.skip:
        bench_inference(model, data, not args.no_compile, fig)
    if "bf16" not in args.skip:
        if args.card:
            from benchbin.learn.card import load_model

            model = load_model(args.card)
        which = f"model {args.card}" if args.card else "random initialisation; --card for a trained model"
        bench_bf16_cost(model, ArrayData(data.crops[:2048], data.depth_m[:2048], data.label[:2048]), which, fig)
    if "training" not in args.skip:
        bench_training(data, synthetic(64, seed=1), not args.no_compile, fig)
    if args.layers:
        if args.card:
            from benchbin.learn.card import load_model

            model = load_model(args.card)
        bench_layers(model, data)
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
