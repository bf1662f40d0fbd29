"""The operator console: terminal prompts for what only a person at the cell can tell the rig.

It asks for the object count after the operator has built a heap, and labels a grasp's outcome
(success and how many objects came out, or why it failed). It reads lines from any text stream
(the server's terminal by default; tests give it a pipe), one question at a time. The end of its
input is an answer it cannot give: the request that needed it is refused with 503.
"""

from __future__ import annotations

import sys
import threading
from typing import Callable, TextIO

from ..types import Outcome
from ..cell.messages import Refused

FAILURES = ("missed", "slipped", "collision", "invalid_grasp")
MAX_TRIES = 5


class Console:
    def __init__(self, input: TextIO | None = None, output: TextIO | None = None):
        self.input = input if input is not None else sys.stdin
        self.output = output if output is not None else sys.stderr
        self._lock = threading.Lock()

    def tell(self, text: str) -> None:
        with self._lock:
            self.output.write(text.rstrip("\n") + "\n")
            self.output.flush()

    def _ask(self, prompt: str, parse: Callable[[str], object]):
        for _ in range(MAX_TRIES):
            self.output.write(prompt)
            self.output.flush()
            line = self.input.readline()
            if not line:
                raise Refused(
                    503,
                    "operator_unavailable",
                    "the operator console reached the end of its input; start the server on a terminal",
                )
            try:
                return parse(line.strip())
            except ValueError as exc:
                self.output.write(f"  ? {exc}\n")
        raise Refused(503, "operator_unavailable", f"no usable answer after {MAX_TRIES} tries to: {prompt.strip()}")

    def ask(self, prompt: str, parse: Callable[[str], object]):
        """One question; ``parse`` turns the typed line into the answer or raises ValueError (asked again)."""
        with self._lock:
            return self._ask(prompt, parse)

    # -- the questions -----------------------------------------------------------------------------
    def heap_count(self, trial_key: str, objects: list[str]) -> int:
        """Ask the operator to build a fresh heap and type its object count."""
        n = len(objects)
        shown = ", ".join(objects[:12]) + (" ..." if n > 12 else "")

        def parse(text: str) -> int:
            if not text:
                return n
            if not text.isdigit():
                raise ValueError("type the number of objects in the bin (a whole number)")
            return int(text)

        return self.ask(
            f"\n[rig] trial {trial_key}: empty the bin and drop a fresh heap of {n} objects "
            f"({shown}).\n[rig] objects in the bin [{n}]: ",
            parse,
        )

    def outcome(self, title: str, detail: str = "") -> Outcome:
        """Label one grasp: success and the objects that came out, or the failure's reason."""

        def yes_no(text: str) -> bool:
            if text.lower() in ("y", "yes"):
                return True
            if text.lower() in ("n", "no"):
                return False
            raise ValueError("type y or n")

        def count(text: str) -> int:
            if not text:
                return 1
            if not text.isdigit() or int(text) < 1:
                raise ValueError("type how many objects came out (1 or more)")
            return int(text)

        def reason(text: str) -> str:
            if not text:
                return "missed"
            hits = [r for r in FAILURES if r.startswith(text.lower())]
            if len(hits) != 1:
                raise ValueError(f"type one of {', '.join(FAILURES)}")
            return hits[0]

        with self._lock:
            self.output.write(f"\n[rig] {title}\n" + (f"[rig] {detail}\n" if detail else ""))
            if self._ask("[rig] did the gripper take an object out of the bin? [y/n]: ", yes_no):
                n = self._ask("[rig] how many objects came out? [1]: ", count)
                return Outcome(True, "success", n_lifted=n, info={"labelled_by": "operator"})
            why = self._ask(f"[rig] why did it fail? ({' / '.join(FAILURES)}) [missed]: ", reason)
            return Outcome(False, why, info={"labelled_by": "operator"})
