"""Reading the rig server's journal (``state.py``) back after a restart: the trial on the cell,
the answer to every execute id seen, and the executes that began but never ended.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from .cell_trial import CellTrial
from .driver import GraspCommand, TrialStart
from ..cell.messages import PROTOCOL_VERSION, ExecuteRequest, ResetRequest


@dataclass
class JournalReplay:
    trial: CellTrial | None = None
    answers: dict[str, tuple[int, dict]] = field(default_factory=dict)  # execute id -> (status, answer)
    requests: dict[str, dict] = field(default_factory=dict)  # execute id -> the request stored under it
    begun: dict[str, ExecuteRequest] = field(default_factory=dict)  # began, never ended


def check_journal_head(path: Path, records: list[dict]) -> None:
    """InputError unless the journal's first record is a server of this wire protocol."""
    head = records[0]
    if head.get("op") != "server" or head.get("protocol") != PROTOCOL_VERSION:
        raise InputError(
            f"{path}: this journal was written by a rig server of another wire protocol "
            f"(its first record is {head.get('op')!r}, protocol {head.get('protocol')!r}; this server "
            f"speaks {PROTOCOL_VERSION}): finish its trial with that benchbin, or start with --fresh"
        )


def replay_journal(records: list[dict], lease_idle_s: float) -> JournalReplay:
    """The state the records after the head leave behind (a "stop" is not restored: restarting the
    server is the operator's word that the cell is safe)."""
    r = JournalReplay()
    for rec in records[1:]:
        op = rec.get("op")
        t = r.trial
        if op == "reset":
            req = ResetRequest.model_validate(rec["request"])
            answer = {
                "trial_uid": req.trial_uid,
                "n_objects": rec["n_objects"],
                "info": rec.get("info", {}),
                "lease": rec["lease"],
            }
            r.trial = CellTrial(TrialStart.from_request(req), answer, req.request_id, rec["lease"], lease_idle_s)
        elif op == "end_trial" and t is not None and rec["trial_uid"] == t.start.uid:
            t.ended = {"by": rec["by"], "reason": rec.get("reason", "")}
        elif op == "observe" and t is not None and rec["trial_uid"] == t.start.uid:
            t.last_seq = rec["seq"]
            t.ops.append(("observe", rec["seq"]))
        elif op == "begin":
            req = ExecuteRequest.model_validate(rec["request"])
            r.begun[req.id] = req
            r.requests[req.id] = rec["request"]
            if t is not None and req.trial_uid == t.start.uid:
                t.attempts[req.attempt] = req.id
        elif op in ("end", "refused"):
            r.answers[rec["id"]] = (rec["status"], rec["answer"])
            if op == "refused":
                r.requests[rec["id"]] = rec["request"]
                if t is not None and rec["request"]["trial_uid"] == t.start.uid:
                    t.attempts[rec["request"]["attempt"]] = rec["id"]
            req = r.begun.pop(rec["id"], None)
            if (
                op == "end"
                and rec["status"] == 200
                and req is not None
                and t is not None
                and req.trial_uid == t.start.uid
            ):
                t.executed.append(req.id)
                t.n_objects = rec["answer"]["n_objects"]
                t.ops.append(("execute", GraspCommand.from_request(req), rec["answer"]["outcome"]))
    return r
