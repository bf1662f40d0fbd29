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
import json
import shutil
from pathlib import Path
from typing import Callable

import numpy as np

from ..cache import atomic_write
from ..errors import DatasetError
from ..results.resume import resume_mismatch
from .index_table import index_bytes
from .job_check import PendingJob, check_job
from .layout import ARRAYS, FORMAT, INDEX, MANIFEST, MARKER, REQUIRED_COLUMNS, RESERVED_COLUMNS, SHARDS, read_manifest
from .shard_files import fsync_dir, write_bytes, write_npy
from .shards import Shard, counts_of, scan_shards

# the names of the format, its manifest and its shards, importable from here as before the split
__all__ = [
    "ARRAYS",
    "FORMAT",
    "INDEX",
    "MANIFEST",
    "MARKER",
    "REQUIRED_COLUMNS",
    "RESERVED_COLUMNS",
    "SHARDS",
    "DatasetWriter",
    "Shard",
    "counts_of",
    "read_manifest",
    "scan_shards",
]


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
        self._pending: list[PendingJob] = []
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
            fsync_dir(path)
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
            pending = PendingJob(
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

    def _validate(self, job: str, arrays: dict, columns: dict) -> PendingJob:
        pending, types = check_job(job, arrays, columns, self._crop_shape, self._column_names, self._columns)
        if pending.n:
            if self._columns is None:
                self._columns = {k: types[k] for k in sorted(columns)}
                self.manifest["columns"] = self._columns
            if self._crop_shape is None:
                self._crop_shape = tuple(pending.arrays["crops"].shape[1:])
                self.manifest["crop_shape"] = list(self._crop_shape)
        if self._column_names is None:
            self._column_names = set(columns)
        return pending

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
            fsync_dir(folder.parent)
            files = {}
            for name, dtype in ARRAYS.items():
                current = folder / f"{name}.npy"
                item = tuple(self._crop_shape or (0, 0)) if name == "crops" else ()
                files[current.name] = write_npy(current, dtype, item, [p.arrays[name] for p in self._pending])
            current = folder / INDEX
            files[INDEX] = write_bytes(current, index_bytes(self._pending, self._column_names, self._columns))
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
            fsync_dir(folder)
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

    def _write_manifest(self) -> None:
        self.manifest["counts"] = dict(self._counts)
        text = json.dumps(self.manifest, indent=2, allow_nan=False)
        atomic_write(self.path / MANIFEST, lambda f: f.write(text.encode()))


def _write_marker(folder: Path, marker: dict) -> None:
    """The commit marker, written last: from here on the shard exists."""
    write_bytes(folder / MARKER, json.dumps(marker, indent=1).encode())
