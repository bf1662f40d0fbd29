"""The GQ-CNN in int8: the four big layers as oneDNN int8 kernels, the rest in fp32, from a calibration.

Where the time goes (fp32, 2 threads, ``bench/perf/bench_gqcnn.py --layers``): conv1_2 alone is
about half of a forward pass (105 M multiply-accumulates a crop), fc3 and conv2_x most of the
rest. So conv1_2, conv2_1, conv2_2 and fc3 run as oneDNN's int8 kernels (``torch.ops.onednn``'s
``qconv2d_pointwise`` and ``qlinear_pointwise``, the ones inductor's x86 quantization lowers to),
on plain uint8 / int8 tensors, each with its bias and ReLU fused and an fp32 output:

* inputs: unsigned 8 bits (each follows a ReLU), zero point 0, one scale per tensor, its largest
  value in the calibration (``activation_maxima``) / 255; values above it are clamped to it;
* weights: signed, symmetric, one scale per output channel, **7 bits** (|q| <= 63), made from the
  fp32 weights when the model is built (deterministic; only the four input maxima are stored).
  Without VNNI (AVX2, AVX-512 before Cascade Lake), oneDNN adds each pair of u8 x s8 products in
  16 bits, which saturates past 32,767: 255 x 63 x 2 = 32,130 never does, so every x86 CPU computes
  the same integers. (PyTorch's x86 qconfig halves the activations' range instead; measured on
  the shipped dexnet-2.1 that costs three times the accuracy of halving the weights'.)

Kept in fp32: conv1_1 (one input channel: 3 M multiply-accumulates a crop), both LRNs
(TensorFlow's, ``lrn.py``: a power of a window sum, which no int8 kernel computes), the max pool,
pc1, fc4 and fc5 (1 M a crop); ``bench/perf/bench_int8.py --stages`` shows each one's cost.
"""

from __future__ import annotations

import copy

import torch
from torch import nn
from torch.nn import functional as F

from benchbin.errors import InputError
from benchbin.learn.gqcnn import GQCNN

# the tensors quantized on their way into an int8 kernel, in forward order, and the kernel
POINTS = ("conv1_1", "pool1", "conv2_1", "lrn2")
WEIGHT_LEVELS = 63  # 7-bit weights (see the module docstring)
ACTIVATION_LEVELS = 255


def check_int8_supported() -> None:
    """InputError unless this torch has oneDNN's int8 CPU kernels."""
    ok = torch.backends.mkldnn.is_available() and hasattr(torch.ops.onednn, "qconv2d_pointwise")
    if not ok:
        raise InputError("int8 was requested, but this torch has no oneDNN int8 kernels (mkldnn); use dtype fp32")


