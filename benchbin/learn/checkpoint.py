"""Training checkpoints without pickle: tensors in safetensors, everything else in JSON.

A checkpoint folder holds ``checkpoint-<step>.safetensors`` (model and optimizer tensors, fp32) and
``checkpoint.json`` (format, the tensors file's name and sha256, and the trainer's metadata: step,
epoch, seed, config hash, the validation curve so far). The tensors file is written first (temp +
rename), then ``checkpoint.json`` atomically replaces the previous one, then older tensor files
are removed: a kill at any moment leaves the last complete checkpoint readable.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch

from benchbin.errors import InputError
from benchbin.learn.card import sha256_file, write_atomic

CHECKPOINT_FORMAT = "benchbin-train-checkpoint"
CHECKPOINT_FORMAT_VERSION = 1
INDEX = "checkpoint.json"


def has_checkpoint(folder: str | Path) -> bool:
    return (Path(folder) / INDEX).is_file()


def save_checkpoint(folder: str | Path, step: int, tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> Path:
    """Write a checkpoint for ``step``; return the index file's path."""
    from safetensors.torch import save

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    blob = save({k: t.detach().to("cpu").contiguous() for k, t in tensors.items()})
    name = f"checkpoint-{step:09d}.safetensors"
    write_atomic(folder / name, blob)
    index = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_FORMAT_VERSION,
        "tensors": name,
        "sha256": hashlib.sha256(blob).hexdigest(),
        "meta": meta,
    }
    write_atomic(folder / INDEX, (json.dumps(index, indent=1) + "\n").encode())
    for old in folder.glob("checkpoint-*.safetensors"):
        if old.name != name:
            old.unlink(missing_ok=True)
    return folder / INDEX


def load_checkpoint(folder: str | Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """(tensors, meta) of the folder's checkpoint; InputError naming the file when it is unusable."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    path = Path(folder) / INDEX
    if not path.is_file():
        raise InputError(f"{path}: no checkpoint to resume from")
    try:
        index = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"{path}: unreadable checkpoint index ({e})") from None
    if not isinstance(index, dict) or index.get("format") != CHECKPOINT_FORMAT:
        raise InputError(f"{path}: format: not a benchbin training checkpoint")
    if index.get("format_version") != CHECKPOINT_FORMAT_VERSION:
        raise InputError(
            f"{path}: format_version: this benchbin reads version {CHECKPOINT_FORMAT_VERSION} "
            f"(got {index.get('format_version')!r})"
        )
    name = index.get("tensors")
    if not isinstance(name, str) or Path(name).name != name:
        raise InputError(f"{path}: tensors: must be a file name in the checkpoint folder (got {name!r})")
    tensor_path = path.parent / name
    if not tensor_path.is_file():
        raise InputError(f"{path}: tensors file {tensor_path} not found")
    digest = sha256_file(tensor_path)
    if digest != index.get("sha256"):
        raise InputError(f"{tensor_path}: sha256 {digest} does not match {path} (sha256 {index.get('sha256')!r})")
    try:
        tensors = load_file(str(tensor_path))
    except SafetensorError as e:
        raise InputError(f"{tensor_path}: not a readable safetensors file ({e})") from None
    meta = index.get("meta")
    if not isinstance(meta, dict):
        raise InputError(f"{path}: meta: must be an object (got {meta!r})")
    return tensors, meta
