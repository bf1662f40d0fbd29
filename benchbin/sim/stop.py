"""The benchmark's stop rule: heap empty, K consecutive failures, the time horizon, and (VGN/GIGA's
clutter-removal rounds, ``stop.no_grasp: end``) a call that finds no grasp.

"K consecutive failures" is counted as ``stop.failures_on`` says. ``same_object`` (the paper: "the
robot has 5 consecutive failed grasps on the same object"): the failed attempts since the last
success are counted per target object (``info["target"]`` of each attempt, which the simulated
backends record: the object seen at the grasp centre, else the one the closing jaws touch first),
and the trial ends when one object has K; attempts with no target (no grasp found, a grasp on bare
table, a backend that names none) count as one object of their own. ``any``: K failed attempts in a
row, whatever they target (protocol version 1's default; VGN's clutter removal).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass


@dataclass(frozen=True)
class StopRule:
    consecutive_failures: int
    max_attempts: int
    no_grasp_ends: bool = False  # a call that returns no grasp ends the trial (reason "no_grasp")
    same_object: bool = False  # count failures per target object (stop.failures_on: same_object)

    @classmethod
    def from_spec(cls, stop) -> "StopRule":
        """The rule of a protocol's ``stop`` section."""
        return cls(
            stop.consecutive_failures,
            stop.max_attempts,
            getattr(stop, "no_grasp", None) == "end",
            stop.failures_on == "same_object",
        )

    def failures(self, attempts) -> int:
        """The count the rule compares with K after these attempts (AttemptRecords, in order): the
        failures since the last success, all together or (same_object) those of the most-failed
        target."""
        counts: Counter = Counter()
        for a in reversed(attempts):
            if a.success:
                break
            counts[a.info.get("target") if self.same_object else None] += 1
        return max(counts.values(), default=0)

    def check(self, n_objects: int, attempts: int, consecutive: int, last_reason: str | None = None) -> str | None:
        """Why the trial stops now (None: it goes on). ``consecutive``: ``failures()`` of the
        attempts so far; ``last_reason``: the outcome reason of the last attempt (None before the first)."""
        if n_objects == 0:
            return "cleared"
        if self.no_grasp_ends and last_reason == "no_grasp":
            return "no_grasp"
        if consecutive >= self.consecutive_failures:
            return "consecutive_failures"
        if attempts >= self.max_attempts:
            return "max_attempts"
        return None
