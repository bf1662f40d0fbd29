"""The benchmark's stop rule: heap empty, K consecutive failures, or the time horizon."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StopRule:
    consecutive_failures: int
    max_attempts: int

    def check(self, n_objects: int, attempts: int, consecutive: int) -> str | None:
        if n_objects == 0:
            return "cleared"
        if consecutive >= self.consecutive_failures:
            return "consecutive_failures"
        if attempts >= self.max_attempts:
            return "max_attempts"
        return None
