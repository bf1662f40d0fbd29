"""What every bench script shares: ``--json [PATH]``, the command that reproduces its figures, and the
record its JSON holds.

    ap = argparse.ArgumentParser(...)
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        ...
        fig["inference crops/s"] = rate          # a figure, under its name
        fig.append("rows", {"n": n, "fit_s": t})  # or a list of them

On entry it prints ``reproduce: python -m bench.<folder>.<script> ARGS`` (run from the repository
root). With ``--json`` the printed text is kept too, and on a clean exit the record is written to
PATH (``--json`` alone: ``results/bench/<folder>/<script>.json``, which git ignores): the command,
the benchbin commit, the machine, the date (UTC), the package versions, the figures and every line
the script printed. A figure in docs/findings names its command, commit, machine and date; this
record has all four.
"""

from __future__ import annotations

import argparse
import datetime
import io
import json
import math
import os
import platform
import shlex
import sys
from pathlib import Path

import numpy as np

from benchbin.provenance import git_commit, versions

DEFAULT = "DEFAULT"  # --json without a PATH


def add_json_argument(ap: argparse.ArgumentParser) -> None:
    ap.add_argument(
        "--json",
        nargs="?",
        const=DEFAULT,
        default=None,
        metavar="PATH",
        help="also write the figures, the printed text and where they come from (command, commit, machine, "
        "date) to PATH as JSON (no PATH: results/bench/<folder>/<script>.json)",
    )


def default_path(module: str) -> Path:
    parts = module.split(".")  # bench.<folder>.<script>
    return Path("results", *parts[:-1], parts[-1] + ".json")


def machine() -> dict:
    return {
        "node": platform.node(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_average": list(os.getloadavg()),
    }


def plain(x):
    """x as JSON can hold it: numpy scalars and arrays as numbers and lists, non-finite floats as None,
    paths as strings, tuples and sets as lists."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, set, frozenset)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, np.generic):
        return plain(x.item())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Path):
        return str(x)
    if x is None or isinstance(x, (bool, int, str)):
        return x
    raise TypeError(f"bench figure of type {type(x).__name__} ({x!r}) has no JSON form")


class _Tee(io.TextIOBase):
    def __init__(self, out):
        self.out, self.kept = out, io.StringIO()

    def write(self, s: str) -> int:
        self.kept.write(s)
        return self.out.write(s)

    def flush(self) -> None:
        self.out.flush()


class Figures:
    """A bench script's figures, and where they came from."""

    def __init__(self, spec, args: argparse.Namespace, argv: list[str] | None = None):
        if spec is None:
            raise RuntimeError(
                "run a bench script as a module from the repository root: python -m bench.<folder>.<name>"
            )
        self.module = spec.name
        self.argv = list(sys.argv[1:] if argv is None else argv)
        json_arg = getattr(args, "json", None)
        self.path = None if json_arg is None else default_path(self.module) if json_arg == DEFAULT else Path(json_arg)
        self.figures: dict = {}
        self._tee: _Tee | None = None

    def command(self) -> str:
        return shlex.join(["python", "-m", self.module, *self.argv])

    def __setitem__(self, key: str, value) -> None:
        self.figures[key] = value

    def __getitem__(self, key: str):
        return self.figures[key]

    def append(self, key: str, value) -> None:
        self.figures.setdefault(key, []).append(value)

    def __enter__(self) -> Figures:
        print(f"reproduce: {self.command()}", flush=True)
        if self.path is not None:
            self._tee = _Tee(sys.stdout)
            sys.stdout = self._tee
        return self

    def __exit__(self, kind, value, tb) -> None:
        if self._tee is None:
            return
        sys.stdout = self._tee.out
        if kind is not None:
            return
        self.write()

    def record(self) -> dict:
        return {
            "command": self.command(),
            "commit": git_commit(),
            "machine": machine(),
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "versions": versions(),
            "figures": plain(self.figures),
            "output": self._tee.kept.getvalue().splitlines() if self._tee is not None else [],
        }

    def write(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_text(json.dumps(self.record(), indent=1) + "\n")
        print(f"figures: {self.path}", file=sys.stderr)
        return self.path
