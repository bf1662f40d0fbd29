"""Attempt journals: ``RUN_DIR/journal/<condition>~<trial>~<policy>.jsonl``, one per trial of a
backend whose attempts cannot be redone (a physical rig: a pick that happened happened).

The run store writes a trial's attempts when the trial ends; a robot cannot wait that long. Its
backend opens a journal when the trial starts, and every attempt goes to disk (fsync'd) as it
happens:

    {"kind": "start", "trial_uid": u, "run_key": k}              before the heap is asked for
    {"kind": "resetting", "request_id": r}                        the reset's id, before it is sent (a
                                                                  resumed trial retries it with this id)
    {"kind": "reset", "n0": n, "lease": L}                        the heap the rig confirmed, the trial's lease
    {"kind": "intent", "attempt": i, "execute_id": e, ...}        before the grasp is sent
    {"kind": "done", "record": {AttemptRecord}, "policy_state": s} after its outcome came back
    {"kind": "abandoned", "attempt": i, "why": ...}               an intent the rig never received
    {"kind": "ending"}                                            the trial's record is made; the rig is told

``policy_state`` (in intents and done records) is the policy's random state after it planned that
attempt (``Policy.random_state``): a resumed trial restores the last one, so its next plan draws
what an uninterrupted trial's would. The lease lets a resumed run continue its own trial on the
rig; it holds the cell for that trial only, and only until the trial ends.

A trial interrupted anywhere leaves its journal; ``--resume`` reopens it, settles an open intent
by asking the rig what came of that execute id (so a pick is counted once, never lost, never
repeated), and continues at the next attempt with the same trial uid. The trial's record and its
attempts still reach ``attempts.jsonl``/``trials.jsonl`` only when it ends; the journal stays as
the audit trail. Readers of a run ignore it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from urllib.parse import quote

from ..errors import ResultsError
from ..types import AttemptRecord, Outcome

JOURNAL_DIR = "journal"


def journal_path(run_dir: str | Path, key: str) -> Path:
    condition, trial, policy = key.split("/", 2)
    return Path(run_dir) / JOURNAL_DIR / f"{condition}~{trial}~{quote(policy, safe='')}.jsonl"


class AttemptJournal:
    def __init__(self, path: Path, job, uid: str):
        self.path, self.job, self.uid = path, job, uid
        self.n0: int | None = None
        self.attempts: list[AttemptRecord] = []
        self.pending: dict | None = None  # the open intent (on disk once it has an execute_id)
        self.lease: str | None = None
        self.reset_request_id: str | None = None
        self.ending = False  # the trial's record was made before the run stopped
        self.policy_state: dict | None = None  # the policy's random state after the last recorded plan
        self.resumed = False
        self._f = None

    @classmethod
    def open(cls, run_dir: str | Path, job, uid: str) -> "AttemptJournal":
        """The journal of ``job`` in ``run_dir``: read back when it exists (a resumed trial keeps
        its uid, heap size and attempts), else started with ``uid``."""
        path = journal_path(run_dir, job.key)
        j = cls(path, job, uid)
        if path.exists():
            j._load()
        path.parent.mkdir(parents=True, exist_ok=True)
        j._f = open(path, "ab")
        if not j.resumed:
            j._write({"kind": "start", "trial_uid": uid, "run_key": job.key})
        return j

    def _load(self) -> None:
        data = self.path.read_bytes()
        keep = data.rfind(b"\n") + 1
        if keep < len(data):  # torn last line: the process died writing it, so it never took effect
            with open(self.path, "r+b") as f:
                f.truncate(keep)
        for n, line in enumerate(data[:keep].split(b"\n"), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                self._apply(rec)
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
                raise ResultsError(
                    f"{self.path}: line {n} is not a journal record ({exc}); the trial cannot be "
                    "resumed safely (move the file away to start the trial over)"
                ) from None

    def _apply(self, rec: dict) -> None:
        kind = rec["kind"]
        if kind == "start":
            if rec["run_key"] != self.job.key:
                raise ValueError(f"it belongs to trial {rec['run_key']}, not {self.job.key}")
            self.uid, self.resumed = rec["trial_uid"], True
        elif kind == "resetting":
            self.reset_request_id = str(rec["request_id"])
        elif kind == "ending":
            self.ending = True
        elif kind == "reset":
            self.n0 = int(rec["n0"])
            self.lease = rec.get("lease")
        elif kind == "intent":
            if rec["attempt"] != len(self.attempts):
                raise ValueError(f"intent for attempt {rec['attempt']} after {len(self.attempts)} attempts")
            self.pending = rec
        elif kind == "done":
            r = AttemptRecord(**rec["record"])
            if r.attempt != len(self.attempts):
                raise ValueError(f"attempt {r.attempt} recorded after {len(self.attempts)} attempts")
            self.attempts.append(r)
            self.pending = None
            if rec.get("policy_state") is not None:
                self.policy_state = rec["policy_state"]
        elif kind == "abandoned":
            self.pending = None
        else:
            raise ValueError(f"unknown kind {kind!r}")

    def _write(self, rec: dict) -> None:
        """One fsync'd line; after ``close`` (a trial that ended as an error dropped its backend
        before its ending record) the file is opened for that line alone."""
        if self._f is None:
            with open(self.path, "ab") as f:
                f.write(json.dumps(rec, default=float).encode() + b"\n")
                f.flush()
                os.fsync(f.fileno())
            return
        self._f.write(json.dumps(rec, default=float).encode() + b"\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    # -- what a trial writes ----------------------------------------------------------------------
    def executed_ids(self) -> list[str]:
        """Execute ids of the recorded attempts the rig carried out, in order."""
        return [a.info["rig"]["execute_id"] for a in self.attempts if isinstance(a.info.get("rig"), dict)]

    def resetting(self, request_id: str) -> None:
        self.reset_request_id = request_id
        self._write({"kind": "resetting", "request_id": request_id})

    def ended(self) -> None:
        """The trial's record is made."""
        self.ending = True
        self._write({"kind": "ending"})

    def started(self, n0: int, lease: str | None = None) -> None:
        self.n0, self.lease = int(n0), lease
        self._write({"kind": "reset", "n0": self.n0, "lease": lease})

    def intend(
        self, attempt: int, plan, plan_time_s: float, objects_before: int, policy_state: dict | None = None
    ) -> None:
        """The attempt about to be executed (kept in memory until the backend sends it)."""
        if attempt != len(self.attempts):
            raise ResultsError(f"{self.path}: attempt {attempt} intended after {len(self.attempts)} attempts")
        self.pending = {
            "kind": "intent",
            "attempt": attempt,
            "plan": plan.to_dict(),
            "q": float(plan.q),
            "plan_time_s": plan_time_s,
            "objects_before": int(objects_before),
            "policy_state": policy_state,
        }

    def sent(self, execute_id: str, request: dict) -> None:
        """On disk before the request leaves: the attempt, its execute id and what was asked."""
        if self.pending is None:
            raise ResultsError(f"{self.path}: an execute without an intended attempt")
        self.pending = {**self.pending, "execute_id": execute_id, "request": request}
        self._write(self.pending)

    def record(self, rec: AttemptRecord, policy_state: dict | None = None) -> None:
        if rec.attempt != len(self.attempts):
            raise ResultsError(f"{self.path}: attempt {rec.attempt} recorded after {len(self.attempts)} attempts")
        if policy_state is None and self.pending is not None:
            policy_state = self.pending.get("policy_state")
        self._write({"kind": "done", "record": rec.to_dict(), "policy_state": policy_state})
        self.attempts.append(rec)
        self.pending = None
        if policy_state is not None:
            self.policy_state = policy_state

    def complete_pending(self, outcome: Outcome, objects_after: int, exec_time_s: float) -> AttemptRecord:
        """The open intent's attempt with the outcome the rig stored for it (a resumed trial)."""
        p, job = self.pending, self.job
        rec = AttemptRecord(
            job.key,
            self.uid,
            job.condition,
            job.trial,
            job.policy,
            p["attempt"],
            p["plan"],
            p["q"],
            p["plan_time_s"],
            bool(outcome.success),
            outcome.reason,
            outcome.n_lifted,
            p["objects_before"],
            int(objects_after),
            float(exec_time_s),
            None,
            {**outcome.info, **({"lifted": outcome.lifted} if outcome.lifted else {})},
        )
        self.record(rec)
        return rec

    def abandon(self, why: str) -> None:
        self._write({"kind": "abandoned", "attempt": self.pending["attempt"], "why": why})
        self.pending = None

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None
