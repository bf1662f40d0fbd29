"""Reading a dataset folder: the index, memory-mapped arrays, grouped splits and torch batches.

Only committed shards (those with a commit marker) are read; see ``store.py`` for the format.
Rows are global row numbers: position in ``Dataset.index``, in the order the writer added them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import DatasetError
from ..cache import file_sha256
from .store import ARRAYS, INDEX, Shard, counts_of, read_manifest, scan_shards

SPLIT_KEYS = {"image": "image_id", "object": "object"}
GATHER_ROWS = 16384  # rows gathered at once when batching: ~64 MB of 32 x 32 crops


@dataclass
class ArrayView:
    """The datapoints of a set of rows, in memory: what the training code consumes."""

    rows: np.ndarray  # (n,) int64 global rows
    crops: np.ndarray  # (n, H, W) float32, metres
    depth_m: np.ndarray  # (n,) float32
    label: np.ndarray  # (n,) uint8
    robust_epsilon: np.ndarray  # (n,) float32

    def __len__(self) -> int:
        return len(self.rows)


def _read_header(path: Path) -> tuple[tuple, np.dtype]:
    try:
        with open(path, "rb") as f:
            version = np.lib.format.read_magic(f)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, fortran, dtype = read(f)
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: not a readable .npy array ({exc})") from None
    if fortran:
        raise DatasetError(f"{path}: Fortran-ordered array; expected C order")
    return shape, dtype


class Dataset:
    """A committed dataset, opened read-only. ``Dataset.open(path)``."""

    def __init__(self, path: Path, manifest: dict, shards: list[Shard], index, crop_shape: tuple | None):
        self.path = path
        self.crop_shape = crop_shape  # (H, W); None while the dataset has no datapoints
        self.manifest = manifest
        self.shards = shards
        self.index = index
        self.counts = counts_of(shards)
        self._starts = np.cumsum([0] + [s.datapoints for s in shards]).astype(np.int64)
        self._maps: dict[tuple[int, str], np.ndarray] = {}

    # -- opening -------------------------------------------------------------------------------------
    @classmethod
    def open(cls, path) -> "Dataset":
        import pandas as pd
        import pyarrow.parquet as pq

        path = Path(path)
        manifest = read_manifest(path)
        shards, _ = scan_shards(path)
        shapes = {s.crop_shape for s in shards if s.crop_shape and s.datapoints}
        if len(shapes) > 1:
            raise DatasetError(f"{path}: shards hold crops of different shapes {sorted(shapes)}")
        parts = []
        for s in shards:
            for name, dtype in ARRAYS.items():
                f = s.path / f"{name}.npy"
                shape, got = _read_header(f)
                item = () if name != "crops" else (s.crop_shape or shape[1:])  # empty shards: any
                if got != dtype or shape != (s.datapoints, *item):
                    raise DatasetError(
                        f"{f}: array {got} {shape}, but the commit marker says {dtype} {(s.datapoints, *item)}"
                    )
            f = s.path / INDEX
            try:
                part = pq.read_table(f).to_pandas()
            except Exception as exc:  # pyarrow raises several types for a damaged file
                raise DatasetError(f"{f}: corrupt index ({type(exc).__name__}: {exc})") from None
            if len(part) != s.datapoints:
                raise DatasetError(f"{f}: {len(part)} rows, but the commit marker says {s.datapoints}")
            missing = {"object", "image_id", "job", "label"} - set(part.columns)
            if missing:
                raise DatasetError(f"{f}: column {sorted(missing)[0]!r} missing")
            part.insert(0, "shard", np.full(len(part), s.number, dtype=np.int32))
            if len(part):
                parts.append(part)
        if parts:
            index = pd.concat(parts, ignore_index=True)
        else:
            cols = [
                "shard",
                "object",
                "image_id",
                "job",
                "label",
                "robust_epsilon",
                *sorted(set(manifest.get("columns") or ()) - {"object", "image_id"}),
            ]
            index = pd.DataFrame({c: [] for c in cols})
        index.insert(0, "row", np.arange(len(index), dtype=np.int64))
        ds = cls(path, manifest, shards, index, shapes.pop() if shapes else None)
        if manifest.get("complete") and manifest["counts"] != ds.counts:
            raise DatasetError(
                f"{path / 'manifest.json'}: counts {json.dumps(manifest['counts'])} disagree with the "
                f"committed shards {json.dumps(ds.counts)}"
            )
        return ds

    # -- summary -------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self._starts[-1])

    @property
    def kind(self) -> str:
        return self.manifest["kind"]

    @property
    def positive_rate(self) -> float | None:
        """Fraction of datapoints labelled 1 (``None`` for an empty dataset)."""
        return self.counts["positive_rate"]

    @property
    def complete(self) -> bool:
        """False while the generator has not finished (killed, or still running): resume it."""
        return bool(self.manifest.get("complete"))

    # -- arrays --------------------------------------------------------------------------------------
    def _map(self, shard: int, name: str) -> np.ndarray:
        key = (shard, name)
        if key not in self._maps:
            self._maps[key] = np.load(self.shards[shard].path / f"{name}.npy", mmap_mode="r")
        return self._maps[key]

    def _check_rows(self, rows) -> np.ndarray:
        rows = np.asarray(rows)
        if rows.ndim != 1 or (rows.size and rows.dtype.kind not in "iu"):
            raise DatasetError(f"{self.path}: rows must be a flat array of integers (got {rows.dtype} {rows.shape})")
        rows = rows.astype(np.int64, copy=False)
        if rows.size and (rows.min() < 0 or rows.max() >= len(self)):
            bad = rows[(rows < 0) | (rows >= len(self))][0]
            raise DatasetError(f"{self.path}: row {bad} out of range (the dataset has {len(self)} datapoints)")
        return rows

    def arrays(self, rows, names=tuple(ARRAYS)) -> dict[str, np.ndarray]:
        """The arrays ``names`` of ``rows`` (any order, repeats allowed), gathered from the shards."""
        rows = self._check_rows(rows)
        crop = self.crop_shape or (0, 0)
        out = {n: np.empty((len(rows), *(crop if n == "crops" else ())), dtype=ARRAYS[n]) for n in names}
        if not len(rows):
            return out
        order = np.argsort(rows, kind="stable")
        srt = rows[order]
        cuts = np.searchsorted(srt, self._starts)
        for s in range(len(self.shards)):
            a, b = cuts[s], cuts[s + 1]
            if a == b:
                continue
            local = srt[a:b] - self._starts[s]
            dest = order[a:b]
            contiguous = local[-1] - local[0] == b - a - 1
            for n in names:
                m = self._map(s, n)
                out[n][dest] = m[local[0] : local[-1] + 1] if contiguous else m[local]
        return out

    def pack(self, rows, path: Path, name: str = "crops", chunk: int = GATHER_ROWS) -> np.ndarray:
        """The array ``name`` of ``rows``, written to the .npy file ``path`` ``chunk`` rows at a time
        and returned as a read-only memmap: a split larger than memory, read from disk (the page
        cache) as training visits it, in flat memory."""
        rows = self._check_rows(rows)
        shape = (len(rows), *(self.crop_shape or (0, 0))) if name == "crops" else (len(rows),)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        out = np.lib.format.open_memmap(path, mode="w+", dtype=ARRAYS[name], shape=shape)
        for start in range(0, len(rows), chunk):
            out[start : start + chunk] = self.arrays(rows[start : start + chunk], (name,))[name]
        out.flush()
        del out
        return np.load(path, mmap_mode="r")

    def view(self, rows) -> ArrayView:
        """The datapoints of ``rows`` materialised in memory."""
        rows = self._check_rows(rows)
        a = self.arrays(rows)
        return ArrayView(rows, a["crops"], a["depth_m"], a["label"], a["robust_epsilon"])

    # -- splits --------------------------------------------------------------------------------------
    def split(self, by: str = "image", val_fraction: float = 0.2, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(train rows, val rows): whole groups (images or objects) go to one side.

        ``round(val_fraction * groups)`` groups, drawn with ``seed``, go to validation (at least one,
        and at least one left for training, when there are two or more groups and the fraction is > 0).
        """
        if by not in SPLIT_KEYS:
            raise DatasetError(f"split by {by!r}: expected one of {', '.join(SPLIT_KEYS)}")
        if not (isinstance(val_fraction, (int, float)) and 0 <= val_fraction < 1):
            raise DatasetError(f"val_fraction must be in [0, 1) (got {val_fraction!r})")
        key = self.index[SPLIT_KEYS[by]].to_numpy()
        if by == "image" and len(key):
            jobs = self.index.groupby("image_id", sort=True)["job"].nunique()
            shared = jobs[jobs > 1]
            if len(shared):
                image = shared.index[0]
                names = sorted(self.index.loc[self.index["image_id"] == image, "job"].unique())[:2]
                raise DatasetError(
                    f"{self.path}: image_id {image} appears in jobs {names[0]!r} and {names[1]!r}; "
                    f"image ids must be unique per observation image, or the image-wise split leaks"
                )
        groups, inverse = np.unique(key, return_inverse=True)
        g = len(groups)
        n_val = int(round(val_fraction * g))
        if val_fraction > 0 and g >= 2:
            n_val = min(max(n_val, 1), g - 1)
        perm = np.random.default_rng(seed).permutation(g)
        is_val = np.zeros(g, dtype=bool)
        is_val[perm[:n_val]] = True
        val = is_val[inverse.reshape(-1)]
        return np.flatnonzero(~val).astype(np.int64), np.flatnonzero(val).astype(np.int64)

    # -- batches -------------------------------------------------------------------------------------
    def batches(
        self, rows, batch_size: int, shuffle: bool = True, seed: int = 0, drop_last: bool = False
    ) -> Iterator[dict]:
        """Torch batches of ``rows``: ``crops`` (B, 1, H, W) float32, ``depth_m`` (B, 1) float32,
        ``label`` (B,) int64, ``robust_epsilon`` (B,) float32.

        Shuffled: one permutation of all rows (from ``seed``); rows are gathered from the memory
        maps ``GATHER_ROWS`` at a time, sorted within each shard, then served in permuted order.
        """
        import torch

        rows = self._check_rows(rows)
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise DatasetError(f"batch_size must be a positive integer (got {batch_size!r})")
        if shuffle:
            rows = rows[np.random.default_rng(seed).permutation(len(rows))]
        n = len(rows) - len(rows) % batch_size if drop_last else len(rows)
        chunk = max(batch_size, GATHER_ROWS // batch_size * batch_size)
        for c0 in range(0, n, chunk):
            part = self.arrays(rows[c0 : min(c0 + chunk, n)])
            crops = torch.from_numpy(part["crops"]).unsqueeze(1)
            depth = torch.from_numpy(part["depth_m"]).unsqueeze(1)
            label = torch.from_numpy(part["label"].astype(np.int64))
            eps = torch.from_numpy(part["robust_epsilon"])
            for b0 in range(0, len(label), batch_size):
                sl = slice(b0, b0 + batch_size)
                yield {"crops": crops[sl], "depth_m": depth[sl], "label": label[sl], "robust_epsilon": eps[sl]}

    # -- integrity -----------------------------------------------------------------------------------
    def verify(self) -> None:
        """Check every shard file against the sha256 in its commit marker (reads the whole dataset)."""
        for s in self.shards:
            for fname, info in s.files.items():
                got = file_sha256(s.path / fname)
                if got != info["sha256"]:
                    raise DatasetError(
                        f"{s.path / fname}: checksum {got[:12]}... does not match the commit "
                        f"marker's {info['sha256'][:12]}... (the file changed after it was written)"
                    )
