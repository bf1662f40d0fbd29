"""Batched GQ-CNN inference without autograd: ``Scorer(model).predict(crops, depth_m)``.

What makes it fast on a CPU (figures in ``bench/perf/bench_gqcnn.py``):

* bf16: the model is cast **once** when the scorer is made (a private copy; the caller's model is
  untouched). ``torch.autocast`` would re-cast every weight on every call, which dominates at
  batch 1. The normalisation buffers stay fp32 (see ``gqcnn.py``), and the logits' softmax is fp32.
* channels-last tensors (oneDNN's preferred layout; fc3's (H, W, C) flatten is then a view).
* micro-batches of fixed shapes: a batch is cut into ``micro_batch`` rows; the remainder is padded
  (with copies of its first row) up to the next power of two (or ``micro_batch``), so only a few
  distinct shapes ever reach the model. That matters for ``torch.compile`` (one compilation per
  shape, seconds each) and keeps oneDNN's primitive cache warm.
* optional ``torch.compile`` with inductor's weight freezing (off by default; the first call
  compiles, and every micro-batch is then padded to ``micro_batch`` rows so that no other shape
  ever triggers a recompilation).

bf16 changes probabilities by about 1e-3 at most; ``bf16_prob_delta`` measures it on given crops.
int8 (``int8.py``: conv1_2, conv2_x and fc3 as oneDNN int8 kernels, from a calibration's activation
maxima) by a few hundredths; ``int8_calibration.py`` records its cost per model.
"""

from __future__ import annotations

import copy
from typing import Literal

import numpy as np
import torch

from benchbin.errors import InputError
from benchbin.learn.gqcnn import FC4, GQCNN, IM_SIZE

Dtype = Literal["fp32", "bf16", "int8"]
_TORCH_DTYPES = {"fp32": torch.float32, "bf16": torch.bfloat16}


def check_bf16_supported() -> None:
    """Raise InputError unless this CPU runs bf16 natively (AVX512-BF16 or AMX through oneDNN)."""
    if not (torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported()):
        raise InputError(
            "bf16 was requested, but this CPU has no native bf16 support (AVX512-BF16 / AMX "
            "through oneDNN); use dtype fp32 (bf16: false)"
        )


def torch_dtype(dtype: str, device: str = "cpu") -> torch.dtype:
    """The torch dtype; bf16 on the CPU needs native support (``check_bf16_supported``)."""
    if dtype not in _TORCH_DTYPES:
        raise InputError(f"dtype must be one of {sorted(_TORCH_DTYPES)} (got {dtype!r})")
    if dtype == "bf16" and device == "cpu":
        check_bf16_supported()
    return _TORCH_DTYPES[dtype]


