"""GQ-CNN fc4 features: ``FeatureExtractor(model)(crops, depth_m) -> (n, 1024) float32``.

The SVM and random-forest baselines of Dex-Net 2.1's Table 1 are trained on the fc4 activations of
the Dex-Net 2.0 GQ-CNN (``GQCNN.features``). Extraction runs through ``infer.Scorer`` (inference
mode, no autograd, the model cast once to fp32 or bf16, fixed-shape micro-batches) and walks its
input in chunks of ``chunk`` rows, so a memory-mapped data set of 100k crops is never copied whole:
only the (n, 1024) float32 output is held (about 4 KiB per crop).

A feature model is identified by ``FeatureModelId``: the sha256 of its parameters and
normalisation (``parameters_sha256``, computed on the fp32 model the extractor was given) and, when
it was loaded from a model card, the card's file name and its weights' sha256. A baseline records
that identity and refuses a different feature model when it is loaded (``baseline_card.py``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from benchbin.errors import InputError
from benchbin.learn.data import ArrayData
from benchbin.learn.gqcnn import FC4, GQCNN, IM_SIZE
from benchbin.learn.infer import Dtype, Scorer

FEATURE_WIDTH = FC4  # fc4: 1024 activations


@dataclass(frozen=True)
class FeatureModelId:
    """Which GQ-CNN made the features. ``card``/``weights_sha256``: the model card's file name and its
    ``weights.sha256`` (None for a model that did not come from a card)."""

    parameters_sha256: str
    card: str | None = None
    weights_sha256: str | None = None


def parameters_sha256(model: GQCNN) -> str:
    """sha256 over every parameter and normalisation buffer (name, shape, fp32 bytes), in name order."""
    if not isinstance(model, GQCNN):
        raise InputError(f"a feature model must be a GQCNN (got {type(model).__name__})")
    h = hashlib.sha256()
    for name, t in sorted(model.state_dict().items()):
        arr = t.detach().to(device="cpu", dtype=torch.float32).contiguous().numpy()
        h.update(f"{name}:{list(arr.shape)};".encode())
        h.update(arr.tobytes())
    return h.hexdigest()


class FeatureExtractor:
    """fc4 activations of a GQ-CNN for raw crops (``__call__``) or an ``ArrayData`` (``of``).

    ``dtype``: "fp32" or "bf16" (bf16 raises ``InputError`` on a CPU without native bf16; features
    then differ from fp32 ones by about 1 %, so fit and predict a baseline with the same dtype).
    ``micro_batch``: rows per forward pass; ``chunk``: rows converted and scored at a time;
    ``channels_last``: oneDNN's preferred layout. The caller's model is not modified (``Scorer``
    keeps a private copy).
    """

    def __init__(
        self,
        model: GQCNN,
        *,
        dtype: Dtype = "fp32",
        micro_batch: int = 256,
        chunk: int = 4096,
        channels_last: bool = True,
        card: str | None = None,
        weights_sha256: str | None = None,
    ):
        if not isinstance(model, GQCNN):
            raise InputError(f"FeatureExtractor needs a GQCNN (got {type(model).__name__})")
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise InputError(f"chunk must be an integer >= 1 (got {chunk!r})")
        if (card is None) != (weights_sha256 is None):
            raise InputError(
                "card and weights_sha256 go together: give both or neither "
                f"(got card={card!r}, weights_sha256={weights_sha256!r})"
            )
        self.identity = FeatureModelId(parameters_sha256(model), card, weights_sha256)
        self.scorer = Scorer(model, dtype=dtype, channels_last=channels_last, micro_batch=micro_batch)
        self.dtype: Dtype = dtype
        self.chunk = chunk

    @classmethod
    def from_card(cls, card_path: str | Path, **kwargs) -> FeatureExtractor:
        """The extractor of the GQ-CNN a model card describes (checked by ``card.load_model``)."""
        from benchbin.learn.card import load_model, read_card

        card_path = Path(card_path)
        card = read_card(card_path)
        return cls(load_model(card_path), card=card_path.name, weights_sha256=card.weights.sha256, **kwargs)

    def __call__(self, crops: np.ndarray, depth_m: np.ndarray, *, name: str = "input") -> np.ndarray:
        """(n, 32, 32) crops and (n,) gripper depths (m) -> (n, 1024) float32 fc4 activations.

        Non-finite features (from NaN or infinite depths) raise ``InputError`` naming ``name`` and
        the first bad row."""
        crops, depth_m = np.asarray(crops), np.asarray(depth_m)
        if crops.ndim != 3 or crops.shape[1:] != (IM_SIZE, IM_SIZE):
            raise InputError(f"crops must have shape (n, {IM_SIZE}, {IM_SIZE}) (got {crops.shape})")
        n = crops.shape[0]
        if depth_m.shape != (n,):
            raise InputError(f"depth_m must have shape ({n},), one per crop (got {depth_m.shape})")
        if not (np.issubdtype(crops.dtype, np.floating) and np.issubdtype(depth_m.dtype, np.floating)):
            raise InputError(f"crops and depth_m must be floating point metres (got {crops.dtype}, {depth_m.dtype})")
        out = np.empty((n, FEATURE_WIDTH), dtype=np.float32)
        for start in range(0, n, self.chunk):
            stop = min(start + self.chunk, n)
            feats = self.scorer.features(crops[start:stop], depth_m[start:stop])
            bad = np.flatnonzero(~np.isfinite(feats).all(axis=1))
            if bad.size:
                i = start + int(bad[0])
                raise InputError(
                    f"{name}: crops/depth_m: row {i} gives non-finite GQ-CNN features "
                    f"(non-finite depth in the crop or depth_m {float(depth_m[i])!r})"
                )
            out[start:stop] = feats
        return out

    def of(self, data: ArrayData) -> np.ndarray:
        """The (len(data), 1024) features of a data set (crops read chunk by chunk)."""
        if not isinstance(data, ArrayData):
            raise InputError(f"FeatureExtractor.of needs an ArrayData (got {type(data).__name__})")
        return self(data.crops, data.depth_m, name=data.name)
