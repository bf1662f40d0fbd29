"""Where a run's replays live: ``RUN_DIR/replays/<condition>~<trial>~<policy>.rrd``.

The trial key ``condition/trial/policy`` becomes the file name with ``~`` between its parts
(condition names and trial numbers hold no ``~``; the policy label is percent-quoted, so any label
maps to one flat, reversible name inside the folder).
"""

from __future__ import annotations

from pathlib import Path
from urllib.parse import quote, unquote

from ..errors import ReplayError

REPLAY_DIR = "replays"
SUFFIX = ".rrd"


def replay_name(key: str) -> str:
    condition, trial, policy = key.split("/", 2)
    return f"{condition}~{trial}~{quote(policy, safe='')}{SUFFIX}"


def key_of(name: str) -> str | None:
    """The trial key of a replay file name (None for other files)."""
    if not name.endswith(SUFFIX):
        return None
    parts = name[: -len(SUFFIX)].split("~", 2)
    if len(parts) != 3 or not parts[1].isdigit():
        return None
    return f"{parts[0]}/{parts[1]}/{unquote(parts[2])}"


def replay_path(run_dir: str | Path, key: str) -> Path:
    return Path(run_dir) / REPLAY_DIR / replay_name(key)


def recorded_keys(run_dir: str | Path) -> list[str]:
    """Keys of the trials with a finished replay, sorted."""
    folder = Path(run_dir) / REPLAY_DIR
    if not folder.is_dir():
        return []
    return sorted(k for k in (key_of(p.name) for p in folder.iterdir() if p.is_file()) if k is not None)


def find_replay(run_dir: str | Path, key: str) -> Path:
    """The replay file of trial ``key``; a ReplayError naming the run folder and the recorded
    trials when there is none."""
    run_dir = Path(run_dir)
    if not (run_dir / "run.json").is_file():
        raise ReplayError(f"{run_dir}: not a run directory (no run.json)")
    if key.count("/") >= 2:
        path = replay_path(run_dir, key)
        if path.is_file():
            return path
    known = recorded_keys(run_dir)
    if not known:
        raise ReplayError(
            f"{run_dir}: no replays recorded in this run (run it with --record, or set 'record: true' in the protocol)"
        )
    shown = ", ".join(known[:20]) + (f", ... ({len(known)} in all)" if len(known) > 20 else "")
    raise ReplayError(f"{run_dir}: no replay of trial {key!r}; recorded trials: {shown}")
