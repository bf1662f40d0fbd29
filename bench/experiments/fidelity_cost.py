"""``bench_fidelity cost`` and ``profile``: what a dynamic attempt costs under each setting, and where
its time goes (phases, and Bullet's own timings)."""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pybullet

import benchbin.backends.heap.dynamic as dynamic
from bench.experiments.fidelity_variants import BULLET_2026, PHYSICS, TIP5, protocol
from bench.heap_attempts import heap_attempts
from benchbin.backends.heap.backend import HeapBackend
from benchbin.backends.heap.verdict import quasi_static_verdict
from benchbin.backends.pybullet.gripper import Gripper
from benchbin.backends.pybullet.world import World


def cost_attempts(params: dict, heaps: int):
    """The cost bench's attempts: force-closure on random_urdfs test heaps of 10 (seeds 2000 + h), at most
    3 per heap. Yields (backend, grasp) before each; the caller executes it."""
    return heap_attempts(protocol({"set": "random_urdfs", "split": "test"}, params, count=10), heaps)


def bench_cost(args, fig) -> None:
    print(
        f"dynamic attempt cost on heaps of 10 (random_urdfs test, force-closure grasps, {args.heaps} heaps x 3 "
        "attempts): CPU seconds of execute()"
    )
    for label, params in (
        ("model_verdict off", {"model_verdict": False}),
        ("model_verdict on", {"model_verdict": True}),
        ("on, collision exact", {"model_verdict": True, "collision": "exact"}),
        ("on, flat finger face", {"model_verdict": True, "finger_pad_m": 0.0}),
        ("on, multibody table", {"model_verdict": True, "static_maximal_coordinates": False}),
        ("on, joint-velocity stop", {"model_verdict": True, "close_stop": "joint_velocity"}),
        ("on, both as before", {"model_verdict": True, **BULLET_2026}),
        ("on, as before, 5 mm tips", {"model_verdict": True, **TIP5}),
    ):
        cpu, verdict_cpu = [], []
        for be, g in cost_attempts(params, args.heaps):
            if params["model_verdict"]:
                t0 = time.process_time()
                quasi_static_verdict(be, g)
                verdict_cpu.append(time.process_time() - t0)
            t0 = time.process_time()
            be.execute(g)
            cpu.append(time.process_time() - t0)
        extra = f"; of which the verdict {np.median(verdict_cpu):.4f} s" if verdict_cpu else ""
        print(
            f"  {label:<25} median {np.median(cpu):.3f} s, p90 {np.percentile(cpu, 90):.3f} s ({len(cpu)} "
            f"attempts){extra}"
        )
        fig.append(
            "settings",
            {
                "setting": label,
                "params": params,
                "cpu_s_median": np.median(cpu),
                "cpu_s_p90": np.percentile(cpu, 90),
                "attempts": len(cpu),
                "verdict_cpu_s_median": np.median(verdict_cpu) if verdict_cpu else None,
            },
        )


def bench_profile(args, fig) -> None:
    """Where a dynamic attempt's time goes (pybullet): the cost bench's attempts per physics variant,
    split by phase (approach, close, lift, hold, settling after; steps and CPU per attempt, CPU per
    step); with --bullet-profile also Bullet's own timings (STATE_LOGGING_PROFILE_TIMINGS) summed over
    the attempts: the solver's and collision detection's shares of the step and the contact rows (the
    logging slows every step: read the phase times from a run without it)."""
    phase = ["other"]
    cpu, steps = Counter(), Counter()

    @contextlib.contextmanager
    def patched(obj, name, wrap):
        real = getattr(obj, name)
        setattr(obj, name, wrap(real))
        try:
            yield
        finally:
            setattr(obj, name, real)

    def in_phase(label_of):
        def wrap(real):
            def run(*a, **k):
                before, phase[0] = phase[0], label_of(*a, **k)
                try:
                    return real(*a, **k)
                finally:
                    phase[0] = {"approach": "close", "lift": "hold"}.get(phase[0], before)

            return run

        return wrap

    def counted(real):
        def step(self, n=1):
            t0 = time.process_time()
            real(self, n)
            cpu[phase[0]] += time.process_time() - t0
            steps[phase[0]] += n

        return step

    def timed(label):  # a phase that does not step (the verdict)
        def wrap(real):
            def run(*a, **k):
                t0 = time.process_time()
                try:
                    return real(*a, **k)
                finally:
                    cpu[label] += time.process_time() - t0

            return run

        return wrap

    def bullet_timings(path: str, into: Counter, calls: Counter) -> None:
        open_ = []
        for e in json.load(open(path))["traceEvents"]:
            name = re.sub(r"\d+$", "", e["name"])  # pybullet numbers repeated names
            if e["ph"] == "B":
                open_.append((name, e["ts"]))
            elif e["ph"] == "E":
                while open_:
                    n, ts = open_.pop()
                    if n == name:
                        into[name] += e["ts"] - ts
                        calls[name] += 1
                        break

    lift_or_approach = lambda self, start, end, *a, **k: "lift" if end[2] > start[2] + 1e-6 else "approach"
    for variant in args.physics.split(","):
        cpu.clear()
        steps.clear()
        bt, bc = Counter(), Counter()
        n = 0
        with (
            patched(World, "step", counted),
            patched(Gripper, "move_linear", in_phase(lift_or_approach)),
            patched(HeapBackend, "after_attempt", in_phase(lambda *a: "settling after")),
            patched(dynamic, "quasi_static_verdict", timed("verdict")),
        ):
            for be, g in cost_attempts({"model_verdict": True, **PHYSICS[variant]}, args.heaps):
                log = None
                if args.bullet_profile:
                    path = os.path.join(tempfile.gettempdir(), f"benchbin_profile_{os.getpid()}.json")
                    log = be.world.client.startStateLogging(pybullet.STATE_LOGGING_PROFILE_TIMINGS, path)
                phase[0] = "execute"
                t0 = time.process_time()
                be.execute(g)
                cpu["execute"] += time.process_time() - t0
                phase[0] = "other"
                n += 1
                if log is not None:
                    be.world.client.stopStateLogging(log)
                    for f in Path(path).parent.glob(Path(path).name + "*"):  # pybullet appends a suffix
                        bullet_timings(str(f), bt, bc)
                        f.unlink()
        print(f"physics {variant}: {n} attempts, execute {1000 * cpu['execute'] / n:.1f} ms CPU per attempt")
        for ph in ("verdict", "approach", "close", "lift", "hold", "settling after"):
            per_step = f", {1e6 * cpu[ph] / steps[ph]:.0f} us per step" if steps[ph] else ""
            print(f"  {ph:<15} {1000 * cpu[ph] / n:6.1f} ms, {steps[ph] / n:6.1f} steps per attempt{per_step}")
        fig.append(
            "variants",
            {
                "physics": variant,
                "attempts": n,
                "cpu_s_per_attempt": {ph: cpu[ph] / n for ph in cpu},
                "steps_per_attempt": {ph: steps[ph] / n for ph in steps},
                "bullet_us": dict(bt),
                "bullet_calls": dict(bc),
            },
        )
        if bt:
            total = bt["internalSingleStepSimulation"]
            print(
                f"  Bullet: steps {total / 1e3:.0f} ms (profiled), solver (processIslands) "
                f"{100 * bt['processIslands'] / total:.0f} %, collision detection "
                f"{100 * bt['performDiscreteCollisionDetection'] / total:.0f} %; contact rows: multibody "
                f"{bc['setupMultiBodyContactConstraint']:,}, multibody rolling friction "
                f"{bc['addMultiBodyRollingFrictionConstraint']:,}"
            )
