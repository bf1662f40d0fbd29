"""The rig server's record of the trial on the cell: who owns it (its lease), what it has done
(executes, attempts, captures) and how it ended, with the texts that refusals quote about it.
"""

from __future__ import annotations

from .driver import TrialStart
from .lease import LeaseClock


class CellTrial:
    def __init__(self, start: TrialStart, answer: dict, request_id: str, lease: str, idle_s: float):
        self.start = start
        self.answer = answer  # the reset's answer, lease included (a retried reset gets it again)
        self.request_id = request_id
        self.lease = lease
        self.clock = LeaseClock(idle_s)
        self.n_objects = int(answer["n_objects"])
        self.executed: list[str] = []  # ids the driver carried out, in order
        self.attempts: dict[int, str] = {}  # attempt number -> the execute id that holds it
        self.last_seq: int | None = None
        self.ops: list[tuple] = []  # ("observe", seq) / ("execute", GraspCommand, outcome dict)
        self.ended: dict | None = None  # {"by": client|operator|next_trial|expired, "reason": ...}

    def holds(self) -> bool:
        """Whether its lease still holds the cell (not ended, not idle past the lease's limit)."""
        return self.ended is None and not self.clock.expired()

    def held_text(self) -> str:
        left = max(0.0, self.clock.idle_s - self.clock.idle_for())
        return (
            f"the cell is held by trial {self.start.key} ({self.start.uid}): its run owns it until it ends the trial, "
            f"the operator releases it (benchbin rig release), or its lease sits idle {self.clock.idle_s:g} s "
            f"({left:.0f} s from now at the earliest)"
        )

    def ended_text(self) -> str:
        e = self.ended or {}
        return f"trial {self.start.key} ({self.start.uid}) was ended ({e.get('by')}: {e.get('reason', '')})"
