"""A trained GQ-CNN on disk: ``<name>.safetensors`` (weights) + ``<name>.json`` (its model card).

The card holds what the weights mean and where they came from:

    {"format": "benchbin-model-card", "format_version": 1, "name": ...,
     "architecture": {"name": "gqcnn-2.0", "version": 1, "parameters": 18025826,
                      "layers": {"conv1_1.weight": [64, 1, 7, 7], ...}},
     "normalization": {"im_mean": ..., "im_std": ..., "pose_mean": ..., "pose_std": ...},
     "weights": {"file": "<name>.safetensors", "dtype": "bf16", "sha256": ...},
     "training": {"protocol": ..., "protocol_hash": ..., "dataset_manifest_hash": ...},
     "validation": {"accuracy": ..., "ap": ...},
     "created": "2026-01-01T00:00:00Z", "benchbin_version": "0.1.0"}

Weights are stored in fp16 or bf16 (bf16 by default: fp32's exponent range, so no overflow or
flushed-to-zero small weights); the normalisation statistics are in the card as exact floats (they
must stay fp32, see ``gqcnn.py``). ``load_model`` checks that both files exist, the format version,
the architecture, the sha256 of the weights file, and every tensor's name and shape, and raises
``ModelError`` naming the file and what differs (and the protocol that builds the model, when the
card names one); the card itself is read by ``card_file.read_card_file``. Nothing is ever
unpickled: safetensors + JSON only. Both files are written atomically (temporary file + rename),
the weights first, so a card never points at missing weights.
"""

from __future__ import annotations

import hashlib
import json
import math
from datetime import datetime, timezone
from pathlib import Path
from typing import Literal

import torch
from pydantic import BaseModel, ConfigDict, Field

from ..versions import __version__
from benchbin.cache import atomic_write_bytes, file_sha256
from benchbin.errors import ModelError
from benchbin.learn.card_file import CardFormat, read_card_file
from benchbin.learn.gqcnn import ARCHITECTURE, ARCHITECTURE_VERSION, GQCNN, NORM_BUFFERS, parameter_shapes

CARD_FORMAT = "benchbin-model-card"
CARD_FORMAT_VERSION = 1
WEIGHT_DTYPES = {"fp16": torch.float16, "bf16": torch.bfloat16}
_SAFETENSORS_DTYPES = {"fp16": "F16", "bf16": "BF16"}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ArchitectureInfo(_Strict):
    name: str
    version: int
    parameters: int
    layers: dict[str, list[int]]


class Normalization(_Strict):
    im_mean: float
    im_std: float = Field(gt=0)
    pose_mean: float
    pose_std: float = Field(gt=0)


class WeightsInfo(_Strict):
    file: str
    dtype: Literal["fp16", "bf16"]
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")


class TrainingInfo(_Strict):
    protocol: str | None = None
    protocol_hash: str | None = None
    dataset_manifest_hash: str | None = None


class ValidationInfo(_Strict):
    accuracy: float | None = None
    ap: float | None = None


class ModelCard(_Strict):
    format: Literal["benchbin-model-card"]
    format_version: int
    name: str
    architecture: ArchitectureInfo
    normalization: Normalization
    weights: WeightsInfo
    training: TrainingInfo = TrainingInfo()
    validation: ValidationInfo = ValidationInfo()
    created: str
    benchbin_version: str


# one atomic-write and file-hash implementation for every artifact (benchbin.cache)
sha256_file = file_sha256
write_atomic = atomic_write_bytes


def _check_name(name: str) -> None:
    if (
        not name
        or any(c not in "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_." for c in name)
        or name.startswith(".")
    ):
        raise ModelError(f"model name must be letters, digits, - _ . and not start with '.' (got {name!r})")