def check_inputs(crops: np.ndarray, depth_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validated float32 views: crops (n, 32, 32), depth_m (n,)."""
    crops = np.asarray(crops)
    depth_m = np.asarray(depth_m)
    if crops.ndim != 3 or crops.shape[1:] != (IM_SIZE, IM_SIZE):
        raise InputError(f"crops must have shape (n, {IM_SIZE}, {IM_SIZE}) (got {crops.shape})")
    if depth_m.shape != (crops.shape[0],):
        raise InputError(f"depth_m must have shape ({crops.shape[0]},), one per crop (got {depth_m.shape})")
    if not (np.issubdtype(crops.dtype, np.floating) and np.issubdtype(depth_m.dtype, np.floating)):
        raise InputError(f"crops and depth_m must be floating point metres (got {crops.dtype}, {depth_m.dtype})")
    return (np.ascontiguousarray(crops, dtype=np.float32), np.ascontiguousarray(depth_m, dtype=np.float32))


def _bucket(n: int, micro_batch: int) -> int:
    """The padded size of a remainder of ``n`` rows: the next power of two, at most ``micro_batch``."""
    return min(micro_batch, 1 << (n - 1).bit_length())


class Scorer:
    """Probability of grasp success for crops, from a GQ-CNN, in inference mode.

    ``dtype``: "fp32", "bf16" (cast once; raises if the CPU lacks bf16) or "int8" (``Int8GQCNN``
    from the activation maxima ``int8_maxima``, a calibration's; CPU only). ``channels_last``: use the
    channels-last memory format. ``micro_batch``: rows per forward pass (fixed shapes, see above).
    ``compile``: wrap the model in ``torch.compile`` (inductor, weights frozen). ``device``: "cpu", or
    "cuda" (a GPU torch sees; InputError otherwise): the crops go there a micro-batch at a time and
    the probabilities come back; bf16 runs there whatever the CPU.
    """

    def __init__(
        self,
        model: GQCNN,
        *,
        dtype: Dtype = "fp32",
        channels_last: bool = False,
        micro_batch: int = 64,
        compile: bool = False,
        device: str = "cpu",
        int8_maxima: dict[str, float] | None = None,
    ):
        if device not in ("cpu", "cuda"):
            raise InputError(f"Scorer: device must be cpu or cuda (got {device!r})")
        if device == "cuda" and not torch.cuda.is_available():
            raise InputError("Scorer: device cuda, but torch sees no CUDA device; use device cpu")
        self.device = torch.device(device)
        if not isinstance(model, GQCNN):
            raise InputError(f"Scorer needs a GQCNN (got {type(model).__name__})")
        if micro_batch < 1:
            raise InputError(f"micro_batch must be >= 1 (got {micro_batch})")
        self.dtype, self.channels_last, self.micro_batch, self.compiled = dtype, channels_last, micro_batch, compile
        if dtype == "int8":
            m = self._int8(model, int8_maxima, compile)
        else:
            tdtype = torch_dtype(dtype, self.device.type)
            m = copy.deepcopy(model).eval().requires_grad_(False).to(device=self.device, dtype=tdtype)
            if channels_last:
                m = m.to(memory_format=torch.channels_last)
        self.model = m
        self._forward = m
        if compile:
            self._forward = torch.compile(m, dynamic=False, options={"freezing": True})

    def _int8(self, model: GQCNN, maxima: dict[str, float] | None, compile: bool):
        from benchbin.learn.int8 import Int8GQCNN

        if self.device.type != "cpu":
            raise InputError("Scorer: int8 runs on the CPU only (device cpu)")
        if compile:
            # measured (docs/findings/plan-time.md): compiled int8 aborted the process on an AVX-512
            # CPU (malloc corruption), gave non-finite scores with inductor's freezing on AVX2 code,
            # and planned no faster than eager there
            raise InputError("Scorer: int8 runs eager (compile false); compiled, it crashed or gave garbage")
        if maxima is None:
            raise InputError("Scorer: dtype int8 needs int8_maxima (a calibration's, int8_calibration.py)")
        return Int8GQCNN(model, maxima)

    def _batched(self, fn, width: int, crops: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        crops, depth_m = check_inputs(crops, depth_m)
        n = crops.shape[0]
        out = np.empty((n, width), dtype=np.float32)
        if n == 0:
            return out
        x_all = torch.from_numpy(crops).unsqueeze(1)
        z_all = torch.from_numpy(depth_m)
        fmt = torch.channels_last if self.channels_last else torch.contiguous_format
        with torch.inference_mode():
            for start in range(0, n, self.micro_batch):
                x = x_all[start : start + self.micro_batch]
                z = z_all[start : start + self.micro_batch]
                rows = x.shape[0]
                # compiled: one shape only (a new shape recompiles for seconds); eager: a few buckets
                size = self.micro_batch if self.compiled else _bucket(rows, self.micro_batch)
                if size != rows:  # pad with copies of the first row: fixed shapes, finite values
                    x = torch.cat([x, x[:1].expand(size - rows, -1, -1, -1)])
                    z = torch.cat([z, z[:1].expand(size - rows)])
                x, z = x.contiguous(memory_format=fmt), z
                if self.device.type != "cpu":
                    x, z = x.to(self.device), z.to(self.device)
                y = fn(x, z)
                out[start : start + rows] = y[:rows].float().cpu().numpy()
        return out

    def logits(self, crops: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """(n, 2) float32 logits."""
        return self._batched(self._forward, 2, crops, depth_m)

    def features(self, crops: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """(n, 1024) float32 fc4 activations (the SVM / random-forest baselines' features; eager, not compiled)."""
        return self._batched(self.model.features, FC4, crops, depth_m)

    def predict(self, crops: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """(n,) float32 probability of success: softmax of the logits, entry 1."""
        y = torch.from_numpy(self.logits(crops, depth_m))
        return torch.softmax(y, dim=1)[:, 1].numpy()


def bf16_prob_delta(
    model: GQCNN, crops: np.ndarray, depth_m: np.ndarray, *, channels_last: bool = True, micro_batch: int = 64
) -> float:
    """max |p_bf16 - p_fp32| over the given crops: the accuracy cost of bf16 inference."""
    p32 = Scorer(model, dtype="fp32", micro_batch=micro_batch).predict(crops, depth_m)
    p16 = Scorer(model, dtype="bf16", channels_last=channels_last, micro_batch=micro_batch).predict(crops, depth_m)
    return float(np.max(np.abs(p16.astype(np.float64) - p32))) if len(p32) else 0.0
