"""Run directories: ``run.json`` + append-only ``attempts.jsonl`` and ``trials.jsonl``.

A trial's attempts are appended (and flushed to disk) before its trial record; a trial counts as
done only once its trial record is on disk. A run killed at any point therefore loses at most the
trials in flight; ``--resume`` reruns exactly those, and readers ignore attempts whose trial record
never arrived (and a torn last line), so nothing is counted twice.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..cache import atomic_write_text
from ..errors import ResultsError

RUN_FORMAT = 1


def _read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        return []
    rows = []
    with path.open("rb") as f:
        data = f.read()
    lines = data.split(b"\n")
    if lines and lines[-1] != b"":
        lines = lines[:-1]  # torn last line from a killed writer: not a record
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as exc:
            raise ResultsError(f"{path}: line {n} is not valid JSON ({exc.msg})") from None
    return rows


def _truncate_torn_line(path: Path) -> None:
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        keep = data.rfind(b"\n") + 1
        with path.open("r+b") as f:
            f.truncate(keep)


@dataclass
class RunData:
    path: Path
    meta: dict
    trials: list[dict]
    attempts: list[dict]


class RunStore:
    def __init__(self, path: Path, meta: dict):
        self.path = Path(path)
        self.meta = meta
        self._attempts = (self.path / "attempts.jsonl").open("ab")
        self._trials = (self.path / "trials.jsonl").open("ab")

    @classmethod
    def create(cls, path: Path, meta: dict) -> "RunStore":
        path = Path(path)
        if (path / "run.json").exists():
            raise ResultsError(f"{path} already holds a run; pass --resume to finish it, or choose another --out")
        path.mkdir(parents=True, exist_ok=True)
        meta = {"format": RUN_FORMAT, **meta}
        atomic_write_text(path / "run.json", json.dumps(meta, indent=2, default=str))
        return cls(path, meta)

    @classmethod
    def open_for_resume(cls, path: Path, protocol_hash: str) -> "RunStore":
        path = Path(path)
        meta = read_meta(path)
        if meta.get("protocol_hash") != protocol_hash:
            raise ResultsError(
                f"{path}: --resume with a different protocol (hash {protocol_hash} vs the run's "
                f"{meta.get('protocol_hash')}); resume with the same file and --set values"
            )
        for name in ("attempts.jsonl", "trials.jsonl"):
            _truncate_torn_line(path / name)
        return cls(path, meta)

    def update_meta(self, key: str, value) -> None:
        """Set one key of run.json (rewritten atomically: a kill leaves the old or the new file)."""
        self.meta[key] = value
        atomic_write_text(self.path / "run.json", json.dumps(self.meta, indent=2, default=str))

    def completed(self) -> set[str]:
        return {t["run_key"] for t in _read_jsonl(self.path / "trials.jsonl")}

    def append(self, trial: dict, attempts: list[dict]) -> None:
        if attempts:
            self._attempts.write(b"".join(json.dumps(a, default=float).encode() + b"\n" for a in attempts))
            self._attempts.flush()
            os.fsync(self._attempts.fileno())
        self._trials.write(json.dumps(trial, default=float).encode() + b"\n")
        self._trials.flush()
        os.fsync(self._trials.fileno())

    def close(self) -> None:
        self._attempts.close()
        self._trials.close()


def read_meta(path: Path) -> dict:
    f = Path(path) / "run.json"
    if not f.exists():
        raise ResultsError(f"{path}: not a run directory (no run.json)")
    try:
        return json.loads(f.read_text())
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{f}: corrupt ({exc.msg})") from None


def load_run(path: str | Path) -> RunData:
    path = Path(path)
    meta = read_meta(path)
    trials = _read_jsonl(path / "trials.jsonl")
    # the last record of a trial wins (never more than one unless a file was edited by hand)
    by_key = {t["run_key"]: t for t in trials}
    uids = {t["trial_uid"] for t in by_key.values()}
    attempts = [a for a in _read_jsonl(path / "attempts.jsonl") if a["trial_uid"] in uids]
    return RunData(path, meta, list(by_key.values()), attempts)
