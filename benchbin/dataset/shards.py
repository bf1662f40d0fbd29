"""The committed shards of a dataset folder: each one as its commit marker describes it (checked
against the files beside it), the scan of the shards folder, and the counts they add up to."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DatasetError
from .layout import ARRAYS, INDEX, MARKER, SHARDS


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
