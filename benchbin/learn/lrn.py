"""Local response normalisation in TensorFlow's convention, as the 2017 GQ-CNN used it.

``tf.nn.local_response_normalization(x, depth_radius=r, bias=k, alpha=a, beta=b)`` computes, for
every channel ``c``,

    sqr_sum[c] = sum(x[d] ** 2 for d in [c - r, c + r] clipped to the channels)
    out[c]     = x[c] / (k + a * sqr_sum[c]) ** b

``alpha`` multiplies the raw sum of squares. ``torch.nn.LocalResponseNorm`` divides alpha by the
window size (and pads the window with zeros, which at the borders is the same as clipping), so it
would need ``alpha * (2r + 1)`` to match; here the window sum is a banded 1 x 1 convolution over the
channels (a C x C matrix with ``alpha`` on the band ``|c - d| <= r``), which computes TF's formula
exactly, works in any memory format and dtype, and is faster than the pooling torch uses.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from benchbin.errors import InputError


def band_matrix(channels: int, depth_radius: int, alpha: float) -> torch.Tensor:
    """(C, C, 1, 1) 1 x 1 convolution weight summing the squares over TF's clipped window, times alpha."""
    idx = torch.arange(channels)
    band = (idx[:, None] - idx[None, :]).abs() <= depth_radius
    return (band.to(torch.float32) * alpha).reshape(channels, channels, 1, 1)


class TfLocalResponseNorm(nn.Module):
    """TF's LRN over the channel dimension of an (N, C, H, W) tensor."""

    def __init__(
        self, channels: int, depth_radius: int = 2, alpha: float = 2e-5, beta: float = 0.75, bias: float = 1.0
    ):
        super().__init__()
        if channels < 1 or depth_radius < 0:
            raise InputError(f"LRN needs channels >= 1 and depth_radius >= 0 (got {channels}, {depth_radius})")
        self.channels, self.depth_radius = channels, depth_radius
        self.alpha, self.beta, self.bias = float(alpha), float(beta), float(bias)
        # derived from the hyper-parameters, so not part of the state dict; the bias rides along as
        # the 1 x 1 convolution's bias
        self.register_buffer("band", band_matrix(channels, depth_radius, alpha), persistent=False)
        self.register_buffer("band_bias", torch.full((channels,), self.bias), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        d = F.conv2d(x * x, self.band.to(x.dtype), self.band_bias.to(x.dtype))  # bias + alpha * sqr_sum
        if self.beta == 0.75 and torch.compiler.is_compiling():
            # the GQ-CNN's beta: d^-3/4 = rsqrt(d) sqrt(rsqrt(d)), which the compiled (fused) CPU
            # kernel runs faster than pow (CEM plan 266 -> 236 ms, bench/perf/bench_cem.py); eager torch is
            # faster with the in-place pow below
            r = torch.rsqrt(d)
            return x * r * torch.sqrt(r)
        if torch.is_grad_enabled() and x.requires_grad:
            return x * torch.pow(d, -self.beta)
        return d.pow_(-self.beta).mul_(x)  # no autograd: work in place, two fewer temporaries

    def extra_repr(self) -> str:
        return (
            f"{self.channels}, depth_radius={self.depth_radius}, alpha={self.alpha}, beta={self.beta}, bias={self.bias}"
        )
