"""Run directories: ``run.json`` + append-only ``attempts.jsonl`` and ``trials.jsonl``.

A trial's attempts are appended (and flushed to disk) before its trial record; a trial counts as
done only once its trial record is on disk and the attempts that record counts (``n_attempts``,
numbered 0..n-1) are all readable. A run killed at any point therefore loses at most the trials in
flight; ``--resume`` reruns exactly those, and readers ignore attempts whose trial record never
arrived (and a torn last line: a last line without its newline, from a writer that died), so
nothing is counted twice: the last record of a ``run_key`` wins, attempts are taken by its
``trial_uid``, and of attempts with the same ``trial_uid`` and ``attempt`` the last wins.

Damage is never read past silently. Every line but a torn last one must be a JSON object with the fields readers
need (``run_key``, ``trial_uid``, ``n_attempts`` in trials.jsonl; ``trial_uid``, ``attempt`` in
attempts.jsonl): a line that is not (NUL bytes a crash left, bytes that are not UTF-8, invalid
JSON, a JSON array or string, a missing field or one of the wrong type) raises ``ResultsError``
naming the file, the line and what is wrong, before ``--resume`` changes anything. A trial whose
record is on disk but whose attempts are not all readable (e.g. its last attempt was the torn last
line of attempts.jsonl) is logged as a warning (logger ``benchbin.results``, naming the file, the
trial and the attempts missing) and counts as not done: ``load_run`` leaves it out and ``--resume``
runs it again; its old attempts stay in the file, superseded by the rerun's new record and uid.
Nothing on disk is rewritten: besides appending, the only change to an existing file is
``--resume`` cutting off a torn last line.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

from ..cache import atomic_write_text
from ..errors import ResultsError
from .resume import resume_mismatch

RUN_FORMAT = 1

log = logging.getLogger("benchbin.results")

# the fields every reader of a record needs, and their types (a bool is no count)
_FIELDS = {
    "trials.jsonl": (("run_key", str), ("trial_uid", str), ("n_attempts", int)),
    "attempts.jsonl": (("trial_uid", str), ("attempt", int)),
}
_TYPE_NAMES = {str: "a string", int: "an integer"}
_DAMAGED = "repair that line, or move it out of the file (its trial is then rerun by --resume)"


def _shown(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _parse_line(path: Path, n: int, line: bytes, fields) -> dict:
    """One line of a record file as a dict, or ResultsError naming ``path``, line ``n`` and what is wrong."""
    if b"\x00" in line:
        raise ResultsError(
            f"{path}: line {n} is damaged: it holds NUL bytes (what a crash can leave in a file); {_DAMAGED}"
        )
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ResultsError(
            f"{path}: line {n} is damaged: not UTF-8 text ({exc.reason} at byte {exc.start}); {_DAMAGED}"
        ) from None
    try:
        rec = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{path}: line {n} is not valid JSON ({exc.msg}); {_DAMAGED}") from None
    except ValueError as exc:  # e.g. an integer past Python's digit limit
        raise ResultsError(f"{path}: line {n} is not a readable record ({exc}); {_DAMAGED}") from None
    if not isinstance(rec, dict):
        raise ResultsError(
            f"{path}: line {n} is not a JSON object (got the {type(rec).__name__} {_shown(rec)}); {_DAMAGED}"
        )
    for key, kind in fields:
        if key not in rec:
            raise ResultsError(
                f"{path}: line {n}: field {key!r} is missing (a record of {path.name} needs "
                f"{', '.join(k for k, _ in fields)}); {_DAMAGED}"
            )
        value = rec[key]
        if not isinstance(value, kind) or isinstance(value, bool) or (kind is int and value < 0):
            what = _TYPE_NAMES[kind] + (" >= 0" if kind is int else "")
            raise ResultsError(f"{path}: line {n}: field {key!r} must be {what} (got {_shown(value)}); {_DAMAGED}")
    return rec


def _read_records(path: Path) -> tuple[list[dict], bool]:
    """The records of ``path`` (none when it does not exist) and whether its last line is torn. A
    published run (``benchbin reproduce --publish``) holds ``X.jsonl.gz`` instead of ``X.jsonl``."""
    packed = path.with_name(path.name + ".gz")
    if not path.exists() and not packed.exists():
        return [], False
    fields = _FIELDS.get(path.name, ())
    if path.exists():
        data = path.read_bytes()
    else:
        import gzip

        try:
            data = gzip.decompress(packed.read_bytes())
        except (OSError, EOFError) as exc:
            raise ResultsError(f"{packed}: not a readable gzip file ({exc}); {_DAMAGED}") from None
        path = packed
    lines = data.split(b"\n")
    torn = bool(lines) and lines[-1] != b""
    if torn:
        lines = lines[:-1]  # torn last line from a killed writer: not a record
    rows = [_parse_line(path, n, line, fields) for n, line in enumerate(lines, 1) if line.strip()]
    return rows, torn


def _read_jsonl(path: Path) -> list[dict]:
    """Every record of ``path`` in file order (a torn last line left out); ResultsError on damage."""
    return _read_records(path)[0]


def _listed(count: int, what: str, numbers: list[int]) -> str:
    shown = ", ".join(map(str, numbers)) + (", ..." if count > len(numbers) else "")
    return f"{count} attempt{'s' if count != 1 else ''} {what} (attempt{'s' if len(numbers) > 1 else ''} {shown})"


def _attempts_off(n: int, got: set[int]) -> str:
    """What differs between attempts 0..n-1 and the attempt numbers ``got``, a few numbers shown."""
    n_missing = n - sum(1 for i in got if i < n)
    missing = []
    for i in range(n):
        if len(missing) == 8 or len(missing) == n_missing:
            break
        if i not in got:
            missing.append(i)
    extra = sorted(i for i in got if i >= n)
    parts = []
    if n_missing:
        parts.append(_listed(n_missing, "missing", missing))
    if extra:
        parts.append(_listed(len(extra), "more than it counts", extra[:8]))
    return "; ".join(parts)


def _read_run(path: Path, warn: bool = True) -> tuple[list[dict], list[dict]]:
    """(the trials that are done, their attempts): the last record of each run_key, kept only when
    its attempts 0..n_attempts-1 are all readable, each once; ``warn``: log each other one."""
    trials = _read_jsonl(path / "trials.jsonl")
    attempts, torn = _read_records(path / "attempts.jsonl")
    # the last record of a trial wins (more than one after a rerun of a trial that was not done)
    by_key = {t["run_key"]: t for t in trials}
    uids = {t["trial_uid"] for t in by_key.values()}
    by_attempt: dict[tuple[str, int], dict] = {}
    for a in attempts:
        if a["trial_uid"] in uids:
            k = (a["trial_uid"], a["attempt"])
            by_attempt.pop(k, None)  # the same attempt written again (a trial resumed from its journal): last wins
            by_attempt[k] = a
    have: dict[str, set[int]] = {}
    for uid, i in by_attempt:
        have.setdefault(uid, set()).add(i)
    done, bad = [], set()
    for key, t in by_key.items():
        n, got = t["n_attempts"], have.get(t["trial_uid"], set())
        if len(got) == n and all(i < n for i in got):
            done.append(t)
            continue
        bad.add(t["trial_uid"])
        if warn:
            log.warning(
                "%s: trial %s (trial_uid %s): its record in trials.jsonl counts %d attempt(s), %d are "
                "readable: %s%s; the trial counts as not done: reports leave it out and --resume runs "
                "it again",
                path / "attempts.jsonl",
                key,
                t["trial_uid"],
                n,
                len(got),
                _attempts_off(n, got),
                " (the last line of attempts.jsonl is torn)" if torn else "",
            )
    kept = [a for a in by_attempt.values() if a["trial_uid"] not in bad]
    return done, kept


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
    def open_for_resume(cls, path: Path, resolved: dict) -> "RunStore":
        """The run in ``path``, to finish with the protocol ``resolved`` (benchbin/protocol/resolve.py):
        refused, naming the first differing key, unless the run was made with the same resolved
        protocol."""
        path = Path(path)
        meta = read_meta(path)
        problem = resume_mismatch(meta, resolved)
        if problem:
            raise ResultsError(f"{path / 'run.json'}: --resume {problem}")
        _read_run(path, warn=False)  # damage raises before anything is changed (completed() warns)
        for name in ("attempts.jsonl", "trials.jsonl"):
            _truncate_torn_line(path / name)
        return cls(path, meta)

    def update_meta(self, key: str, value) -> None:
        """Set one key of run.json (rewritten atomically: a kill leaves the old or the new file)."""
        self.meta[key] = value
        atomic_write_text(self.path / "run.json", json.dumps(self.meta, indent=2, default=str))

    def completed(self) -> set[str]:
        """The run_keys of the trials that are done (record and every attempt readable)."""
        return {t["run_key"] for t in _read_run(self.path)[0]}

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
    if not Path(path).exists():
        raise ResultsError(f"{path}: no such folder")
    if not Path(path).is_dir():
        raise ResultsError(f"{path}: not a folder (a run is a folder holding run.json)")
    if not f.exists():
        raise ResultsError(f"{path}: not a run directory (no run.json)")
    try:
        return json.loads(f.read_text())
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{f}: corrupt ({exc.msg})") from None


def load_run(path: str | Path) -> RunData:
    """The done trials of a run and their attempts (see the module docstring). Raises ResultsError
    for a folder without run.json or a damaged record file; warns about trials that are not done."""
    path = Path(path)
    meta = read_meta(path)
    trials, attempts = _read_run(path)
    return RunData(path, meta, trials, attempts)
