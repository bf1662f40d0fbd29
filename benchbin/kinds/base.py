"""The interface of a protocol kind, and what its run hands back to the command line.

A kind is chosen by the protocol section that names it (``section``; the trials kind has none: a
protocol without a ``dataset``, ``train`` or ``classification`` section runs trials). Kinds are
plugins in the ``benchbin.kinds`` registry (entry points, as backends), so the command line knows
none of them by name: ``benchbin validate`` prints ``describe``, ``benchbin run`` calls ``run``
and prints its ``RunResult``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar


@dataclass
class RunOptions:
    workers: int = 1
    resume: bool = False
    overrides: list[str] = field(default_factory=list)
    progress: bool = True
    executor: str = "local"
    record: bool = False
    heaps: object = None  # a benchbin.run.heap_jobs.HeapSelection: recorded heaps instead of sampled ones


@dataclass
class RunResult:
    """What a run made: ``lines`` for people, ``payload`` for ``--json``, ``warnings`` (stderr), and
    ``report_dir``, a run folder the command line reports right after (None: nothing to report)."""

    path: Path
    lines: list[str] = field(default_factory=list)
    payload: dict | None = None
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # printed after the run (stderr under --json)
    report_dir: Path | None = None


class ProtocolKind:
    name: ClassVar[str] = "kind"
    section: ClassVar[str | None] = None  # the protocol section that makes a protocol of this kind

    def check(self, protocol, file: str, base_dir: Path) -> dict:
        """Raise ProtocolError on the first problem that is this kind's own (after the common checks
        of benchbin/kinds/check.py); return what ``describe`` shows."""
        return {}

    def describe(self, protocol, summary: dict) -> list[str]:
        """What ``benchbin validate`` prints under ``FILE: ok``."""
        return [f"  name: {protocol.name}, seed {protocol.seed}"]

    def run(self, protocol, source: str, out: Path, opts: RunOptions) -> RunResult:
        raise NotImplementedError
