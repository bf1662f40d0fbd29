"""``benchbin reproduce --publish DIR``: a finished chain's tables as a folder to commit
(``reports/paper/``), each file under git's 5 MiB limit.

What goes where (``DIR``):

- ``README.md``: the header: scale, the command, the commits the stages ran at, the machine (CPU
  model and the instruction sets the kernels dispatch on, from the runs' run.json), each stage's
  wall time and their sum, and the date it was published;
- ``CLAIMS.md``, ``claims.json``: the six verdicts (the ``claims`` stage);
- ``table1/``: ``classification.json``, ``predictions.npz``, ``report.md`` and its ``run.json``;
- ``table2/`` and its variants (``table2-qs/``, ``table2-mu0.5/``, ``table2-uncalibrated/``,
  ``table2-supervisor/``), ``table2-random_urdfs/``, ``table3/``: ``report/`` (report.md, report.html,
  summary.json, the figures) and ``run/`` (run.json, ``trials.jsonl.gz``, ``attempts.jsonl.gz``,
  the settled heaps' manifests ``heaps/``), which ``benchbin report`` and ``benchbin verify`` read
  as they read a run folder.

Every stage it publishes must be done with its outputs as recorded (ResultsError naming the stage
otherwise); a file over 5 MiB is an error naming it, and nothing is left half-written: the folder is
assembled beside ``DIR`` and moved into place.
"""

from __future__ import annotations

import gzip
import json
import shutil
import sys
import time
from pathlib import Path

from ..errors import ResultsError
from .cache import outputs_intact, read_state
from .stages import Chain

TABLE_STAGES = (
    "table2",
    "table2-qs",
    "table2-mu0.5",
    "table2-uncalibrated",
    "table2-supervisor",
    "table2-random_urdfs",
    "table3",
)
PUBLISHED = ("table1", *TABLE_STAGES, "claims")
MAX_FILE_BYTES = 5 * 1024 * 1024
REPORT_FILES = ("report.md", "report.html", "summary.json")


def _done(chain: Chain, name: str) -> dict:
    state = read_state(chain.out, name)
    if state is None or state.get("status") != "done":
        status = "never run" if state is None else state.get("status")
        raise ResultsError(f"{chain.out}: stage {name} is {status}; run `benchbin reproduce` to its end first")
    if not outputs_intact(state, chain.out):
        raise ResultsError(f"{chain.out}: stage {name}: its outputs changed since it ran; run it again")
    return state


def _gzip(src: Path, dest: Path) -> None:
    with src.open("rb") as f, gzip.GzipFile(dest, "wb", mtime=0) as g:  # mtime 0: the same bytes every time
        shutil.copyfileobj(f, g)


def _copy_run(src: Path, dest: Path) -> None:
    dest.mkdir(parents=True)
    shutil.copy2(src / "run.json", dest / "run.json")
    for name in ("trials.jsonl", "attempts.jsonl"):
        _gzip(src / name, dest / f"{name}.gz")
    if (src / "heaps").is_dir():
        shutil.copytree(src / "heaps", dest / "heaps")


def _copy_report(src: Path, dest: Path) -> None:
    dest.mkdir(parents=True)
    for path in sorted(src.iterdir()):
        if path.name in REPORT_FILES or path.suffix == ".png":
            shutil.copy2(path, dest / path.name)
        elif path.is_dir():  # figures kept in a folder of their own
            shutil.copytree(path, dest / path.name)


def _machine(chain: Chain) -> dict:
    meta = json.loads((chain.out / "table2" / "run" / "run.json").read_text())
    return {"machine": meta.get("machine"), "host": meta.get("host"), "versions": meta.get("versions")}


def _header(chain: Chain, states: dict[str, dict], command: list[str]) -> str:
    from .estimate import duration

    m = _machine(chain)
    machine = m["machine"] or {}
    isa = ", ".join(machine.get("isa") or []) or "not recorded"
    commits = sorted({s.get("git_commit") or "not recorded" for s in states.values()})
    rows = ["| stage | wall time | ended |", "|---|---|---|"]
    total = 0.0
    for s in chain.stages:
        state = states.get(s.name) or read_state(chain.out, s.name) or {}
        elapsed = float(state.get("elapsed_s") or 0.0) + float(state.get("elapsed_before_s") or 0.0)
        total += elapsed
        rows.append(f"| {s.name} | {duration(elapsed)} | {state.get('ended') or ''} |")
    rows.append(f"| **chain** | **{duration(total)}** | |")
    return "\n".join(
        [
            f"# The paper's tables, reproduced at scale `{chain.scale.name}`",
            "",
            f"- Scale: `{chain.scale.name}`: {chain.scale.summary}.",
            f"- Command: `{' '.join(command)}` (the chain's folder: `{chain.out}`).",
            f"- Commits the stages ran at: {', '.join(commits)}.",
            f"- Machine: {machine.get('cpu', 'not recorded')}, {machine.get('cores', '?')} cores, "
            f"instruction sets: {isa}.",
            f"- Published {time.strftime('%Y-%m-%d %H:%M %Z')}. The verdicts: [CLAIMS.md](CLAIMS.md); the tests: "
            "docs/claims.md. Re-run a sample of a table's trials with `benchbin verify DIR/table2`.",
            "",
            "Wall time per stage (its own clock; a resumed stage counts each sitting that ended or was"
            " interrupted, not one whose process was killed outright):",
            "",
            *rows,
            "",
        ]
    )


def publish(chain: Chain, dest: Path, command: list[str] | None = None) -> list[Path]:
    """Write the chain's published folder to ``dest`` (replacing what is there); returns its files."""
    states = {name: _done(chain, name) for name in PUBLISHED}
    dest = Path(dest)
    tmp = dest.with_name(f".{dest.name}.publishing")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        t1 = chain.out / "table1"
        (tmp / "table1").mkdir()
        for name in ("classification.json", "predictions.npz", "report.md", "run.json"):
            if (t1 / name).exists():
                shutil.copy2(t1 / name, tmp / "table1" / name)
        for name in TABLE_STAGES:
            _copy_run(chain.out / name / "run", tmp / name / "run")
            _copy_report(chain.out / name / "report", tmp / name / "report")
        for name in ("CLAIMS.md", "claims.json"):
            shutil.copy2(chain.out / "claims" / name, tmp / name)
        (tmp / "README.md").write_text(_header(chain, states, command or sys.argv))
        files = sorted(p for p in tmp.rglob("*") if p.is_file())
        big = [p for p in files if p.stat().st_size > MAX_FILE_BYTES]
        if big:
            raise ResultsError(
                f"{big[0].relative_to(tmp)}: {big[0].stat().st_size / 2**20:.1f} MiB, over git's 5 MiB a file; "
                "nothing was published"
            )
        if dest.exists():
            shutil.rmtree(dest)
        tmp.rename(dest)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return sorted(p for p in dest.rglob("*") if p.is_file())
