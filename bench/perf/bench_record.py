"""``--record`` overhead: the same trials with and without a rerun replay per trial.

    python bench/bench_record.py [--trials 6] [--objects random_urdfs] [--heap 5] [--repeats 2]

Runs the trials of one protocol (force-closure and random, dynamic execution) in this process,
first without recording, then recording each trial to a scratch folder (alternating, ``--repeats``
times), and prints the overhead per attempt: the wall-time and CPU-time differences (CPU time is
the figure to trust on a loaded machine), and the wall time spent inside the recorder's hooks
(logging; rerun encodes and writes on its own thread); also the replay bytes per attempt.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.protocol.schema import Protocol
from benchbin.replay import recorder as recorder_module
from benchbin.run.recording import record_trial
from benchbin.run.executor import trial_task
from benchbin.run.jobs import expand
from benchbin.run.trial import TrialContext


def protocol(args) -> Protocol:
    return Protocol.model_validate(
        {
            "benchbin": 2,
            "name": "bench-record",
            "seed": 5,
            "objects": {"set": args.objects},
            "conditions": [{"name": f"heap{args.heap}", "heap": {"count": args.heap}, "trials": args.trials}],
            "policies": ["force-closure", "random"],
            "stop": {"consecutive_failures": 3, "max_attempts": 10},
        }
    )


class HookClock:
    """Wraps the recorder's methods to add up the time spent in them."""

    def __init__(self):
        self.seconds = 0.0
        cls = recorder_module.TrialRecorder
        for name in ("__init__", "observe", "attempt", "finish"):
            setattr(cls, name, self._timed(getattr(cls, name)))

    def _timed(self, fn):
        def wrapper(*a, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                self.seconds += time.perf_counter() - t0

        return wrapper


def run(ctx, jobs, out: Path | None) -> tuple[float, float, int]:
    """Wall and CPU seconds (all of this process's threads: rerun writes on its own) and attempts."""
    t0, c0 = time.perf_counter(), time.process_time()
    n = 0
    for job in jobs:
        trial, attempts = trial_task(ctx, job) if out is None else record_trial(ctx, job, str(out), "bench")
        n += len(attempts)
    return time.perf_counter() - t0, time.process_time() - c0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=6)
    ap.add_argument("--objects", default="random_urdfs")
    ap.add_argument("--heap", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=2)
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    p = protocol(args)
    jobs = expand(p)
    ctx = TrialContext(p, Path.cwd())
    run(ctx, jobs[:2], None)  # warm: object set, decompositions, backend, policies, rerun import
    with tempfile.TemporaryDirectory() as d:
        run(ctx, jobs[:1], Path(d) / "warm")
    clock = HookClock()
    plain, recorded, plain_cpu, recorded_cpu, hooks, sizes, n_att = [], [], [], [], [], [], 0
    for r in range(args.repeats):
        t, c, n = run(ctx, jobs, None)
        plain.append(t / n)
        plain_cpu.append(c / n)
        with tempfile.TemporaryDirectory() as d:
            clock.seconds = 0.0
            t, c, n2 = run(ctx, jobs, Path(d))
            assert n2 == n, "recording changed the number of attempts"
            recorded.append(t / n)
            recorded_cpu.append(c / n)
            hooks.append(clock.seconds / n)
            sizes.append(sum(f.stat().st_size for f in (Path(d) / "replays").glob("*.rrd")) / n)
        n_att = n
    ctx.close()
    ms = lambda xs: f"{1000 * np.median(xs):.1f} ms"  # noqa: E731
    print(
        f"{len(jobs)} trials, {n_att} attempts per pass ({args.objects}, heaps of {args.heap}, dynamic), "
        f"{args.repeats} passes each"
    )
    print(
        f"per attempt without --record: {ms(plain)}; with: {ms(recorded)}; wall difference "
        f"{ms(np.subtract(recorded, plain))}"
    )
    print(
        f"CPU per attempt without --record: {ms(plain_cpu)}; with: {ms(recorded_cpu)}; difference "
        f"{ms(np.subtract(recorded_cpu, plain_cpu))}"
    )
    print(
        f"per attempt inside the recorder (log + write): {ms(hooks)}; replay size "
        f"{np.median(sizes) / 1e6:.2f} MB per attempt"
    )
    fig.figures.update(
        trials=len(jobs),
        attempts_per_pass=n_att,
        wall_s_per_attempt={"plain": plain, "recorded": recorded},
        cpu_s_per_attempt={"plain": plain_cpu, "recorded": recorded_cpu},
        recorder_s_per_attempt=hooks,
        replay_bytes_per_attempt=sizes,
    )


if __name__ == "__main__":
    main()
