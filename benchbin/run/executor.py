"""Executors: run trial jobs in this process (1 worker) or in a pool of worker processes.

Each worker keeps one TrialContext (backend, policies, object sets) for all the jobs it gets.
Results stream back in completion order; the caller writes them as they come.
"""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path
from typing import Iterator

from .jobs import TrialJob
from .trial import TrialContext, run_trial

_CTX: TrialContext | None = None


def _init(protocol, base_dir: str) -> None:
    global _CTX
    import logging

    logging.getLogger("benchbin").setLevel(logging.ERROR)  # the parent already warned once
    _CTX = TrialContext(protocol, Path(base_dir))


def _work(job: TrialJob):
    trial, attempts = run_trial(_CTX, job)
    return trial.to_dict(), [a.to_dict() for a in attempts]


def run_jobs(protocol, base_dir: Path, jobs: list[TrialJob], workers: int) -> Iterator[tuple[dict, list[dict]]]:
    if workers <= 1 or len(jobs) <= 1:
        ctx = TrialContext(protocol, base_dir)
        try:
            for job in jobs:
                trial, attempts = run_trial(ctx, job)
                yield trial.to_dict(), [a.to_dict() for a in attempts]
        finally:
            ctx.close()
        return
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    pool = mp.get_context(method).Pool(min(workers, len(jobs)), initializer=_init, initargs=(protocol, str(base_dir)))
    try:
        yield from pool.imap_unordered(_work, jobs, chunksize=1)
        pool.close()
    finally:
        pool.terminate()
        pool.join()
