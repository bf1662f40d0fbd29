"""The rig server's own journal: ``STATE_DIR/state.jsonl``, one fsync'd JSON line per step (mode
600: it holds the trials' leases).

    {"op": "server",  "protocol": 2}                                       the first line: its wire protocol
    {"op": "reset",   "request": {...}, "n_objects": n, "info": {...},
                      "lease": L}                                          a trial started, owned by lease L
    {"op": "end_trial", "trial_uid": u, "by": b, "reason": r}              it ended (by client, operator,
                                                                           next_trial or expired)
    {"op": "stop"}                                                         halted by POST /v2/stop
    {"op": "observe", "trial_uid": u, "seq": k}                            a capture was served
    {"op": "begin",   "request": {...}}                                    an execute is about to move
    {"op": "end",     "id": i, "status": s, "answer": {...}}               ...and what came of it
    {"op": "refused", "id": i, "status": s, "answer": {...},
                      "request": {...}}                                    an execute refused unmoved

A restarted server reads it back: the current trial, the answer to every execute id it has seen
(a repeated id is answered from here, never executed twice), and any execute that began but
never ended (the driver's ``recover`` settles it). One server per folder (a lock file says so).
"""

from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path

from ..errors import InputError

STATE_FILE = "state.jsonl"
LOCK_FILE = "server.lock"


class StateLog:
    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self._lock = open(self.folder / LOCK_FILE, "a+")
        except OSError as exc:
            raise InputError(f"--state-dir {self.folder}: cannot use it ({exc.strerror or exc})") from None
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise InputError(
                f"--state-dir {self.folder}: another rig server is using it (give each server its own --state-dir)"
            ) from None
        self.path = self.folder / STATE_FILE
        self.records = self._read()
        self._f = open(self.path, "ab")
        os.chmod(self.path, 0o600)

    def _read(self) -> list[dict]:
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        keep = data.rfind(b"\n") + 1
        if keep < len(data):  # a torn last line from a killed server: not a record
            with open(self.path, "r+b") as f:
                f.truncate(keep)
        out = []
        for n, line in enumerate(data[:keep].split(b"\n"), 1):
            if line.strip():
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError as exc:
                    raise InputError(
                        f"{self.path}: line {n} is not valid JSON ({exc.msg}); the server's journal is damaged"
                    ) from None
        return out

    def append(self, record: dict) -> None:
        line = json.dumps({**record, "time": round(time.time(), 3)}, separators=(",", ":")).encode() + b"\n"
        self._f.write(line)
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()
        self._lock.close()