def _weights(w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(int8 weights, fp32 scale per output channel)."""
    dims = tuple(range(1, w.dim()))
    scale = (w.abs().amax(dim=dims) / WEIGHT_LEVELS).clamp_min(1e-12)
    q = (w / scale.reshape(-1, *[1] * len(dims))).round().clamp(-WEIGHT_LEVELS, WEIGHT_LEVELS).to(torch.int8)
    return q.contiguous(), scale.float().contiguous()


class _Conv(nn.Module):
    """ReLU(conv(x) + b) in int8, x quantized with ``x_scale``; fp32 out, channels-last."""

    def __init__(self, src: nn.Conv2d, x_scale: float):
        super().__init__()
        w, w_scale = _weights(src.weight.detach().float())
        k = src.kernel_size[0]
        self.pad, self.x_scale = [k // 2, k // 2], float(x_scale)
        self.register_buffer("weight", w)
        self.register_buffer("w_scale", w_scale)
        self.register_buffer("w_zero", torch.zeros(w.shape[0], dtype=torch.long))
        self.register_buffer("bias", src.bias.detach().float().clone())
        self.packed = torch.ops.onednn.qconv_prepack(w, w_scale, self.x_scale, 0, [1, 1], self.pad, [1, 1], 1, None)

    # a graph break under torch.compile: inductor compiles the fp32 work between the kernels (its own
    # int8 lowering wants weights packed inside the frozen graph, which these are not)
    @torch.compiler.disable
    def forward(self, q: torch.Tensor) -> torch.Tensor:
        return torch.ops.onednn.qconv2d_pointwise(
            q, self.x_scale, 0, self.packed, self.w_scale, self.w_zero, self.bias,
            [1, 1], self.pad, [1, 1], 1, 1.0, 0, torch.float32, "relu", [], "",
        )  # fmt: skip


class _Linear(nn.Module):
    def __init__(self, src: nn.Linear, x_scale: float):
        super().__init__()
        w, w_scale = _weights(src.weight.detach().float())
        self.x_scale = float(x_scale)
        self.register_buffer("weight", w)
        self.register_buffer("w_scale", w_scale)
        self.register_buffer("w_zero", torch.zeros(w.shape[0], dtype=torch.long))
        self.register_buffer("bias", src.bias.detach().float().clone())
        self.packed = torch.ops.onednn.qlinear_prepack(w, None)

    @torch.compiler.disable
    def forward(self, q: torch.Tensor) -> torch.Tensor:
        return torch.ops.onednn.qlinear_pointwise(
            q, self.x_scale, 0, self.packed, self.w_scale, self.w_zero, self.bias,
            1.0, 0, torch.float32, "relu", [], "",
        )  # fmt: skip


QUANTIZED = ("conv1_2", "conv2_1", "conv2_2", "fc3")  # the layers that run as int8 kernels


class Int8GQCNN(nn.Module):
    """``forward(x, z)`` -> (n, 2) fp32 logits, as ``GQCNN.forward``, with int8 conv1_2, conv2_x
    and fc3. ``maxima``: each of ``POINTS``'s largest calibrated value (``Int8Calibration.maxima``)."""

    def __init__(self, model: GQCNN, maxima: dict[str, float]):
        super().__init__()
        check_int8_supported()
        missing = [p for p in POINTS if p not in maxima]
        if missing:
            raise InputError(f"int8 calibration: no maximum for {missing} (needs {list(POINTS)})")
        bad = {p: maxima[p] for p in POINTS if not (0 < maxima[p] < float("inf"))}
        if bad:
            raise InputError(f"int8 calibration: maxima must be finite and > 0 (got {bad})")
        self.maxima = {p: float(maxima[p]) for p in POINTS}
        self.inv_scale = {p: ACTIVATION_LEVELS / self.maxima[p] for p in POINTS}
        scale = {p: self.maxima[p] / ACTIVATION_LEVELS for p in POINTS}
        self.float_model = copy.deepcopy(model).float().eval().requires_grad_(False)  # the fp32 layers
        self.conv1_2 = _Conv(model.conv1_2, scale["conv1_1"])
        self.conv2_1 = _Conv(model.conv2_1, scale["pool1"])
        self.conv2_2 = _Conv(model.conv2_2, scale["conv2_1"])
        self.fc3 = _Linear(model.fc3, scale["lrn2"])
        for name in QUANTIZED:  # their fp32 weights (fc3's 67 MB) are not kept beside the int8 ones
            setattr(self.float_model, name, None)

    def _quantize(self, x: torch.Tensor, point: str) -> torch.Tensor:
        """uint8 of ``x`` (>= 0) at ``point``'s scale, clamped to its calibrated range."""
        return x.mul(self.inv_scale[point]).round_().clamp_(0, ACTIVATION_LEVELS).to(torch.uint8)

    def conv_features(self, x: torch.Tensor) -> torch.Tensor:
        """(n, 1, 32, 32) raw depth (m) -> (n, 64, 16, 16) fp32 after the second LRN."""
        f, cl = self.float_model, torch.channels_last
        x = (x.to(torch.float32) - f.im_mean) / f.im_std
        h = F.relu(f.conv1_1(x.contiguous(memory_format=cl)), inplace=True)
        h = self.conv1_2(self._quantize(h, "conv1_1").contiguous(memory_format=cl))
        h = F.max_pool2d(f.lrn1(h), 2, 2)
        h = self.conv2_1(self._quantize(h, "pool1").contiguous(memory_format=cl))
        h = self.conv2_2(self._quantize(h, "conv2_1").contiguous(memory_format=cl))
        return f.lrn2(h)

    def features(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """fc4 activations (n, 1024)."""
        f = self.float_model
        flat = GQCNN.flatten_conv(self.conv_features(x))
        a = self.fc3(self._quantize(flat, "lrn2").contiguous())
        z = (z.reshape(-1, 1).to(torch.float32) - f.pose_mean) / f.pose_std
        return f.fc4(a, F.relu(f.pc1(z)))

    def forward(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return self.float_model.fc5(self.features(x, z))


@torch.inference_mode()
def activation_maxima(model: GQCNN, x: torch.Tensor, z: torch.Tensor, batch: int = 256) -> dict[str, float]:
    """Each of ``POINTS``'s largest value over the crops ``x`` (n, 1, 32, 32) with depths ``z``
    (n,), in fp32 (what the calibration records)."""
    m = copy.deepcopy(model).float().eval()
    out = dict.fromkeys(POINTS, 0.0)

    def keep(point: str, t: torch.Tensor) -> torch.Tensor:
        out[point] = max(out[point], float(t.max()))
        return t

    for s in range(0, x.shape[0], batch):
        h = (x[s : s + batch].to(torch.float32) - m.im_mean) / m.im_std
        h = keep("conv1_1", F.relu(m.conv1_1(h)))
        h = keep("pool1", F.max_pool2d(m.lrn1(F.relu(m.conv1_2(h))), 2, 2))
        h = keep("conv2_1", F.relu(m.conv2_1(h)))
        keep("lrn2", m.lrn2(F.relu(m.conv2_2(h))))
    return out
