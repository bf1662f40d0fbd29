"""``benchbin run``: validate, expand, execute, store. Resumable."""

from __future__ import annotations

import hashlib
import json
import logging
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

from .. import __version__, registry
from ..results.store import RunStore
from .executor import run_jobs
from .jobs import expand

log = logging.getLogger("benchbin.run")

_PACKAGES = ("numpy", "scipy", "pybullet", "trimesh", "embreex", "vhacdx", "pydantic", "torch")


def protocol_hash(protocol) -> str:
    return hashlib.sha256(protocol.model_dump_json().encode()).hexdigest()[:16]


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        if out.returncode == 0:
            dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain"], capture_output=True,
                                   text=True, timeout=5).stdout.strip()
            return out.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return None


def _versions() -> dict:
    out = {"python": platform.python_version(), "benchbin": __version__}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def _plugins(protocol) -> dict:
    out = {}
    for p in protocol.policy_entries():
        e = registry.policies.entry(p.name)
        out[p.key] = {"policy": p.name, "entry_point": e.target, "distribution": e.distribution, "version": e.version}
    e = registry.backends.entry(protocol.backend.name)
    out["backend"] = {"name": protocol.backend.name, "entry_point": e.target, "distribution": e.distribution,
                      "version": e.version}
    return out


def progress_bar(enabled: bool, total: int, done: int, unit: str, desc: str):
    """A tqdm bar on stderr (None when disabled), shared by trial runs and dataset generation."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit=unit, file=sys.stderr, desc=desc, dynamic_ncols=True)


def run_protocol(protocol, source: str, out_dir: Path, workers: int = 1, resume: bool = False,
                 overrides: list[str] = (), progress: bool = True, backend_info: dict | None = None,
                 executor: str = "local") -> Path:
    """Run (or finish) a protocol into ``out_dir``. Returns the run directory."""
    base_dir = Path(source).resolve().parent
    phash = protocol_hash(protocol)
    jobs = expand(protocol)
    if resume and (Path(out_dir) / "run.json").exists():
        store = RunStore.open_for_resume(out_dir, phash)
    else:
        meta = {
            "name": protocol.name,
            "protocol_file": str(Path(source).resolve()),
            "overrides": list(overrides),
            "protocol": json.loads(protocol.model_dump_json()),
            "protocol_hash": phash,
            "seed": protocol.seed,
            "trial_seeds": {f"{j.condition}/{j.trial}": j.seed for j in jobs},
            "n_jobs": len(jobs),
            "versions": _versions(),
            "git_commit": _git_commit(),
            "plugins": _plugins(protocol),
            "backend": backend_info or {},
            "command": sys.argv,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "host": platform.node(),
        }
        store = RunStore.create(out_dir, meta)
    done = store.completed()
    pending = [j for j in jobs if j.key not in done]
    log.info("%d of %d trials to run (%d already done)", len(pending), len(jobs), len(jobs) - len(pending))
    bar = progress_bar(progress, len(jobs), len(jobs) - len(pending), "trial", protocol.name)
    try:
        for trial, attempts in run_jobs(protocol, base_dir, pending, workers, executor):
            store.append(trial, attempts)
            if trial.get("error"):
                log.warning("trial %s ended with an error: %s", trial["run_key"], trial["error"].splitlines()[0])
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{trial['run_key']}: {trial['n_successes']}/{trial['n_attempts']}")
    finally:
        store.close()
        if bar is not None:
            bar.close()
    return Path(out_dir)
