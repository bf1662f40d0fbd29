"""The frozen-conv feature cache: flattened bf16 conv features of a data set, K copies, in memory or
in a memmap file (32 KiB per crop and copy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from benchbin.learn.gqcnn import CONV_FEATURES


class FeatureCache:
    """Flattened bf16 conv features of a data set: K copies, in memory or in a memmap file."""

    def __init__(self, copies: int, n: int, path: Path | None):
        self.path = path
        if path is None:
            self._mem = torch.empty((copies, n, CONV_FEATURES), dtype=torch.bfloat16)
            self._map = None
        else:
            self._mem = None
            self._map = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint16, shape=(copies, n, CONV_FEATURES))

    def write(self, k: int, start: int, feats: torch.Tensor) -> None:
        if self._mem is not None:
            self._mem[k, start : start + feats.shape[0]] = feats
        else:
            self._map[k, start : start + feats.shape[0]] = feats.contiguous().view(torch.uint16).numpy()

    def read(self, k: int, idx: np.ndarray) -> torch.Tensor:
        if self._mem is not None:
            return self._mem[k].index_select(0, torch.from_numpy(idx))
        return torch.from_numpy(np.ascontiguousarray(self._map[k][idx])).view(torch.bfloat16)

    def read_rows(self, ks: np.ndarray, idx: np.ndarray) -> torch.Tensor:
        """Row ``idx[i]`` of copy ``ks[i]``, for each i."""
        if self._mem is not None:
            return self._mem[torch.from_numpy(ks), torch.from_numpy(idx)]
        return torch.from_numpy(np.ascontiguousarray(self._map[ks, idx])).view(torch.bfloat16)

    def close(self) -> None:
        self._mem = None
        if self._map is not None:
            self._map = None
            self.path.unlink(missing_ok=True)
