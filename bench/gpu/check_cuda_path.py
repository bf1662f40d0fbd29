"""The CUDA path, checked on a machine with a GPU (the device tool's lent one; never in CI).

    python -m bench.gpu.check_cuda_path [--n 4096] [--epochs 2]

1. Training: the same synthetic separable crops trained for ``--epochs`` on the CPU and on CUDA
   (fp32, then bf16 autocast), from the same initial weights: both must learn (validation accuracy
   >= 0.9), and their final validation losses are printed side by side (CUDA kernels are not the
   CPU's, so the weights are close, not equal).
2. Inference: the CPU-trained model scored on the CPU and on CUDA: max |delta p| in fp32 and bf16,
   and the time per 1,000 crops on each.
3. A frozen-conv fine-tune on CUDA with ``feature_copies: symmetries`` (the caches stay in host
   memory) runs to its end.

Prints one JSON object; exit 1 when a check fails, 2 when torch sees no GPU.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchbin.learn.synthetic_crops import bump_data as _bump_data
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.infer import Scorer
from benchbin.learn.train import config_from_dict, fine_tune_config, train


def bump_data(n, seed, name="synthetic", noisy=False):
    """Separable crops with an off-centre bump, so that the flips change the crop."""
    return _bump_data(n, seed, name, centre=(12.0, 18.0), noisy=noisy)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=4096)
    ap.add_argument("--epochs", type=int, default=2)
    args = ap.parse_args(argv)
    if not torch.cuda.is_available():
        print(json.dumps({"error": "torch sees no CUDA device"}))
        return 2
    tr, va = bump_data(args.n, 0), bump_data(args.n // 4, 1)
    out: dict = {"gpu": torch.cuda.get_device_name(0), "torch": torch.__version__}
    ok = True
    models = {}
    with tempfile.TemporaryDirectory() as tmp:
        for device, bf16 in (("cpu", False), ("cuda", False), ("cuda", True)):
            model = GQCNN(torch.Generator().manual_seed(0))
            config = config_from_dict(
                {"epochs": args.epochs, "batch_size": 64, "device": device, "bf16": bf16, "checkpoint_every_s": 1e9}
            )
            t0 = time.perf_counter()
            result = train(model, tr, va, config, Path(tmp) / f"{device}-{bf16}")
            key = f"train_{device}{'_bf16' if bf16 else ''}"
            out[key] = {
                "s": time.perf_counter() - t0,
                "val_accuracy": result.chosen.val_accuracy,
                "val_loss": result.chosen.val_loss,
            }
            ok &= result.chosen.val_accuracy >= 0.9
            models[key] = model
        ref = models["train_cpu"]
        for dtype in ("fp32", "bf16"):
            p = {}
            for device in ("cpu", "cuda"):
                if device == "cpu" and dtype == "bf16":
                    try:
                        scorer = Scorer(ref, dtype=dtype, device=device)
                    except Exception as exc:  # a CPU without native bf16: report, do not fail
                        out[f"infer_cpu_{dtype}"] = f"refused: {exc}"
                        continue
                else:
                    scorer = Scorer(ref, dtype=dtype, device=device, micro_batch=256)
                scorer.predict(va.crops[:256], va.depth_m[:256])  # warm
                t0 = time.perf_counter()
                p[device] = scorer.predict(va.crops, va.depth_m)
                out[f"infer_{device}_{dtype}_ms_per_1000"] = 1000 * (time.perf_counter() - t0) / len(va) * 1000
            if "cpu" in p:
                out[f"max_dp_{dtype}"] = float(np.max(np.abs(p["cpu"] - p["cuda"])))
        base = GQCNN()
        base.load_state_dict(ref.state_dict())
        ft = fine_tune_config(epochs=1, batch_size=64, device="cuda", checkpoint_every_s=1e9)
        result = train(base, tr, va, ft, Path(tmp) / "finetune")
        out["finetune_cuda_val_accuracy"] = result.chosen.val_accuracy
        ok &= result.chosen.val_accuracy >= 0.9
    out["ok"] = bool(ok)
    print(json.dumps(out, indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
