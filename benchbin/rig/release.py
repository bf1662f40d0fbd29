"""``benchbin rig release``: the operator ends the cell's current trial from the cell's machine.

The command works through the server's state folder, not the network, so only someone at the cell
(with access to that folder) can release a trial:

- While a server runs on that folder (it holds ``server.lock``), the command writes
  ``release.json``. The server picks it up within a fraction of a second, ends the trial, logs it
  in its journal as ``{"op": "end_trial", "by": "operator", ...}``, and answers in
  ``release.answer.json``.
- With no server running, the command appends that record to the journal itself.
"""

from __future__ import annotations

import fcntl
import getpass
import json
import os
import time
from pathlib import Path

from ..cache import atomic_write_text
from ..errors import InputError
from .state import LOCK_FILE, STATE_FILE, StateLog

REQUEST_FILE = "release.json"
ANSWER_FILE = "release.answer.json"


def _who() -> str:
    try:
        return getpass.getuser()
    except Exception:  # no user name in this environment: the uid still says who
        return f"uid {os.getuid()}"


def server_running(folder: Path) -> bool:
    """Whether a server holds the folder's lock now."""
    lock = folder / LOCK_FILE
    if not lock.exists():
        return False
    with open(lock, "a+") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        return False


def request_release(folder: str | Path, reason: str, wait_s: float = 10.0) -> dict:
    """Release the current trial of the server whose state is in ``folder``; the answer dict says
    which trial ended (``released``: None when there was none to release)."""
    folder = Path(folder)
    if not (folder / STATE_FILE).exists():
        raise InputError(f"--state-dir {folder}: no rig server journal ({STATE_FILE}) there")
    doc = {"reason": reason, "by": _who(), "time": round(time.time(), 3)}
    if not server_running(folder):
        return release_offline(folder, doc)
    answer = folder / ANSWER_FILE
    answer.unlink(missing_ok=True)
    atomic_write_text(folder / REQUEST_FILE, json.dumps(doc))
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if answer.exists():
            try:
                out = json.loads(answer.read_text())
            except (OSError, json.JSONDecodeError):
                time.sleep(0.05)  # being written
                continue
            answer.unlink(missing_ok=True)
            return out
        time.sleep(0.05)
    (folder / REQUEST_FILE).unlink(missing_ok=True)
    raise InputError(f"--state-dir {folder}: the rig server holding it did not answer the release within {wait_s:g} s")


def take_request(folder: Path) -> dict | None:
    """The pending release request of ``folder`` (removed), or None."""
    path = folder / REQUEST_FILE
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        doc = None
    path.unlink(missing_ok=True)
    if not isinstance(doc, dict):
        return {"reason": "(unreadable release request)", "by": "?"}
    return {"reason": str(doc.get("reason", ""))[:256], "by": str(doc.get("by", "?"))[:64]}


def answer(folder: Path, doc: dict) -> None:
    atomic_write_text(folder / ANSWER_FILE, json.dumps(doc))


def poll(service) -> None:
    """Carry out a pending release of ``service``'s state folder (the server calls this between
    requests)."""
    doc = take_request(service.state.folder)
    if doc is not None:
        answer(service.state.folder, service.release(doc["by"], doc["reason"]))


def release_offline(folder, doc: dict) -> dict:
    """With no server running: the end_trial record appended to the journal."""
    state = StateLog(folder)
    try:
        trial = ended = None
        for rec in state.records:
            if rec.get("op") == "reset":
                trial, ended = rec["request"], None
            elif rec.get("op") == "end_trial" and trial is not None and rec.get("trial_uid") == trial["trial_uid"]:
                ended = rec
        if trial is None or ended is not None:
            return {"released": None, "message": "no trial holds the cell"}
        reason = f"{doc['reason']} ({doc['by']})" if doc.get("reason") else f"released by {doc['by']}"
        state.append({"op": "end_trial", "trial_uid": trial["trial_uid"], "by": "operator", "reason": reason})
        return {
            "released": {"uid": trial["trial_uid"], "key": trial["trial_key"]},
            "ended": {"by": "operator", "reason": reason},
        }
    finally:
        state.close()
