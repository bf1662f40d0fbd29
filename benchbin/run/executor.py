"""Executors: run trial jobs in this process (1 worker), in a pool of local worker processes, or on
Ray actors (this machine, or a cluster when ``RAY_ADDRESS`` is set).

Each worker keeps one TrialContext (backend, policies, object sets) for all the jobs it gets.
Results stream back in completion order; the caller writes them as they come.
"""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path
import os
from typing import Iterator

from ..errors import InputError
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


def run_jobs(protocol, base_dir: Path, jobs: list[TrialJob], workers: int,
             executor: str = "local") -> Iterator[tuple[dict, list[dict]]]:
    if executor == "ray":
        yield from _ray_jobs(protocol, base_dir, jobs, workers)
        return
    if executor != "local":
        raise InputError(f"unknown executor {executor!r} (local or ray)")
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


def _ray_jobs(protocol, base_dir: Path, jobs: list[TrialJob], workers: int):
    """One Ray actor per worker, each with its own TrialContext; a new job goes to whichever actor
    finishes first. Plugins must be installed (entry points) where the actors run."""
    try:
        import ray
    except ImportError:
        raise InputError("--executor ray needs Ray: pip install ray") from None
    if not jobs:
        return
    started = not ray.is_initialized()
    if started:
        address = os.environ.get("RAY_ADDRESS")
        kwargs = {"address": address} if address else {"num_cpus": max(1, workers)}
        ray.init(include_dashboard=False, log_to_driver=False, logging_level="ERROR", **kwargs)

    @ray.remote(num_cpus=1)
    class TrialWorker:
        def __init__(self, protocol, base_dir):
            self.ctx = TrialContext(protocol, Path(base_dir))

        def run(self, job):
            trial, attempts = run_trial(self.ctx, job)
            return trial.to_dict(), [a.to_dict() for a in attempts]

    actors = [TrialWorker.remote(protocol, str(base_dir)) for _ in range(max(1, min(workers, len(jobs))))]
    queue = list(jobs)
    pending = {}
    try:
        for actor in actors:
            if queue:
                pending[actor.run.remote(queue.pop(0))] = actor
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            actor = pending.pop(ref)
            result = ray.get(ref)
            if queue:
                pending[actor.run.remote(queue.pop(0))] = actor
            yield result
    finally:
        for actor in actors:
            ray.kill(actor)
        if started:
            ray.shutdown()
