"""Executors: run trial jobs in this process (1 worker), in a pool of local worker processes, or on
Ray actors (this machine, or a cluster when ``RAY_ADDRESS`` is set).

Each worker keeps one TrialContext (backend, policies, object sets) for all the jobs it gets,
except where a heap may hold a soft body (``isolation.soft_heaps``): then every job gets a worker
process of its own (a local pool worker, or a Ray actor, started for it), even with one worker.
Results stream back in completion order (or, with ``ordered=True``, in job order, which datasets
use so that shards are the same whatever the executor); the caller writes them as they come.
A job is a ``task(ctx, job)`` call: by default one trial (``trial_task``); dataset generation
passes its own module-level task.
"""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path
import os
from typing import Iterator

from .. import registry
from ..errors import InputError
from .isolation import soft_heaps
from .jobs import TrialJob
from .trial import TrialContext, run_trial

_CTX: TrialContext | None = None


_TASK = None


def trial_task(ctx: TrialContext, job: TrialJob):
    trial, attempts = run_trial(ctx, job)
    return trial.to_dict(), [a.to_dict() for a in attempts]


def _one_thread_per_worker() -> None:
    """A worker process is one core's worth of work: BLAS/OpenMP pools of their own would
    oversubscribe the machine (N workers x N threads)."""
    import sys

    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    if "torch" in sys.modules:  # a policy may have imported it in the parent (fork)
        sys.modules["torch"].set_num_threads(1)


# modules a forkserver imports before it forks workers (importing them starts no Embree/TBB pool)
_FORKSERVER_PRELOAD = (
    "numpy",
    "scipy.spatial",
    "trimesh",
    "pybullet",
    "benchbin.run.trial",
    "benchbin.backends.pybullet.backend",
    "benchbin.grasping.judge",
    "benchbin.dataset.generate",
)


def start_method(clean: bool = False) -> str:
    """How the local pool starts its workers: fork (fast: the parent's imports are inherited) unless
    this process has used Embree, whose TBB thread pool does not survive a fork (benchbin/embree.py),
    or ``clean`` asks for workers that inherit no engine state (a soft heap: ``isolation``); then a
    forkserver (or spawn), which starts workers from a fresh process."""
    from .. import embree

    methods = mp.get_all_start_methods()
    if "fork" in methods and not embree.used() and not clean:
        return "fork"
    return "forkserver" if "forkserver" in methods else "spawn"


def _init(protocol, base_dir: str, task, registrations: dict | None = None) -> None:
    global _CTX, _TASK
    import logging

    if registrations:
        registry.restore_runtime(registrations)
    _one_thread_per_worker()
    logging.getLogger("benchbin").setLevel(logging.ERROR)  # the parent already warned once
    _CTX = TrialContext(protocol, Path(base_dir))
    _TASK = task


def _work(job):
    return _TASK(_CTX, job)


def run_jobs(
    protocol, base_dir: Path, jobs: list, workers: int, executor: str = "local", task=trial_task, ordered: bool = False
) -> Iterator:
    if executor not in ("local", "ray"):
        raise InputError(f"unknown executor {executor!r} (local or ray)")
    fresh = bool(jobs) and soft_heaps(protocol, base_dir)  # a worker process per trial
    if executor == "ray":
        yield from _ray_jobs(protocol, base_dir, jobs, workers, task, ordered, fresh)
        return
    if (workers <= 1 or len(jobs) <= 1) and not fresh:
        ctx = TrialContext(protocol, base_dir)
        try:
            for job in jobs:
                yield task(ctx, job)
        finally:
            ctx.close()
        return
    method = start_method(clean=fresh)
    snapshot = registry.runtime_snapshot(portable=True) if method != "fork" else None
    context = mp.get_context(method)
    if method == "forkserver":  # the server imports these once; its workers fork with them loaded
        context.set_forkserver_preload(list(_FORKSERVER_PRELOAD))
    pool = context.Pool(
        max(1, min(workers, len(jobs))),
        initializer=_init,
        initargs=(protocol, str(base_dir), task, snapshot),
        maxtasksperchild=1 if fresh else None,
    )
    try:
        mapper = pool.imap if ordered else pool.imap_unordered
        yield from mapper(_work, jobs, chunksize=1)
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def _ray_jobs(protocol, base_dir: Path, jobs: list, workers: int, task, ordered: bool, fresh: bool = False):
    """One Ray actor per worker, each with its own TrialContext; a new job goes to whichever actor
    finishes first (``fresh``: to a new actor in its place, the old one killed). Plugins must be
    installed (entry points) where the actors run. A job whose actor dies is retried once on a
    fresh actor; if that dies too, the error propagates."""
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
        def __init__(self, protocol, base_dir, task):
            _one_thread_per_worker()
            self.ctx = TrialContext(protocol, Path(base_dir))
            self.task = task

        def run(self, job):
            return self.task(self.ctx, job)

    def new_actor():
        return TrialWorker.remote(protocol, str(base_dir), task)

    actors = [new_actor() for _ in range(max(1, min(workers, len(jobs))))]
    queue = list(enumerate(jobs))
    pending = {}
    retried: set[int] = set()
    done: dict[int, object] = {}
    next_out = 0
    try:
        for actor in actors:
            if queue:
                i, job = queue.pop(0)
                pending[actor.run.remote(job)] = (actor, i, job)
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            actor, i, job = pending.pop(ref)
            try:
                result = ray.get(ref)
            except ray.exceptions.RayActorError:
                if i in retried:
                    raise
                retried.add(i)
                actors.remove(actor)
                actor = new_actor()
                actors.append(actor)
                pending[actor.run.remote(job)] = (actor, i, job)
                continue
            if fresh:  # the next job in a process of its own
                actors.remove(actor)
                ray.kill(actor)
                actor = new_actor() if queue else None
                if actor is not None:
                    actors.append(actor)
            if queue:
                j, nxt = queue.pop(0)
                pending[actor.run.remote(nxt)] = (actor, j, nxt)
            if not ordered:
                yield result
                continue
            done[i] = result
            while next_out in done:
                yield done.pop(next_out)
                next_out += 1
    finally:
        for actor in actors:
            ray.kill(actor)
        if started:
            ray.shutdown()
