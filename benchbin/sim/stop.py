"""The benchmark's stop rule: heap empty, K consecutive failures, the time horizon, and (VGN/GIGA's
clutter-removal rounds, ``stop.no_grasp: end``) a call that finds no grasp."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StopRule:
    consecutive_failures: int
    max_attempts: int
    no_grasp_ends: bool = False  # a call that returns no grasp ends the trial (reason "no_grasp")

    @classmethod
    def from_spec(cls, stop) -> "StopRule":
        """The rule of a protocol's ``stop`` section."""
        return cls(stop.consecutive_failures, stop.max_attempts, getattr(stop, "no_grasp", None) == "end")

    def check(self, n_objects: int, attempts: int, consecutive: int, last_reason: str | None = None) -> str | None:
        """Why the trial stops now (None: it goes on). ``last_reason``: the outcome reason of the
        last attempt (None before the first)."""
        if n_objects == 0:
            return "cleared"
        if self.no_grasp_ends and last_reason == "no_grasp":
            return "no_grasp"
        if consecutive >= self.consecutive_failures:
            return "consecutive_failures"
        if attempts >= self.max_attempts:
            return "max_attempts"
        return None
