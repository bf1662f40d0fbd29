"""``benchbin run``: validate, expand, execute, store. Resumable."""

from __future__ import annotations

import functools
import logging
import platform
import sys
import time
from pathlib import Path
from typing import Iterator

from .object_meta import object_properties
from .. import registry
from ..cache import file_sha256
from ..policy import judge_table_clearance
from ..progress import progress_bar
from ..provenance import git_commit, versions
from ..protocol.resolve import hash_resolved, resolve
from ..results.store import RunStore, load_run, read_meta
from .executor import run_jobs, trial_task
from .jobs import expand
from .machine import machine_info
from .rounds import SequentialPlan, trial_value
from .trial import in_run_dir

log = logging.getLogger("benchbin.run")


def _policy_config(entry):
    """The policy's params with every default filled in, as its plan will use them (a default may
    depend on the machine: a GQ-CNN's ``dtype``). check_protocol has validated them already."""
    return registry.policies.load(entry.name).Config.model_validate(entry.params)


def model_card(config) -> dict | None:
    """``{"card", "sha256"}`` of the model card a policy's config names (the GQ-CNN and baseline
    policies' configs have ``card()``; the card holds its weights' sha256), None for a policy
    without one. ``benchbin verify`` refuses a card whose content changed since the run."""
    card = getattr(config, "card", None)
    if not callable(card):
        return None
    try:
        path = Path(card())
    except NotImplementedError:
        return None
    if not path.is_file():
        return None
    return {"card": str(path.resolve()), "sha256": file_sha256(path)}


def _plugins(protocol) -> dict:
    out = {}
    for p in protocol.policy_entries():
        e = registry.policies.entry(p.name)
        config = _policy_config(p)
        out[p.key] = {
            "policy": p.name,
            "entry_point": e.target,
            "distribution": e.distribution,
            "version": e.version,
            "config": config.model_dump(mode="json"),
        }
        model = model_card(config)
        if model is not None:
            out[p.key]["model"] = model
        inference = getattr(config, "inference", None)
        if callable(inference):  # a GQ-CNN policy: its network's dtype, compile and why
            out[p.key]["inference"] = inference()
    e = registry.backends.entry(protocol.backend.name)
    out["backend"] = {
        "name": protocol.backend.name,
        "entry_point": e.target,
        "distribution": e.distribution,
        "version": e.version,
    }
    return out


def _effective_workers(protocol, workers: int) -> int:
    """The worker count a run gets: ``workers``, capped at the backend's ``max_workers``."""
    limit = registry.backends.load(protocol.backend.name).max_workers
    return workers if limit is None else min(workers, limit)


