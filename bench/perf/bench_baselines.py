"""Speed of Table 1's baselines on GQ-CNN fc4 features (2 torch threads, 1 BLAS thread by default).

    .venv/bin/python bench/bench_baselines.py                     # n = 10k and 50k training features
    .venv/bin/python bench/bench_baselines.py --sizes 10000 --kinds rf

Figures: fc4 feature extraction crops/s (fp32 and, where the CPU has it, bf16); for each training
size n and each baseline (svm, svm with the linear kernel, rf), the fit time (PCA + classifier,
features given), predict throughput on held-out features (rows/s), and end-to-end predict crops/s
(features included). Held-out accuracy and AP are printed as a sanity check only (synthetic crops
from ``bench_gqcnn.synthetic`` scored by a randomly initialised GQ-CNN: they say nothing about the
paper's numbers).

The training features (n_max + held-out rows) are extracted once and cached under
``$BENCHBIN_CACHE/bench_baselines`` (default ``~/.cache/benchbin``): 52k crops take a few minutes
on 2 cores. On a shared machine every figure drops with the load average (printed); rerun and keep
the better figures. ``--blas-threads 2`` shows why the default is 1: OpenBLAS threads spin when the
cores are busy, and a PCA that takes milliseconds can take seconds.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from bench.figures import Figures, add_json_argument
from bench.perf.bench_gqcnn import synthetic
from benchbin.learn.baseline_fit import fit_baseline_on_features
from benchbin.learn.baseline_predict import Baseline, baseline_config
from benchbin.learn.features import FeatureExtractor
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.infer import Scorer


def cache_dir() -> Path:
    root = Path(os.environ.get("BENCHBIN_CACHE", Path.home() / ".cache" / "benchbin"))
    path = root / "bench_baselines"
    path.mkdir(parents=True, exist_ok=True)
    return path


def median_rate(fn, rows: int, min_time_s: float = 1.0) -> float:
    fn()  # warm-up
    times = []
    start = time.perf_counter()
    while time.perf_counter() - start < min_time_s or len(times) < 3:
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return rows / statistics.median(times)


def features_for(extractor: FeatureExtractor, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    key = hashlib.sha256(f"{n}-{seed}-{extractor.dtype}-{extractor.identity.parameters_sha256}".encode()).hexdigest()
    path = cache_dir() / f"features-{key[:16]}.npz"
    if path.exists():
        with np.load(path) as f:
            print(f"features: {n} rows from the cache {path}")
            return f["features"], f["label"]
    data = synthetic(n, seed=seed)
    t = time.perf_counter()
    feats = extractor.of(data)
    dt = time.perf_counter() - t
    print(f"features: {n} rows extracted in {dt:.0f} s ({n / dt:.0f} crops/s, {extractor.dtype}); cached in {path}")
    np.savez(path, features=feats, label=data.label)
    return feats, data.label


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 50_000], help="training feature counts")
    ap.add_argument(
        "--kinds",
        nargs="+",
        default=["svm", "svm-linear", "rf"],
        choices=["svm", "svm-linear", "rf"],
        help="svm-linear: the svm baseline with svm_kernel='linear'",
    )
    ap.add_argument("--holdout", type=int, default=2048, help="held-out rows for predict figures")
    ap.add_argument("--threads", type=int, default=2, help="torch threads")
    ap.add_argument("--blas-threads", type=int, default=1)
    ap.add_argument("--n-jobs", type=int, default=1, help="scikit-learn n_jobs of the classifiers")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    torch.set_num_threads(args.threads)
    bf16 = bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, BLAS threads {args.blas_threads}, "
        f"n_jobs {args.n_jobs}, bf16 native: {bf16}, {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.1f}"
    )
    model = GQCNN(torch.Generator().manual_seed(0))
    model.set_normalization(0.69, 0.015, 0.68, 0.011)
    with threadpool_limits(args.blas_threads, user_api="blas"):
        run(args, model, bf16, fig)
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f}")


def run(args, model: GQCNN, bf16: bool, fig) -> None:
    dtypes = ["fp32", "bf16"] if bf16 else ["fp32"]
    extractors = {dt: FeatureExtractor(model, dtype=dt) for dt in dtypes}
    probe = synthetic(args.holdout, seed=7)
    print("\n== fc4 features, crops/s (FeatureExtractor, micro-batch 256) ==")
    for dt, ex in extractors.items():
        rate = median_rate(lambda: ex(probe.crops[:1024], probe.depth_m[:1024]), 1024)
        print(f"  {dt:5s} {rate:8.0f}")
        fig[f"fc4 features crops/s {dt}"] = rate
    scorer = Scorer(model, dtype=dtypes[-1], channels_last=True, micro_batch=256)
    rate = median_rate(lambda: scorer.predict(probe.crops[:1024], probe.depth_m[:1024]), 1024)
    print(f"  (GQ-CNN itself, Scorer.predict {dtypes[-1]}: {rate:.0f} crops/s)")
    fig[f"gqcnn crops/s {dtypes[-1]}"] = rate

    fit_ex = extractors[dtypes[-1]]  # the fastest extractor builds the training features
    n_max = max(args.sizes)
    feats, labels = features_for(fit_ex, n_max + args.holdout, seed=0)
    f_hold, y_hold = feats[n_max:], labels[n_max:] == 1
    print("\n== baselines: fit (features given), predict rows/s on features, crops/s with features ==")
    print(
        f"{'kind':10s} {'n':>7s} {'fit s':>7s} {'feat rows/s':>12s} "
        + " ".join(f"{'crops/s ' + dt:>13s}" for dt in dtypes)
        + f" {'acc':>6s} {'AP':>6s}"
    )
    from sklearn.metrics import average_precision_score

    for kind in args.kinds:
        for n in sorted(args.sizes):
            linear = kind == "svm-linear"
            cfg = baseline_config(kind="svm", svm_kernel="linear") if linear else baseline_config(kind=kind)
            t = time.perf_counter()
            b = fit_baseline_on_features(
                cfg, feats[:n], labels[:n], fit_ex, name=f"synthetic[:{n}]", n_jobs=args.n_jobs
            )
            fit_s = time.perf_counter() - t
            q = b.predict_features(f_hold)
            rows = median_rate(lambda: b.predict_features(f_hold[:1024]), 1024)
            e2e = []
            for dt, ex in extractors.items():
                with_ex = Baseline(b.config, b.pca, b.classifier, ex, b.fit_info)
                e2e.append(
                    median_rate(lambda: with_ex.predict(probe.crops[:512], probe.depth_m[:512]), 512, min_time_s=0.5)
                )
            acc = float(np.mean((q >= 0.5) == y_hold))
            apv = float(average_precision_score(y_hold, q))
            print(
                f"{kind:10s} {n:7d} {fit_s:7.1f} {rows:12.0f} "
                + " ".join(f"{r:13.0f}" for r in e2e)
                + f" {acc:6.3f} {apv:6.3f}",
                flush=True,
            )
            fig.append(
                "baselines",
                {
                    "kind": kind,
                    "n": n,
                    "fit_s": fit_s,
                    "feature_rows_s": rows,
                    "crops_s": dict(zip(dtypes, e2e)),
                    "accuracy": acc,
                    "ap": apv,
                },
            )


if __name__ == "__main__":
    main()
