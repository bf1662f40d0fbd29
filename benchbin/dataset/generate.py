"""``benchbin run`` of a dataset protocol: expand into jobs (objects for Dex-Net 2.0, rollouts for
Dex-Net 2.1), run them on the chosen executor in job order, and write their datapoints to a
sharded dataset folder. Resumable: jobs already in committed shards are not run again, and since
results are written in job order and every job is seeded up front, a resumed or parallel
generation writes the same datapoints as a straight one on one worker.

A job that raises is retried once (in the same worker, from its own seed); if it fails again it
is recorded in ``failures.jsonl`` beside the manifest, counted as done with no datapoint, and the
rest goes on.
"""

from __future__ import annotations

import functools
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import DatasetError
from ..run.executor import run_jobs
from ..protocol.resolve import hash_resolved, resolve
from ..progress import progress_bar
from ..provenance import git_commit, versions
from .store import DatasetWriter

log = logging.getLogger("benchbin.dataset")


def _kind_module(kind: str):
    if kind == "dexnet-2.0":
        from . import dexnet20 as mod
    else:
        from . import dexnet21 as mod
    return mod


def empty_result(key: str, columns: tuple[str, ...], problem: str):
    arrays = {
        "crops": np.zeros((0, 32, 32), np.float32),
        "depth_m": np.zeros(0, np.float32),
        "robust_epsilon": np.zeros(0, np.float32),
        "label": np.zeros(0, np.uint8),
    }
    return key, arrays, {c: [] for c in columns}, problem


def retrying_task(ctx, job, task, columns):
    """Run ``task``; on an exception run it once more; then give up with an empty, failed result."""
    msg = ""
    for _ in range(2):
        try:
            key, arrays, cols, problem = task(ctx, job)
            return key, arrays, cols, problem, False
        except Exception as exc:  # noqa: BLE001 - recorded in failures.jsonl, never swallowed silently
            msg = f"{type(exc).__name__}: {exc}"
            ctx.drop_backend()
    return (*empty_result(job.key, columns, f"failed twice; last: {msg}"), True)


def dataset_jobs(protocol, base_dir: Path):
    """(the protocol the workers run, the jobs, the task, the index columns)."""
    spec = protocol.dataset
    mod = _kind_module(spec.kind)
    if spec.kind == "dexnet-2.0":
        from ..objects import open_object_set

        names = open_object_set(protocol.objects, base_dir).valid_names()
        return protocol, mod.object_jobs(protocol, names), mod.object_task, mod.COLUMNS
    return mod.rollout_protocol(protocol), mod.rollout_jobs(protocol), mod.rollout_task, mod.COLUMNS


def generate_dataset(
    protocol,
    source: str,
    out_dir: Path,
    workers: int = 1,
    resume: bool = False,
    overrides: list[str] = (),
    progress: bool = True,
    executor: str = "local",
) -> Path:
    spec = protocol.dataset
    if spec is None:
        raise DatasetError(f"{source}: not a dataset protocol (no 'dataset' section)")
    if protocol.policies:
        raise DatasetError(
            f"{source}: policies: a dataset protocol runs its own supervisor (or its "
            "dataset.rollout_policy); remove 'policies'"
        )
    base_dir = Path(source).resolve().parent
    out_dir = Path(out_dir)
    resolved = resolve(protocol)
    phash = hash_resolved(resolved)
    work_protocol, jobs, task, columns = dataset_jobs(protocol, base_dir)
    if resume and (out_dir / "manifest.json").exists():
        writer = DatasetWriter.open_for_resume(out_dir, resolved)
    else:
        meta = {
            "name": protocol.name,
            "protocol_file": str(Path(source).resolve()),
            "overrides": list(overrides),
            "protocol": resolved,
            "protocol_resolved": True,
            "protocol_hash": phash,
            "seed": protocol.seed,
            "n_jobs": len(jobs),
            "versions": versions(),
            "git_commit": git_commit(),
            "command": sys.argv,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        writer = DatasetWriter.create(
            out_dir, spec.kind, meta, shard_size=spec.shard_size, max_datapoints=spec.max_datapoints
        )
    done = writer.done_jobs()
    pending = [j for j in jobs if j.key not in done]
    log.info("%d of %d jobs to run (%d already done)", len(pending), len(jobs), len(jobs) - len(pending))
    bar = progress_bar(progress, len(jobs), len(jobs) - len(pending), "job", protocol.name)
    wrapped = functools.partial(retrying_task, task=task, columns=columns)
    problems = []
    results = run_jobs(work_protocol, base_dir, pending, workers, executor, task=wrapped, ordered=True)
    try:
        for key, arrays, cols, problem, failed in results:
            writer.add_job(key, arrays, cols)
            if problem:
                problems.append({"job": key, "failed": failed, "problem": problem})
                _append_jsonl(out_dir / "failures.jsonl", problems[-1])
                (log.warning if failed else log.info)("%s: %s", key, problem)
            if bar is not None:
                c = writer.counts
                bar.update(1)
                bar.set_postfix_str(f"{c.get('datapoints', 0)} datapoints")
            if writer.full:
                break
        writer.close()
    finally:
        results.close()
        if bar is not None:
            bar.close()
    if writer.counts.get("datapoints", 0) == 0:
        shown = "; ".join(f"{p['job']}: {p['problem']}" for p in problems[:5])
        raise DatasetError(f"{source}: the protocol produced no datapoint ({shown or 'no job'})")
    return out_dir


def _append_jsonl(path: Path, record: dict) -> None:
    with open(path, "a") as f:
        f.write(json.dumps(record) + "\n")
