"""Atomic, hashed writes of a shard's files: each file written to a temporary name, fsynced and
renamed, its size and sha256 counted on the way (the commit marker records them)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from ..cache import atomic_write


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class _HashingFile:
    """A write-only wrapper that counts and hashes what goes through it."""

    def __init__(self, f):
        self.f, self.sha, self.size = f, hashlib.sha256(), 0

    def write(self, data) -> int:
        mv = memoryview(data).cast("B")
        self.sha.update(mv)
        self.size += len(mv)
        return self.f.write(mv)


def write_npy(path: Path, dtype: np.dtype, item_shape: tuple, chunks: list[np.ndarray]) -> dict:
    """One ``.npy`` file from consecutive ``chunks`` (no concatenated copy); returns size and sha256."""
    n = sum(len(c) for c in chunks)
    info = {}

    def fill(f):
        h = _HashingFile(f)
        np.lib.format.write_array_header_1_0(
            h, {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": (n, *item_shape)}
        )
        for c in chunks:
            if len(c):
                h.write(np.ascontiguousarray(c, dtype=dtype))
        info.update(bytes=h.size, sha256=h.sha.hexdigest())

    atomic_write(path, fill)
    return info


def write_bytes(path: Path, data: bytes) -> dict:
    atomic_write(path, lambda f: f.write(data))
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