def run_protocol(
    protocol,
    source: str,
    out_dir: Path,
    workers: int = 1,
    resume: bool = False,
    overrides: list[str] = (),
    progress: bool = True,
    backend_info: dict | None = None,
    executor: str = "local",
    record: bool = False,
    heaps=None,
) -> Path:
    """Run (or finish) a protocol into ``out_dir``. Returns the run directory. ``record`` (or the
    protocol's ``record``, or a resumed run that recorded) writes a replay of every trial; a
    protocol with ``sequential`` runs in rounds until its comparisons are decided. ``heaps`` (a
    benchbin.run.heap_jobs.HeapSelection) runs recorded heaps instead of sampled ones."""
    base_dir = Path(source).resolve().parent
    resolved = resolve(protocol)
    phash = hash_resolved(resolved)
    resuming = resume and (Path(out_dir) / "run.json").exists()
    if resuming:  # a run from heap manifests resumes on the same manifests
        from .heap_jobs import resume_selection

        heaps = resume_selection(read_meta(out_dir), heaps, out_dir)
    jobs = expand(protocol) if heaps is None else heaps.jobs(protocol, base_dir)
    record = record or protocol.record or (resuming and bool(read_meta(out_dir).get("record")))
    if record:
        from ..replay.recorder import check_rerun

        check_rerun()  # before anything is written
    if resuming:
        store = RunStore.open_for_resume(out_dir, resolved)
        if record and not store.meta.get("record"):
            store.update_meta("record", True)
    else:
        meta = {
            "name": protocol.name,
            "protocol_file": str(Path(source).resolve()),
            "overrides": list(overrides),
            "protocol": resolved,
            "protocol_resolved": True,
            "protocol_hash": phash,
            "seed": protocol.seed,
            "trial_seeds": {f"{j.condition}/{j.trial}": j.seed for j in jobs},
            "n_jobs": len(jobs),
            "versions": versions(),
            "git_commit": git_commit(),
            "plugins": _plugins(protocol),
            "policy_context": {"table_clearance_m": judge_table_clearance(protocol)},
            "backend": backend_info or {},
            "command": sys.argv,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "host": platform.node(),
            "machine": machine_info(),
            # >1: trials ran in worker processes, one BLAS/torch thread each (benchbin verify does too)
            "workers": _effective_workers(protocol, workers),
            "record": record,
        }
        if heaps is not None:
            meta["heaps"] = heaps.to_meta()
        objects = object_properties(protocol, base_dir)  # categories etc. of objects not rigid and opaque
        if objects:
            meta["objects"] = objects
        store = RunStore.create(out_dir, meta)
    done = store.completed()
    n_done = sum(1 for j in jobs if j.key in done)
    log.info("%d of %d trials to run (%d already done)", len(jobs) - n_done, len(jobs), n_done)
    bar = progress_bar(progress, len(jobs), n_done, "trial", protocol.name)
    task = trial_task
    if record:
        from .recording import recording_task

        task = recording_task(out_dir, protocol.name)
    task = functools.partial(in_run_dir, task=task, run_dir=str(out_dir))
    limit = registry.backends.load(protocol.backend.name).max_workers
    if workers > _effective_workers(protocol, workers):
        log.warning(
            "backend %r runs %d trial(s) at a time: using %d worker(s), not %d",
            protocol.backend.name,
            limit,
            limit,
            workers,
        )
        workers = limit

    def execute(batch: list) -> Iterator[tuple[dict, list[dict]]]:
        """Run the jobs of ``batch`` not on disk yet, storing each trial as it finishes."""
        pending = [j for j in batch if j.key not in done]
        for trial, attempts in run_jobs(protocol, base_dir, pending, workers, executor, task=task):
            store.append(trial, attempts)
            done.add(trial["run_key"])
            if trial.get("error"):
                log.warning("trial %s ended with an error: %s", trial["run_key"], trial["error"].splitlines()[0])
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{trial['run_key']}: {trial['n_successes']}/{trial['n_attempts']}")
            yield trial, attempts

    try:
        if protocol.sequential is None:
            for _ in execute(jobs):
                pass
        else:
            run_rounds(protocol, store, execute)
            if bar is not None:
                bar.total = bar.n  # the comparisons were decided before every trial ran
    finally:
        store.close()
        if bar is not None:
            bar.close()
    return Path(out_dir)


def run_rounds(protocol, store: RunStore, execute) -> dict:
    """A sequential run: round after round of paired trials (``rounds.py``) until every comparison
    is decided or has used its trials; run.json's ``sequential`` is rewritten after every round.
    Rounds already on disk (a resumed run) are replayed from their records, not rerun."""
    plan = SequentialPlan(protocol)
    metric = protocol.sequential.metric
    run = load_run(store.path)
    by_uid: dict[str, list] = {}
    for a in run.attempts:
        by_uid.setdefault(a["trial_uid"], []).append(a)
    values = {
        (t["condition"], t["trial"], t["policy"]): trial_value(t, by_uid.get(t["trial_uid"], []), metric)
        for t in run.trials
    }
    r = 0
    while batch := plan.round_jobs(r, values):
        for trial, attempts in execute(batch):
            values[(trial["condition"], trial["trial"], trial["policy"])] = trial_value(trial, attempts, metric)
        r += 1
        store.update_meta("sequential", plan.summary(values, r, finished=False))
    summary = plan.summary(values, r, finished=True)
    store.update_meta("sequential", summary)
    return summary
