"""Checking one job of datapoints before the writer buffers it: its arrays (crops, depth, robust
epsilon, label) and its index columns, against each other and against the jobs written before."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DatasetError
from .layout import ARRAYS, REQUIRED_COLUMNS, RESERVED_COLUMNS


@dataclass
class PendingJob:
    """A checked job, as the writer buffers it until a shard is committed."""

    key: str
    arrays: dict[str, np.ndarray]
    columns: dict[str, np.ndarray]
    n: int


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


def check_job(
    job: str,
    arrays: dict,
    columns: dict,
    crop_shape: tuple | None,
    column_names: set[str] | None,
    known_columns: dict[str, str] | None,
) -> tuple[PendingJob, dict[str, str]]:
    """The checked job and its columns' stored types. ``crop_shape``, ``column_names`` and
    ``known_columns`` are what the jobs before it fixed (None: not yet fixed)."""
    if not isinstance(arrays, dict) or set(arrays) != set(ARRAYS):
        got = sorted(arrays) if isinstance(arrays, dict) else type(arrays).__name__
        raise DatasetError(f"job {job!r}: arrays must be exactly {sorted(ARRAYS)} (got {got})")
    checked = {name: _check_array(name, arrays[name], job, crop_shape) for name in ARRAYS}
    n = len(checked["crops"])
    for name, arr in checked.items():
        if len(arr) != n:
            raise DatasetError(f"job {job!r}: array {name!r} has {len(arr)} rows, but 'crops' has {n}")
    if not isinstance(columns, dict):
        raise DatasetError(f"job {job!r}: columns must be a dict of equal-length lists (got {type(columns).__name__})")
    for name in columns:
        if name in RESERVED_COLUMNS:
            raise DatasetError(f"job {job!r}: column {name!r} is reserved (the writer fills it)")
        if not (isinstance(name, str) and name.isidentifier()):
            raise DatasetError(f"job {job!r}: column name {name!r} must be an identifier")
    for name in REQUIRED_COLUMNS:
        if name not in columns:
            raise DatasetError(f"job {job!r}: column {name!r} missing (every datapoint needs one)")
    if column_names is not None and set(columns) != column_names:
        extra = sorted(set(columns) - column_names)
        missing = sorted(column_names - set(columns))
        what = f"column {extra[0]!r} is new" if extra else f"column {missing[0]!r} missing"
        raise DatasetError(
            f"job {job!r}: {what}; every job of a dataset gives the same columns ({', '.join(sorted(column_names))})"
        )
    known = known_columns or {}
    cols, types = {}, {}
    for name in columns:
        if name in REQUIRED_COLUMNS:
            want, why = REQUIRED_COLUMNS[name], "the dataset format needs"
        else:
            want, why = known.get(name), "earlier jobs gave"
        cols[name], types[name] = _as_column(name, columns[name], job, n, want, why)
    return PendingJob(job, checked, cols, n), types