def save_model(
    model: GQCNN,
    folder: str | Path,
    name: str,
    *,
    weights_dtype: Literal["fp16", "bf16"] = "bf16",
    protocol: str | None = None,
    protocol_hash: str | None = None,
    dataset_manifest_hash: str | None = None,
    val_accuracy: float | None = None,
    val_ap: float | None = None,
) -> Path:
    """Write ``<folder>/<name>.safetensors`` and ``<folder>/<name>.json``; return the card's path."""
    from safetensors.torch import save

    _check_name(name)
    if weights_dtype not in WEIGHT_DTYPES:
        raise ModelError(f"weights_dtype must be one of {sorted(WEIGHT_DTYPES)} (got {weights_dtype!r})")
    if not isinstance(model, GQCNN):
        raise ModelError(f"save_model needs a GQCNN (got {type(model).__name__})")
    for label, v in (("val_accuracy", val_accuracy), ("val_ap", val_ap)):
        if v is not None and not (math.isfinite(v) and 0.0 <= v <= 1.0):
            raise ModelError(f"{label} must be in [0, 1] (got {v!r})")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tensors = {
        k: p.detach().to(device="cpu", dtype=WEIGHT_DTYPES[weights_dtype]).contiguous()
        for k, p in model.named_parameters()
    }
    # one metadata entry: safetensors writes the metadata from a hash map whose order changes from
    # one map to the next, so two entries made identical weights files with different bytes (and
    # sha256s) now and then; the card holds the architecture
    blob = save(tensors, metadata={"format": CARD_FORMAT})
    weights_path = folder / f"{name}.safetensors"
    write_atomic(weights_path, blob)
    card = ModelCard(
        format=CARD_FORMAT,
        format_version=CARD_FORMAT_VERSION,
        name=name,
        architecture=ArchitectureInfo(
            name=ARCHITECTURE,
            version=ARCHITECTURE_VERSION,
            parameters=sum(t.numel() for t in tensors.values()),
            layers={k: list(t.shape) for k, t in tensors.items()},
        ),
        normalization=Normalization(**model.normalization()),
        weights=WeightsInfo(file=weights_path.name, dtype=weights_dtype, sha256=hashlib.sha256(blob).hexdigest()),
        training=TrainingInfo(
            protocol=protocol, protocol_hash=protocol_hash, dataset_manifest_hash=dataset_manifest_hash
        ),
        validation=ValidationInfo(accuracy=val_accuracy, ap=val_ap),
        created=datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        benchbin_version=__version__,
    )
    card_path = folder / f"{name}.json"
    write_atomic(card_path, (json.dumps(card.model_dump(), indent=2) + "\n").encode())
    return card_path


def _rebuild_hint(protocol: str | None) -> str:
    return f"; rebuild it with the training protocol {protocol!r}" if protocol else ""


MODEL_CARD = CardFormat(
    format=CARD_FORMAT,
    version=CARD_FORMAT_VERSION,
    schema=ModelCard,
    what="model card",
    companion_field="weights",
    companion_what="weights",
    hint=_rebuild_hint,
)


def read_card(card_path: str | Path, *, companion: bool = False) -> ModelCard:
    """Parse and validate a model card (``card_file.read_card_file``: JSON only; with ``companion``
    the weights file must also be found, but it is not read)."""
    return read_card_file(card_path, MODEL_CARD, companion=companion).card


def load_model(card_path: str | Path) -> GQCNN:
    """The fp32 GQ-CNN a card describes, after checking the card against its weights file."""
    from safetensors import SafetensorError, safe_open

    card_path = Path(card_path)
    read = read_card_file(card_path, MODEL_CARD, companion=True)
    card, hint, weights_path = read.card, read.hint, read.companion
    arch = card.architecture
    if (arch.name, arch.version) != (ARCHITECTURE, ARCHITECTURE_VERSION):
        raise ModelError(
            f"{card_path}: architecture: this benchbin builds {ARCHITECTURE} version "
            f"{ARCHITECTURE_VERSION} (got {arch.name} version {arch.version}){hint}"
        )
    expected = parameter_shapes()
    declared = {k: tuple(v) for k, v in arch.layers.items()}
    if declared != expected:
        raise ModelError(f"{card_path}: architecture.layers: {_shape_diff(expected, declared)}{hint}")
    digest = sha256_file(weights_path)
    if digest != card.weights.sha256:
        raise ModelError(
            f"{weights_path}: sha256 {digest} does not match the card {card_path} "
            f"(weights.sha256 {card.weights.sha256}){hint}"
        )
    try:
        with safe_open(str(weights_path), framework="pt") as f:
            stored = {k: tuple(f.get_slice(k).get_shape()) for k in f.keys()}
            dtypes = {k: f.get_slice(k).get_dtype() for k in f.keys()}
            if stored != expected:
                raise ModelError(f"{weights_path}: {_shape_diff(expected, stored)}{hint}")
            want = _SAFETENSORS_DTYPES[card.weights.dtype]
            bad = sorted(k for k, d in dtypes.items() if d != want)
            if bad:
                raise ModelError(
                    f"{weights_path}: tensor {bad[0]} is {dtypes[bad[0]]}, the card says {card.weights.dtype}{hint}"
                )
            state = {k: f.get_tensor(k).to(torch.float32) for k in f.keys()}
    except SafetensorError as e:
        raise ModelError(f"{weights_path}: not a readable safetensors file ({e}){hint}") from None
    model = GQCNN(initialize=False)
    model.load_state_dict({**state, **{k: torch.tensor([getattr(card.normalization, k)]) for k in NORM_BUFFERS}})
    return model


def _shape_diff(expected: dict[str, tuple[int, ...]], got: dict[str, tuple[int, ...]]) -> str:
    missing = sorted(set(expected) - set(got))
    extra = sorted(set(got) - set(expected))
    if missing:
        return f"tensor {missing[0]} is missing ({len(missing)} missing in all)"
    if extra:
        return f"unexpected tensor {extra[0]} ({len(extra)} unexpected in all)"
    k = next(k for k in expected if expected[k] != got[k])
    return f"tensor {k} has shape {list(got[k])}, {ARCHITECTURE} needs {list(expected[k])}"
