"""The executor task that runs one trial and records its replay (``run_jobs(task=...)``).

A module-level function bound with ``functools.partial`` so that worker processes and Ray actors
can receive it; each call makes its own recording stream and file.
"""

from __future__ import annotations

import functools
from pathlib import Path

from .jobs import TrialJob
from .trial import TrialContext, run_trial
from ..replay.files import replay_path
from ..replay.recorder import TrialRecorder


def record_trial(ctx: TrialContext, job: TrialJob, run_dir: str, run_name: str):
    recorder = TrialRecorder(replay_path(run_dir, job.key), job, ctx.protocol.gripper, f"{run_name}:{job.key}")
    try:
        trial, attempts = run_trial(ctx, job, on_attempt=recorder.attempt, on_observe=recorder.observe)
    except BaseException:
        recorder.close()  # the .part file stays behind; the trial is rerun on --resume
        raise
    recorder.finish(trial)
    return trial.to_dict(), [a.to_dict() for a in attempts]


def recording_task(run_dir: str | Path, run_name: str):
    """``task`` for ``run_jobs`` that records every trial into ``run_dir/replays``."""
    return functools.partial(record_trial, run_dir=str(run_dir), run_name=run_name)
