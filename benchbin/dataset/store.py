"""The on-disk format of a training dataset, and its append-only, resumable writer.

A dataset folder::

    manifest.json                 format, kind, meta (protocol, hash, versions, seed), counts
    shards/00000/crops.npy        (n, 32, 32) float32 depth crops in metres, memory-mappable
                 depth_m.npy      (n,) float32 grasp depth from the camera
                 robust_epsilon.npy (n,) float32
                 label.npy        (n,) uint8, 0 or 1
                 index.parquet    one row per datapoint: object, image_id, job, label,
                                  robust_epsilon and the generator's extra scalar columns
                 commit.json      the commit marker: jobs (in order, with their counts), counts,
                                  column schema, file sizes and sha256 -- written last
    shards/00001/...

Datapoints arrive one job at a time (a job: the datapoints of one generating unit, e.g. one
object's stable poses or one heap rollout) and are buffered until at least ``shard_size`` are
waiting; the buffer is then written as one shard, at a job boundary, so a job is never split
across shards. Every file is written to a temporary name, fsynced and renamed; the marker comes
last, so a shard without its marker does not exist: readers skip it and ``open_for_resume``
deletes it. A killed generator loses at most the jobs in its buffer, and resuming (skipping
``done_jobs()``) and finishing gives exactly the datapoints, order and shards of an
uninterrupted run, provided the generator feeds the remaining jobs in the same order.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..cache import atomic_write
from ..errors import DatasetError
from ..results.resume import resume_mismatch

FORMAT = 1
MANIFEST = "manifest.json"
SHARDS = "shards"
MARKER = "commit.json"
INDEX = "index.parquet"

#: the per-datapoint arrays, their dtype and per-datapoint shape (``None``: the crop shape,
#: fixed by the first job with datapoints)
ARRAYS: dict[str, np.dtype] = {
    "crops": np.dtype(np.float32),
    "depth_m": np.dtype(np.float32),
    "robust_epsilon": np.dtype(np.float32),
    "label": np.dtype(np.uint8),
}
#: index columns every job must give (and their stored type)
REQUIRED_COLUMNS = {"object": "str", "image_id": "int64"}
#: index columns the writer fills itself: a generator may not pass these
RESERVED_COLUMNS = ("job", "label", "robust_epsilon", "row", "shard", "crops", "depth_m")


# -- atomic files ----------------------------------------------------------------------------------
def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: Path, fill: Callable) -> None:
    atomic_write(path, fill)


class _HashingFile:
    """A write-only wrapper that counts and hashes what goes through it."""

    def __init__(self, f):
        self.f, self.sha, self.size = f, hashlib.sha256(), 0

    def write(self, data) -> int:
        mv = memoryview(data).cast("B")
        self.sha.update(mv)
        self.size += len(mv)
        return self.f.write(mv)


def _write_npy(path: Path, dtype: np.dtype, item_shape: tuple, chunks: list[np.ndarray]) -> dict:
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

    _atomic_write(path, fill)
    return info


def _write_bytes(path: Path, data: bytes) -> dict:
    _atomic_write(path, lambda f: f.write(data))
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


# -- reading the layout (shared with the reader) ---------------------------------------------------
def read_manifest(path: Path) -> dict:
    """The manifest of dataset folder ``path``, its format checked."""
    path = Path(path)
    f = path / MANIFEST
    if not path.exists():
        raise DatasetError(f"{path}: dataset folder not found")
    if not path.is_dir():
        raise DatasetError(f"{path}: not a dataset folder (it is a file)")
    if not f.exists():
        raise DatasetError(f"{path}: not a dataset folder (no {MANIFEST})")
    try:
        manifest = json.loads(f.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{f}: corrupt ({exc})") from None
    if not isinstance(manifest, dict) or "format" not in manifest:
        raise DatasetError(f"{f}: not a dataset manifest (no 'format' field)")
    if manifest["format"] != FORMAT:
        raise DatasetError(
            f"{f}: format {manifest['format']!r}, but this benchbin reads format {FORMAT}; "
            f"regenerate the dataset with this version (or use the benchbin that wrote it)"
        )
    for key in ("kind", "meta", "counts"):
        if key not in manifest:
            raise DatasetError(f"{f}: field '{key}' missing")
    return manifest


@dataclass
class Shard:
    """One committed shard, as its marker describes it."""

    number: int
    path: Path
    datapoints: int
    positives: int
    jobs: list[tuple[str, int]]
    truncated: str | None
    columns: dict[str, str] | None  # name -> stored type, once a job with datapoints fixed them
    column_names: list[str] | None
    crop_shape: tuple[int, int] | None
    files: dict[str, dict] = field(default_factory=dict)


def _shard_from_marker(folder: Path) -> Shard:
    f = folder / MARKER
    try:
        m = json.loads(f.read_text())
        shard = Shard(
            number=int(m["shard"]),
            path=folder,
            datapoints=int(m["datapoints"]),
            positives=int(m["positives"]),
            jobs=[(str(k), int(n)) for k, n in m["jobs"]],
            truncated=m.get("truncated"),
            columns=m.get("columns"),
            column_names=m.get("column_names"),
            crop_shape=tuple(m["crop_shape"]) if m.get("crop_shape") else None,
            files=m["files"],
        )
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
        raise DatasetError(f"{f}: corrupt commit marker ({type(exc).__name__}: {exc})") from None
    if shard.number != int(folder.name):
        raise DatasetError(f"{f}: marker says shard {shard.number}, but the folder is {folder.name}")
    if sum(n for _, n in shard.jobs) != shard.datapoints:
        raise DatasetError(
            f"{f}: job counts add up to {sum(n for _, n in shard.jobs)}, not the marker's datapoints {shard.datapoints}"
        )
    for name in (*ARRAYS, INDEX):
        fname = name if name == INDEX else f"{name}.npy"
        p = folder / fname
        if fname not in shard.files:
            raise DatasetError(f"{f}: no entry for {fname}")
        if not p.exists():
            raise DatasetError(f"{p}: missing (shard {folder.name} is committed)")
        size = p.stat().st_size
        if size != shard.files[fname]["bytes"]:
            raise DatasetError(
                f"{p}: {size} bytes, but the commit marker says {shard.files[fname]['bytes']} "
                f"(truncated or overwritten)"
            )
    return shard


def scan_shards(path: Path) -> tuple[list[Shard], list[Path]]:
    """(committed shards in order, uncommitted leftovers) of dataset folder ``path``."""
    root = Path(path) / SHARDS
    if not root.exists():
        return [], []
    committed, leftovers = [], []
    for folder in sorted(root.iterdir()):
        if not (folder.is_dir() and folder.name.isdigit()):
            leftovers.append(folder)  # temporary files of an interrupted write
        elif (folder / MARKER).exists():
            committed.append(_shard_from_marker(folder))
        else:
            leftovers.append(folder)
    for i, s in enumerate(committed):
        if s.number != i:
            raise DatasetError(
                f"{root}: shard {i:05d} is missing (found {s.path.name} instead); "
                f"the dataset was edited by hand or lost files"
            )
    return committed, leftovers


def counts_of(shards: list[Shard]) -> dict:
    n = sum(s.datapoints for s in shards)
    pos = sum(s.positives for s in shards)
    return {
        "datapoints": n,
        "positives": pos,
        "positive_rate": pos / n if n else None,
        "shards": len(shards),
        "jobs": sum(len(s.jobs) for s in shards),
    }


# -- validating one job ----------------------------------------------------------------------------
def _column_type(name: str, values: np.ndarray, job: str) -> str:
    kind = values.dtype.kind
    if kind == "b":
        return "bool"
    if kind in "iu":
        return "int64"
    if kind == "f":
        return "float64"
    if kind in "US":
        return "str"
    if kind == "O" and all(isinstance(v, str) for v in values):
        return "str"
    raise DatasetError(
        f"job {job!r}: column {name!r}: values must be scalars (bool, int, float or str), got dtype {values.dtype}"
    )


def _as_column(name: str, values, job: str, n: int, want: str | None, why: str) -> tuple[np.ndarray, str]:
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise DatasetError(f"job {job!r}: column {name!r}: expected a flat list of {n} scalars, got shape {arr.shape}")
    if len(arr) != n:
        raise DatasetError(f"job {job!r}: column {name!r} has {len(arr)} values, but the job has {n} datapoints")
    if n == 0:
        return arr, want or ""
    got = _column_type(name, arr, job)
    if want and got != want and not (want == "float64" and got == "int64"):
        raise DatasetError(f"job {job!r}: column {name!r} holds {got} values, but {why} {want}")
    typ = want or got
    if typ == "str":
        return arr.astype(str).astype(object), typ
    if typ == "float64" and not np.isfinite(arr.astype(np.float64)).all():
        raise DatasetError(f"job {job!r}: column {name!r} has non-finite values")
    return arr.astype(typ), typ


def _check_array(name: str, values, job: str, crop_shape: tuple | None) -> np.ndarray:
    arr = np.asarray(values)
    if name == "crops":
        if arr.ndim != 3:
            raise DatasetError(f"job {job!r}: array 'crops': expected shape (n, H, W), got {arr.shape}")
        if crop_shape is not None and len(arr) and arr.shape[1:] != crop_shape:
            raise DatasetError(
                f"job {job!r}: array 'crops': crops are {arr.shape[1]} x {arr.shape[2]}, but the "
                f"dataset's are {crop_shape[0]} x {crop_shape[1]}"
            )
    elif arr.ndim != 1:
        raise DatasetError(f"job {job!r}: array {name!r}: expected shape (n,), got {arr.shape}")
    if arr.dtype.kind not in "biuf":
        raise DatasetError(f"job {job!r}: array {name!r}: expected numbers, got dtype {arr.dtype}")
    if name == "label":
        bad = ~np.isin(arr, (0, 1))
        if bad.any():
            raise DatasetError(f"job {job!r}: array 'label': labels must be 0 or 1 (got {arr[bad][0].item()!r})")
        return arr.astype(np.uint8)
    out = arr.astype(np.float32)  # always a copy: the caller may reuse its buffers
    if not np.isfinite(out).all():
        raise DatasetError(f"job {job!r}: array {name!r} has non-finite values (NaN or inf)")
    return out


# -- the writer ------------------------------------------------------------------------------------
@dataclass
class _Pending:
    key: str
    arrays: dict[str, np.ndarray]
    columns: dict[str, np.ndarray]
    n: int


class DatasetWriter:
    """Append jobs of datapoints to a dataset folder; see the module docstring for the format.

    ``add_job`` validates a job, buffers it, and commits a shard once at least ``shard_size``
    datapoints wait (or the dataset became full). ``close()`` commits the rest and marks the
    dataset complete. Errors (bad job, unwritable folder, full disk) raise ``DatasetError``;
    after a write error the writer refuses further work, and the committed shards stay intact.
    """

    def __init__(self, path: Path, manifest: dict, shards: list[Shard]):
        self.path = Path(path)
        self.manifest = manifest
        self.shard_size: int = manifest["shard_size"]
        self.max_datapoints: int | None = manifest["max_datapoints"]
        self._committed_jobs: set[str] = {k for s in shards for k, _ in s.jobs}
        self._pending: list[_Pending] = []
        self._pending_n = 0
        self._next_shard = len(shards)
        self._counts = counts_of(shards)
        known = [s for s in shards if s.columns is not None]
        self._columns: dict[str, str] | None = known[0].columns if known else None
        crops = [s for s in shards if s.crop_shape is not None]
        self._crop_shape: tuple | None = crops[0].crop_shape if crops else None
        named = [s for s in shards if s.column_names is not None]
        self._column_names: set[str] | None = set(named[0].column_names) if named else None
        self._total = self._counts["datapoints"]  # committed + pending
        self._broken: str | None = None
        self._truncated: str | None = None
        self._closed = False

    # -- opening -----------------------------------------------------------------------------------
    @classmethod
    def create(
        cls, out_dir, kind: str, meta: dict, shard_size: int = 10000, max_datapoints: int | None = None
    ) -> "DatasetWriter":
        path = Path(out_dir)
        if not (isinstance(kind, str) and kind.strip()):
            raise DatasetError(f"{path}: dataset kind must be a non-empty string (got {kind!r})")
        if not isinstance(meta, dict) or not isinstance(meta.get("protocol_hash"), str):
            raise DatasetError(
                f"{path}: meta must be a dict with a 'protocol_hash' string "
                f"(got {type(meta).__name__} {sorted(meta) if isinstance(meta, dict) else ''})"
            )
        if isinstance(shard_size, bool) or not isinstance(shard_size, int) or shard_size < 1:
            raise DatasetError(f"{path}: shard_size must be a positive integer (got {shard_size!r})")
        if max_datapoints is not None and (
            isinstance(max_datapoints, bool) or not isinstance(max_datapoints, int) or max_datapoints < 1
        ):
            raise DatasetError(f"{path}: max_datapoints must be a positive integer or None (got {max_datapoints!r})")
        try:
            meta_text = json.dumps(meta, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise DatasetError(f"{path}: meta is not JSON-serialisable ({exc})") from None
        if path.exists() and not path.is_dir():
            raise DatasetError(f"{path}: cannot create the dataset folder (a file is in the way)")
        if (path / MANIFEST).exists():
            raise DatasetError(f"{path} already holds a dataset; pass --resume to finish it, or choose another --out")
        if path.is_dir() and any(path.iterdir()):
            names = sorted(p.name for p in path.iterdir())[:5]
            raise DatasetError(
                f"{path}: folder is not empty and holds no dataset ({', '.join(names)}); choose an empty or new folder"
            )
        manifest = {
            "format": FORMAT,
            "kind": kind,
            "meta": json.loads(meta_text),
            "shard_size": shard_size,
            "max_datapoints": max_datapoints,
            "crop_shape": None,
            "columns": None,
            "counts": counts_of([]),
            "complete": False,
        }
        try:
            (path / SHARDS).mkdir(parents=True, exist_ok=True)
            _fsync_dir(path)
        except OSError as exc:
            raise DatasetError(f"{path}: cannot create the dataset folder ({exc.strerror or exc})") from None
        writer = cls(path, manifest, [])
        try:
            writer._write_manifest()
        except OSError as exc:
            raise DatasetError(f"{path / MANIFEST}: cannot write ({exc.strerror or exc})") from None
        return writer

    @classmethod
    def open_for_resume(cls, out_dir, resolved: dict) -> "DatasetWriter":
        """The dataset in ``out_dir``, to finish with the protocol ``resolved``: refused, naming the
        first differing key, unless it was made with the same resolved protocol."""
        path = Path(out_dir)
        if not (path / MANIFEST).exists() and path.is_dir():
            raise DatasetError(f"{path}: no dataset to resume (no {MANIFEST}); run without --resume")
        manifest = read_manifest(path)
        problem = resume_mismatch(manifest["meta"], resolved)
        if problem:
            raise DatasetError(f"{path / MANIFEST}: --resume {problem}; or choose another --out")
        shards, leftovers = scan_shards(path)
        try:
            for p in leftovers:
                if p.is_dir():
                    shutil.rmtree(p)
                else:
                    p.unlink()
            for p in path.glob(f".{MANIFEST}.*.tmp"):
                p.unlink()
        except OSError as exc:
            raise DatasetError(f"{path}: cannot remove an uncommitted shard ({exc.strerror or exc})") from None
        writer = cls(path, manifest, shards)
        manifest["complete"] = False
        try:
            writer._write_manifest()
        except OSError as exc:
            raise DatasetError(f"{path / MANIFEST}: cannot write ({exc.strerror or exc})") from None
        return writer

    # -- state ---------------------------------------------------------------------------------------
    def done_jobs(self) -> set[str]:
        """Keys of the jobs already in the dataset (committed, or buffered by this writer)."""
        return self._committed_jobs | {p.key for p in self._pending}

    @property
    def full(self) -> bool:
        """True once ``max_datapoints`` datapoints have been added: stop feeding jobs."""
        return self.max_datapoints is not None and self._total >= self.max_datapoints

    @property
    def counts(self) -> dict:
        """Counts of the committed shards (what a reader would see now)."""
        return dict(self._counts)

    # -- writing -------------------------------------------------------------------------------------
    def add_job(self, job_key: str, arrays: dict[str, np.ndarray], columns: dict) -> None:
        """Add the datapoints of one job (possibly none); commits a shard when enough are buffered."""
        self._check_usable()
        if not (isinstance(job_key, str) and job_key):
            raise DatasetError(f"{self.path}: job key must be a non-empty string (got {job_key!r})")
        if job_key in self._committed_jobs or any(p.key == job_key for p in self._pending):
            raise DatasetError(f"{self.path}: job {job_key!r} is already in the dataset; skip writer.done_jobs()")
        if self.full:
            raise DatasetError(
                f"{self.path}: the dataset is full ({self.max_datapoints} datapoints); "
                f"stop adding jobs once writer.full is true"
            )
        pending = self._validate(job_key, arrays, columns)
        if self.max_datapoints is not None and self._total + pending.n > self.max_datapoints:
            keep = self.max_datapoints - self._total
            pending = _Pending(
                job_key,
                {k: v[:keep] for k, v in pending.arrays.items()},
                {k: v[:keep] for k, v in pending.columns.items()},
                keep,
            )
            self._truncated = job_key
        self._pending.append(pending)
        self._pending_n += pending.n
        self._total += pending.n
        if self._pending_n >= self.shard_size or self.full:
            self._commit()

    def close(self) -> None:
        """Commit the buffered jobs and mark the dataset complete. A second call does nothing."""
        if self._closed:
            return
        self._check_usable()
        if self._pending:
            self._commit()
        self.manifest["complete"] = True
        self._guarded(self.path / MANIFEST, self._write_manifest)
        self._closed = True

    def __enter__(self) -> "DatasetWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        # on an exception the buffered jobs are dropped (never committed half-way); resume redoes them

    def _check_usable(self) -> None:
        if self._closed:
            raise DatasetError(f"{self.path}: the dataset writer is closed")
        if self._broken:
            raise DatasetError(
                f"{self.path}: the dataset writer stopped after an earlier error ({self._broken}); rerun with --resume"
            )

    def _validate(self, job: str, arrays: dict, columns: dict) -> _Pending:
        if not isinstance(arrays, dict) or set(arrays) != set(ARRAYS):
            got = sorted(arrays) if isinstance(arrays, dict) else type(arrays).__name__
            raise DatasetError(f"job {job!r}: arrays must be exactly {sorted(ARRAYS)} (got {got})")
        checked = {name: _check_array(name, arrays[name], job, self._crop_shape) for name in ARRAYS}
        n = len(checked["crops"])
        for name, arr in checked.items():
            if len(arr) != n:
                raise DatasetError(f"job {job!r}: array {name!r} has {len(arr)} rows, but 'crops' has {n}")
        if not isinstance(columns, dict):
            raise DatasetError(
                f"job {job!r}: columns must be a dict of equal-length lists (got {type(columns).__name__})"
            )
        for name in columns:
            if name in RESERVED_COLUMNS:
                raise DatasetError(f"job {job!r}: column {name!r} is reserved (the writer fills it)")
            if not (isinstance(name, str) and name.isidentifier()):
                raise DatasetError(f"job {job!r}: column name {name!r} must be an identifier")
        for name in REQUIRED_COLUMNS:
            if name not in columns:
                raise DatasetError(f"job {job!r}: column {name!r} missing (every datapoint needs one)")
        if self._column_names is not None and set(columns) != self._column_names:
            extra = sorted(set(columns) - self._column_names)
            missing = sorted(self._column_names - set(columns))
            what = f"column {extra[0]!r} is new" if extra else f"column {missing[0]!r} missing"
            raise DatasetError(
                f"job {job!r}: {what}; every job of a dataset gives the same columns "
                f"({', '.join(sorted(self._column_names))})"
            )
        known = self._columns or {}
        cols, types = {}, {}
        for name in columns:
            if name in REQUIRED_COLUMNS:
                want, why = REQUIRED_COLUMNS[name], "the dataset format needs"
            else:
                want, why = known.get(name), "earlier jobs gave"
            cols[name], types[name] = _as_column(name, columns[name], job, n, want, why)
        if n:
            if self._columns is None:
                self._columns = {k: types[k] for k in sorted(columns)}
                self.manifest["columns"] = self._columns
            if self._crop_shape is None:
                self._crop_shape = tuple(checked["crops"].shape[1:])
                self.manifest["crop_shape"] = list(self._crop_shape)
        if self._column_names is None:
            self._column_names = set(columns)
        return _Pending(job, checked, cols, n)

    def _write_error(self, path: Path, exc: OSError) -> DatasetError:
        reason = "no space left on device" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
        self._broken = f"{path}: {reason}"
        return DatasetError(
            f"{path}: cannot write ({reason}); the {self._counts['shards']} committed shards "
            f"({self._counts['datapoints']} datapoints) are intact: fix this and rerun with --resume"
        )

    def _guarded(self, path: Path, fn: Callable) -> None:
        try:
            fn()
        except OSError as exc:
            raise self._write_error(path, exc) from None

    def _commit(self) -> None:
        """Write the buffered jobs as the next shard: arrays, index, then the marker."""
        folder = self.path / SHARDS / f"{self._next_shard:05d}"
        keys = [p.key for p in self._pending]
        positives = int(sum(int(p.arrays["label"].sum()) for p in self._pending))
        current = folder
        try:
            folder.mkdir()
            _fsync_dir(folder.parent)
            files = {}
            for name, dtype in ARRAYS.items():
                current = folder / f"{name}.npy"
                item = tuple(self._crop_shape or (0, 0)) if name == "crops" else ()
                files[current.name] = _write_npy(current, dtype, item, [p.arrays[name] for p in self._pending])
            current = folder / INDEX
            files[INDEX] = _write_bytes(current, self._index_bytes())
            marker = {
                "shard": self._next_shard,
                "datapoints": self._pending_n,
                "positives": positives,
                "jobs": [[p.key, p.n] for p in self._pending],
                "truncated": self._truncated if self._truncated in keys else None,
                "columns": self._columns,
                "column_names": sorted(self._column_names or ()),
                "crop_shape": list(self._crop_shape) if self._crop_shape else None,
                "files": files,
            }
            current = folder / MARKER
            _write_marker(folder, marker)
            _fsync_dir(folder)
        except OSError as exc:
            shutil.rmtree(folder, ignore_errors=True)  # never committed: resume would delete it anyway
            raise self._write_error(current, exc) from None
        except BaseException:
            self._broken = f"interrupted while writing {folder}"  # a kill leaves the same: no marker
            raise
        self._committed_jobs.update(keys)
        c = self._counts
        c["datapoints"] += self._pending_n
        c["positives"] += positives
        c["positive_rate"] = c["positives"] / c["datapoints"] if c["datapoints"] else None
        c["shards"] += 1
        c["jobs"] += len(keys)
        self._pending, self._pending_n = [], 0
        self._next_shard += 1
        self._guarded(self.path / MANIFEST, self._write_manifest)

    def _index_bytes(self) -> bytes:
        import pandas as pd
        import pyarrow as pa
        import pyarrow.parquet as pq

        names = sorted(self._column_names or ())
        data: dict[str, np.ndarray] = {}
        for name in names:
            parts = [p.columns[name] for p in self._pending if p.n]
            typ = (self._columns or {}).get(name)
            if parts:
                data[name] = np.concatenate(parts)
            else:
                data[name] = np.empty(0, dtype=object if typ in (None, "str") else typ)
        jobs = (
            np.concatenate([np.full(p.n, p.key, dtype=object) for p in self._pending])
            if self._pending
            else np.empty(0, dtype=object)
        )
        label = np.concatenate([p.arrays["label"] for p in self._pending])
        eps = np.concatenate([p.arrays["robust_epsilon"] for p in self._pending])
        ordered = {
            "object": data.pop("object"),
            "image_id": data.pop("image_id"),
            "job": jobs,
            "label": label,
            "robust_epsilon": eps,
            **data,
        }
        schema_types = {"str": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
        fields = []
        for name, values in ordered.items():
            if name == "job":
                typ = pa.string()
            elif name == "label":
                typ = pa.uint8()
            elif name == "robust_epsilon":
                typ = pa.float32()
            else:
                typ = schema_types.get((self._columns or {}).get(name) or REQUIRED_COLUMNS.get(name, "str"))
            fields.append(pa.field(name, typ))
        table = pa.Table.from_pandas(pd.DataFrame(ordered), schema=pa.schema(fields), preserve_index=False)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        return sink.getvalue().to_pybytes()

    def _write_manifest(self) -> None:
        self.manifest["counts"] = dict(self._counts)
        text = json.dumps(self.manifest, indent=2, allow_nan=False)
        _atomic_write(self.path / MANIFEST, lambda f: f.write(text.encode()))


def _write_marker(folder: Path, marker: dict) -> None:
    """The commit marker, written last: from here on the shard exists."""
    _write_bytes(folder / MARKER, json.dumps(marker, indent=1).encode())
