"""Synthetic run folders written through the real result store (RunStore), for the report's tests
and bench/perf/bench_report.py: no simulator, any size, seeded.

Each (condition, trial) has a heap difficulty shared by every policy (the paired design); a
policy's attempt succeeds with probability sigmoid(logit(rate) + heap_sd * difficulty). q is
informative (higher for successes), constant, or missing, per policy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchbin.protocol.schema import Protocol
from benchbin.results.store import RunStore
from benchbin.run.jobs import trial_seed


def protocol_dict(
    name="synthetic",
    seed=3,
    conditions=(("heap5", 5, 10),),
    policies=("a", "b"),
    max_attempts=20,
    consecutive_failures=5,
    cycle=7.2,
    execution="dynamic",
    report=None,
) -> dict:
    raw = {
        "benchbin": 2,
        "name": name,
        "seed": seed,
        "backend": {"name": "pybullet", "execution": execution},
        "objects": {"set": "primitives"},
        "conditions": [{"name": c, "heap": {"count": n}, "trials": t} for c, n, t in conditions],
        "stop": {"consecutive_failures": consecutive_failures, "max_attempts": max_attempts},
        "timing": {"robot_cycle_s": cycle},
        "policies": [p if isinstance(p, (str, dict)) else p for p in policies],
    }
    if report is not None:
        raw["report"] = report
    import json

    return json.loads(Protocol.model_validate(raw).model_dump_json())


def make_run(
    path: Path,
    rates: dict[str, float],
    *,
    q: dict[str, str] | None = None,
    heap_sd: float = 1.0,
    gen_seed: int = 0,
    no_grasp_p: float = 0.02,
    verdict: bool = False,
    skip: set[str] = (),
    **proto,
) -> Path:
    """Write a run of the policies ``rates`` (label -> success rate) to ``path``. ``q[label]``:
    "informative" (default), "constant" or "none". ``skip``: run keys to leave out (an incomplete
    run). ``verdict``: attempts carry ``info.model_verdict`` agreeing with the outcome 80 % of the time."""
    q = q or {}
    p = protocol_dict(policies=tuple(rates), **proto)
    jobs = [
        (c["name"], c["heap"]["count"], t, trial_seed(p["seed"], c["name"], t))
        for c in p["conditions"]
        for t in range(c["trials"])
    ]
    store = RunStore.create(
        path,
        {
            "name": p["name"],
            "protocol": p,
            "protocol_hash": "synthetic",
            "seed": p["seed"],
            "trial_seeds": {f"{c}/{t}": s for c, _, t, s in jobs},
            "n_jobs": len(jobs) * len(rates),
            "backend": {"name": "pybullet"},
            "created": "2026-01-01T00:00:00",
            "git_commit": None,
        },
    )
    rng = np.random.default_rng(gen_seed)
    stop = p["stop"]
    for cond, n0, t, seed in jobs:
        difficulty = rng.normal()
        for label, rate in rates.items():
            key = f"{cond}/{t}/{label}"
            if key in skip:
                continue
            uid = f"{int(rng.integers(2**62)):012x}"[-12:]
            logit = np.log(rate / (1 - rate)) + heap_sd * difficulty
            ps = 1 / (1 + np.exp(-logit))
            n, fails, attempts = n0, 0, []
            while n > 0 and fails < stop["consecutive_failures"] and len(attempts) < stop["max_attempts"]:
                plan_t = float(rng.lognormal(np.log(0.05), 0.5))
                if rng.random() < no_grasp_p:
                    ok, reason, qv, plan = False, "no_grasp", None, None
                else:
                    ok = bool(rng.random() < ps)
                    reason = "success" if ok else str(rng.choice(["missed", "slipped", "collision"]))
                    kind = q.get(label, "informative")
                    qv = {
                        "informative": float(np.clip(rng.beta(4, 2) if ok else rng.beta(2, 4), 0, 1)),
                        "constant": 0.5,
                        "none": None,
                    }[kind]
                    plan = {
                        "center_px": [320.0, 240.0],
                        "angle_rad": 0.0,
                        "depth_m": 0.7,
                        "width_m": 0.05,
                        "q": qv,
                        "plan_time_s": plan_t,
                    }
                info = {}
                if verdict and reason != "no_grasp":
                    info["model_verdict"] = ok if rng.random() < 0.8 else not ok
                before = n
                n -= int(ok)
                attempts.append(
                    {
                        "run_key": key,
                        "trial_uid": uid,
                        "condition": cond,
                        "trial": t,
                        "policy": label,
                        "attempt": len(attempts),
                        "plan": plan,
                        "q": qv,
                        "plan_time_s": plan_t,
                        "success": ok,
                        "reason": reason,
                        "n_lifted": int(ok),
                        "objects_before": before,
                        "objects_after": n,
                        "exec_time_s": 0.05,
                        "error": None,
                        "info": info,
                    }
                )
                fails = 0 if ok else fails + 1
            reason = (
                "cleared"
                if n == 0
                else ("consecutive_failures" if fails >= stop["consecutive_failures"] else "max_attempts")
            )
            trial = {
                "run_key": key,
                "trial_uid": uid,
                "condition": cond,
                "trial": t,
                "policy": label,
                "seed": seed,
                "objects": [f"primitives/o{i}" for i in range(n0)],
                "n_objects_initial": n0,
                "n_objects_remaining": n,
                "n_attempts": len(attempts),
                "n_successes": n0 - n,
                "stop_reason": reason,
                "wall_s": 1.0,
                "error": None,
                "info": {},
            }
            store.append(trial, attempts)
    store.close()
    return Path(path)
