"""The Dex-Net 2.0 grasp-quality CNN (GQ-CNN), the 2017 configuration, in PyTorch.

Input: a 1 x 32 x 32 depth crop (metres, the grasp axis on the middle row) and the gripper depth z
(metres). Image stream, stride 1, SAME padding:

    conv1_1 7x7x64 -> ReLU -> conv1_2 5x5x64 -> ReLU -> LRN -> maxpool 2x2 stride 2
    conv2_1 3x3x64 -> ReLU -> conv2_2 3x3x64 -> ReLU -> LRN          (no second pool: 16x16x64)
    fc3 16384 -> 1024, ReLU

Pose stream: pc1 1 -> 16, ReLU. Merge: fc4 = ReLU(W_im fc3 + W_pose pc1 + b), 1024; fc5 -> 2 logits
(logit 1 = grasp success). LRN is TensorFlow's (depth radius 2, alpha 2e-5 on the raw sum of
squares, beta 0.75, bias 1; see ``lrn.py``). No batch norm, no dropout. 18,025,826 parameters.

Initialisation as the public gqcnn code does it: every weight *and bias* truncated normal (at 2
standard deviations) with std sqrt(2 / fan_in), except the output layer's bias, which gqcnn sets to
zero (before protocol version 4 benchbin drew it too: ``fc5_bias="truncated_normal"``); fan_in is
k*k*C_in for a convolution, the input size for a fully connected layer, and fc3's plus pc1's sizes
(1024 + 16) for both fc4 matrices.

The conv output is flattened in (H, W, C) order, as TensorFlow's NHWC reshape does: with
channels-last tensors that is a free view, and it keeps fc3's columns in TF's order.

Normalisation (scalar image mean/std over the training pixels, pose mean/std) lives in buffers and
is applied inside ``forward``, so callers pass raw depth in metres. Those buffers always stay fp32,
whatever dtype the model is cast to: a bf16 mean of 0.7 m would be off by up to 1.4 mm, a large
fraction of the image std.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from benchbin.errors import InputError
from benchbin.learn.lrn import TfLocalResponseNorm

ARCHITECTURE = "gqcnn-2.0"
ARCHITECTURE_VERSION = 1
IM_SIZE = 32
CONV_CHANNELS = 64
CONV_OUT_SIZE = 16  # after the single 2x2 pool
CONV_FEATURES = CONV_OUT_SIZE * CONV_OUT_SIZE * CONV_CHANNELS  # 16,384
FC3, PC1, FC4 = 1024, 16, 1024
NORM_BUFFERS = ("im_mean", "im_std", "pose_mean", "pose_std")
CONV_LAYERS = ("conv1_1", "conv1_2", "conv2_1", "conv2_2")
HEAD_LAYERS = ("fc3", "pc1", "fc4", "fc5")


def truncated_normal_(t: torch.Tensor, std: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """Fill ``t`` with N(0, std) truncated at 2 std, redrawing the values outside (as TF does)."""
    flat = t.view(-1)
    flat.normal_(0.0, std, generator=generator)
    idx = (flat.abs() > 2 * std).nonzero().squeeze(1)
    while idx.numel():
        vals = torch.empty(idx.numel(), dtype=t.dtype).normal_(0.0, std, generator=generator)
        flat[idx] = vals
        idx = idx[vals.abs() > 2 * std]
    return t


class MergeLayer(nn.Module):
    """fc4: ReLU(W_im a + W_pose b + bias) of the image stream's and the pose stream's outputs."""

    def __init__(self, in_im: int, in_pose: int, out: int):
        super().__init__()
        self.weight_im = nn.Parameter(torch.empty(out, in_im))
        self.weight_pose = nn.Parameter(torch.empty(out, in_pose))
        self.bias = nn.Parameter(torch.empty(out))

    def forward(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return F.relu(F.linear(a, self.weight_im, self.bias) + F.linear(b, self.weight_pose))


class GQCNN(nn.Module):
    """The 2017 GQ-CNN. ``forward(x, z)`` -> (n, 2) logits; ``x`` (n, 1, 32, 32), ``z`` (n,) or (n, 1)."""

    architecture = ARCHITECTURE
    architecture_version = ARCHITECTURE_VERSION

    def __init__(self, generator: torch.Generator | None = None, *, initialize: bool = True, fc5_bias: str = "zero"):
        """``generator``: the initialisation's random stream (default: a generator seeded with 0; the
        global RNG is never touched). ``initialize=False`` leaves the weights uninitialised, for a
        model whose weights are loaded next. ``fc5_bias``: ``reset_parameters``'."""
        super().__init__()
        c = CONV_CHANNELS
        make = nn.utils.skip_init  # no default (global-RNG) initialisation
        self.conv1_1 = make(nn.Conv2d, 1, c, 7, padding="same")
        self.conv1_2 = make(nn.Conv2d, c, c, 5, padding="same")
        self.lrn1 = TfLocalResponseNorm(c)
        self.conv2_1 = make(nn.Conv2d, c, c, 3, padding="same")
        self.conv2_2 = make(nn.Conv2d, c, c, 3, padding="same")
        self.lrn2 = TfLocalResponseNorm(c)
        self.fc3 = make(nn.Linear, CONV_FEATURES, FC3)
        self.pc1 = make(nn.Linear, 1, PC1)
        self.fc4 = MergeLayer(FC3, PC1, FC4)
        self.fc5 = make(nn.Linear, FC4, 2)
        for name in NORM_BUFFERS:
            self.register_buffer(name, torch.tensor([1.0 if name.endswith("std") else 0.0]))
        if initialize:
            self.reset_parameters(generator if generator is not None else torch.Generator().manual_seed(0), fc5_bias)

    # -- initialisation and normalisation --------------------------------------------------------
    def reset_parameters(self, generator: torch.Generator | None = None, fc5_bias: str = "zero") -> None:
        """Truncated normal (2 sigma), std sqrt(2 / fan_in), for every weight and bias but fc5's bias,
        which is zero as in gqcnn (``fc5_bias="truncated_normal"``: drawn too, as benchbin did before
        protocol version 4; the draws of every other tensor are the same either way)."""
        if fc5_bias not in ("zero", "truncated_normal"):
            raise InputError(f"fc5_bias must be 'zero' or 'truncated_normal' (got {fc5_bias!r})")
        fan_in = {
            "conv1_1": 7 * 7 * 1,
            "conv1_2": 5 * 5 * CONV_CHANNELS,
            "conv2_1": 3 * 3 * CONV_CHANNELS,
            "conv2_2": 3 * 3 * CONV_CHANNELS,
            "fc3": CONV_FEATURES,
            "pc1": 1,
            "fc4": FC3 + PC1,
            "fc5": FC4,
        }
        with torch.no_grad():
            for layer, n in fan_in.items():
                std = math.sqrt(2.0 / n)
                for p in getattr(self, layer).parameters():
                    truncated_normal_(p, std, generator)
            if fc5_bias == "zero":
                self.fc5.bias.zero_()

    def set_normalization(self, im_mean: float, im_std: float, pose_mean: float, pose_std: float) -> None:
        """Set the input statistics (metres). Standard deviations must be positive and finite."""
        values = {"im_mean": im_mean, "im_std": im_std, "pose_mean": pose_mean, "pose_std": pose_std}
        for name, v in values.items():
            if not math.isfinite(v) or (name.endswith("std") and v <= 0):
                raise InputError(
                    f"normalisation {name} must be finite{' and > 0' if name.endswith('std') else ''} (got {v!r})"
                )
        with torch.no_grad():
            for name, v in values.items():
                getattr(self, name).fill_(float(v))

    def normalization(self) -> dict[str, float]:
        return {name: float(getattr(self, name).item()) for name in NORM_BUFFERS}

    def _apply(self, fn, recurse=True):
        # keep the normalisation buffers fp32 through .to(dtype) / .half() / .bfloat16()
        saved = {name: self._buffers[name] for name in NORM_BUFFERS}
        super()._apply(fn, recurse)
        for name, old in saved.items():
            new = self._buffers[name]
            if new.dtype != torch.float32:
                self._buffers[name] = old.to(device=new.device)
        return self

    # -- the network -------------------------------------------------------------------------------
    @property
    def compute_dtype(self) -> torch.dtype:
        return self.conv1_1.weight.dtype

    def conv_features(self, x: torch.Tensor) -> torch.Tensor:
        """(n, 1, 32, 32) raw depth (m) -> (n, 64, 16, 16) after the second LRN."""
        if x.dim() != 4 or tuple(x.shape[1:]) != (1, IM_SIZE, IM_SIZE):
            raise InputError(f"GQ-CNN image input must be (n, 1, {IM_SIZE}, {IM_SIZE}) (got {tuple(x.shape)})")
        x = ((x.to(torch.float32) - self.im_mean) / self.im_std).to(self.compute_dtype)
        # in-place ReLUs are autograd-safe here: a convolution does not keep its output for backward
        x = F.relu(self.conv1_1(x), inplace=True)
        x = self.lrn1(F.relu(self.conv1_2(x), inplace=True))
        x = F.max_pool2d(x, 2, 2)
        x = F.relu(self.conv2_1(x), inplace=True)
        return self.lrn2(F.relu(self.conv2_2(x), inplace=True))

    @staticmethod
    def flatten_conv(feat: torch.Tensor) -> torch.Tensor:
        """(n, 64, 16, 16) -> (n, 16384) in TF's (H, W, C) order (a view for channels-last tensors)."""
        return feat.permute(0, 2, 3, 1).reshape(feat.shape[0], -1)

    def _fc4(self, conv_feat: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        flat = conv_feat if conv_feat.dim() == 2 else self.flatten_conv(conv_feat)
        if flat.shape[1] != CONV_FEATURES:
            raise InputError(
                f"GQ-CNN head input must be (n, 64, 16, 16) or (n, {CONV_FEATURES}) (got {tuple(conv_feat.shape)})"
            )
        z = z.reshape(-1, 1)
        if z.shape[0] != flat.shape[0]:
            raise InputError(f"GQ-CNN got {flat.shape[0]} images but {z.shape[0]} depths")
        dtype = self.compute_dtype
        z = ((z.to(torch.float32) - self.pose_mean) / self.pose_std).to(dtype)
        a = F.relu(self.fc3(flat.to(dtype)))
        b = F.relu(self.pc1(z))
        return self.fc4(a, b)

    def head(self, conv_feat: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Logits from conv features ((n, 64, 16, 16), or (n, 16384) already flattened) and raw z (m)."""
        return self.fc5(self._fc4(conv_feat, z))

    def features(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """fc4 activations (n, 1024): the features the SVM / random-forest baselines use (after PCA)."""
        return self._fc4(self.conv_features(x), z)

    def forward(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return self.head(self.conv_features(x), z)

    # -- groups of parameters ----------------------------------------------------------------------
    def conv_parameters(self) -> list[nn.Parameter]:
        return [p for layer in CONV_LAYERS for p in getattr(self, layer).parameters()]

    def head_parameters(self) -> list[nn.Parameter]:
        return [p for layer in HEAD_LAYERS for p in getattr(self, layer).parameters()]


def parameter_shapes() -> dict[str, tuple[int, ...]]:
    """Every parameter's name and shape, as the architecture defines them (the card's ``layers``)."""
    c = CONV_CHANNELS
    return {
        "conv1_1.weight": (c, 1, 7, 7),
        "conv1_1.bias": (c,),
        "conv1_2.weight": (c, c, 5, 5),
        "conv1_2.bias": (c,),
        "conv2_1.weight": (c, c, 3, 3),
        "conv2_1.bias": (c,),
        "conv2_2.weight": (c, c, 3, 3),
        "conv2_2.bias": (c,),
        "fc3.weight": (FC3, CONV_FEATURES),
        "fc3.bias": (FC3,),
        "pc1.weight": (PC1, 1),
        "pc1.bias": (PC1,),
        "fc4.weight_im": (FC4, FC3),
        "fc4.weight_pose": (FC4, PC1),
        "fc4.bias": (FC4,),
        "fc5.weight": (2, FC4),
        "fc5.bias": (2,),
    }
