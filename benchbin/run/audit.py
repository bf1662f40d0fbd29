"""``benchbin audit``: is a protocol reproducible? Run a sample of its trials three times (in this
process, again in this process, and across worker processes) and compare every attempt.

Per attempt three things are compared, each with its owner:

- the observation the policy got (a hash of every view's float32 depth bytes, intrinsics, pose and
  the segmask): the backend's (heap, rendering, noise);
- the plan (its grasp, and a 6-DOF plan's world grasp, and q rounded to 1e-6, hashed): the policy's;
- the outcome (success, reason, objects lifted, before and after): the backend's execution.

Within a trial, once something differs the heap diverges and later attempts differ as a matter of
course, so only a trial's first difference is blamed: on the backend when the observation differs,
on the policy when the observation is the same and the plan differs, on the backend again when the
plan is the same and the outcome differs. The trials are chosen deterministically: per condition,
``trials`` trial indices drawn with a generator seeded by the protocol's seed, each run for every
policy (the heaps are paired as in a run).
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import registry
from ..errors import InputError
from .executor import run_jobs
from .jobs import TrialJob, derive_seed, expand

RUNS = ("in-process", "in-process again", "workers")
_ROUND = 6  # plan values are compared rounded to 1e-6 (metres, radians, pixels, q)


# -- what one run records -------------------------------------------------------------------------
def observation_hash(obs) -> str:
    h = hashlib.sha256()
    for view in obs.all_views():
        h.update(np.ascontiguousarray(view.depth, dtype="<f4").tobytes())
        h.update(json.dumps(view.intrinsics.to_dict(), sort_keys=True).encode())
        pose = None if view.camera_pose is None else np.round(np.asarray(view.camera_pose, float), 9).tolist()
        h.update(json.dumps(pose).encode())
    if obs.segmask is not None:
        h.update(np.ascontiguousarray(obs.segmask, dtype=np.uint8).tobytes())
    return h.hexdigest()[:16]


def plan_values(attempt: dict) -> list | None:
    p = attempt.get("plan")
    if p is None:
        return None
    values = [*p["center_px"], p["angle_rad"], p["depth_m"], p["width_m"], attempt["q"]]
    w = p.get("world")
    if w is not None:  # a 6-DOF plan: its world grasp too (the projection above drops the approach)
        values += [*w["center"], *w["axis"], *w["approach"]]
    return [round(float(v), _ROUND) + 0.0 for v in values]  # + 0.0: -0.0 and 0.0 alike


def plan_hash(attempt: dict) -> str | None:
    values = plan_values(attempt)
    return None if values is None else hashlib.sha256(json.dumps(values).encode()).hexdigest()[:16]


def audit_task(ctx, job: TrialJob):
    """An executor task: the trial, its attempts, and the hash of every observation a plan was made on."""
    from .trial import run_trial

    hashes: list[str] = []
    trial, attempts = run_trial(ctx, job, on_observe=lambda step, obs, backend: hashes.append(observation_hash(obs)))
    return trial.to_dict(), [a.to_dict() for a in attempts], hashes


def _signature(attempt: dict, obs_hash: str | None) -> dict:
    return {
        "observation": obs_hash,
        "plan": plan_hash(attempt),
        "outcome": {k: attempt[k] for k in ("success", "reason", "n_lifted", "objects_before", "objects_after")},
    }


# -- the comparison -------------------------------------------------------------------------------
@dataclass
class Difference:
    plugin: str  # "policy <label>" or "backend <name>"
    trial: str  # run key condition/trial/policy
    attempt: int | None  # None: the trials ended differently before any attempt differed
    what: str  # observation | plan | outcome | trial
    values: dict  # run name -> the value in that run

    def to_dict(self) -> dict:
        return {
            "plugin": self.plugin,
            "trial": self.trial,
            "attempt": self.attempt,
            "what": self.what,
            "values": self.values,
        }


@dataclass
class PluginRow:
    plugin: str
    kind: str  # policy | backend
    trials: int = 0
    attempts_compared: int = 0
    attempts_identical: int = 0
    differences: int = 0  # first differences blamed on it

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class AuditResult:
    protocol: str
    workers: int
    jobs: list[str]
    rows: list[PluginRow]
    differences: list[Difference]
    trial_errors: list[dict]
    seconds: dict = field(default_factory=dict)

    @property
    def attempts_compared(self) -> int:
        return sum(r.attempts_compared for r in self.rows if r.kind == "policy")

    @property
    def ok(self) -> bool:
        return not self.differences and self.attempts_compared > 0

    def nondeterministic(self) -> list[str]:
        return [r.plugin for r in self.rows if r.differences]

    def to_dict(self) -> dict:
        return {
            "ok": self.ok,
            "protocol": self.protocol,
            "runs": list(RUNS),
            "workers": self.workers,
            "trials": self.jobs,
            "attempts_compared": self.attempts_compared,
            "plugins": [r.to_dict() for r in self.rows],
            "nondeterministic": self.nondeterministic(),
            "differences": [d.to_dict() for d in self.differences],
            "trial_errors": self.trial_errors,
            "seconds": self.seconds,
        }


def _first_difference(
    key: str, policy_plugin: str, backend_plugin: str, runs: dict
) -> tuple[int, int, Difference | None]:
    """(attempts compared, attempts identical, the trial's first difference) over the runs of one trial."""
    sigs = {name: [_signature(a, h) for a, h in zip(r[1], r[2])] for name, r in runs.items()}
    n_max = max(len(s) for s in sigs.values())
    n_min = min(len(s) for s in sigs.values())
    compared = identical = 0
    first = None
    for i in range(n_max):
        if i < n_min:
            compared += 1
        here = {name: s[i] if i < len(s) else None for name, s in sigs.items()}
        if all(v == here[RUNS[0]] for v in here.values()):
            identical += 1
            continue
        if first is None:
            if any(v is None for v in here.values()):  # one run stopped earlier with nothing else different
                values = {
                    name: {
                        "attempts": len(runs[name][1]),
                        "stop_reason": runs[name][0]["stop_reason"],
                        "error": runs[name][0].get("error"),
                    }
                    for name in runs
                }
                first = Difference(_trial_blame(runs, policy_plugin, backend_plugin), key, i, "trial", values)
            else:
                for what, blame in (
                    ("observation", backend_plugin),
                    ("plan", policy_plugin),
                    ("outcome", backend_plugin),
                ):
                    if any(v[what] != here[RUNS[0]][what] for v in here.values()):
                        if what == "plan":
                            values = {name: plan_values(runs[name][1][i]) for name in runs}
                        else:
                            values = {name: v[what] for name, v in here.items()}
                        first = Difference(blame, key, i, what, values)
                        break
    if first is None and len({json.dumps([r[0]["stop_reason"], r[0].get("error")]) for r in runs.values()}) > 1:
        values = {name: {"stop_reason": r[0]["stop_reason"], "error": r[0].get("error")} for name, r in runs.items()}
        first = Difference(_trial_blame(runs, policy_plugin, backend_plugin), key, None, "trial", values)
    return compared, identical, first


def _trial_blame(runs: dict, policy_plugin: str, backend_plugin: str) -> str:
    """Who owns trials that ended differently: the backend when a run ended with its failure, else the policy."""
    if any((r[0].get("error") or "").startswith("backend failed") for r in runs.values()):
        return backend_plugin
    return policy_plugin


def sample_jobs(protocol, trials: int) -> list[TrialJob]:
    """``trials`` trial indices per condition (all of them when it has fewer), drawn with a generator
    seeded by the protocol's seed, each with every policy."""
    rng = np.random.default_rng(derive_seed(protocol.seed, "audit"))
    chosen = {}
    for cond in protocol.conditions:
        k = min(trials, cond.trials)
        chosen[cond.name] = set(int(t) for t in rng.choice(cond.trials, size=k, replace=False))
    return [j for j in expand(protocol) if j.trial in chosen[j.condition]]


def audit_protocol(protocol, source: str, trials: int = 3, workers: int = 2, on_run=None) -> AuditResult:
    """Run the sample three times and compare. ``on_run(name, n_jobs, seconds)`` is told of each run."""
    if protocol.dataset is not None or protocol.train is not None or protocol.classification is not None:
        raise InputError(
            f"{source}: audit needs a trial protocol (conditions and policies); this one makes a "
            "dataset, trains or classifies"
        )
    if trials < 1:
        raise InputError(f"--trials must be at least 1 (got {trials})")
    if workers < 2:
        raise InputError(
            f"--workers must be at least 2: the third run spreads the trials over worker processes (got {workers})"
        )
    backend_cls = registry.backends.load(protocol.backend.name)
    if backend_cls.max_workers is not None and backend_cls.max_workers < 2:
        raise InputError(
            f"{source}: backend {protocol.backend.name!r} runs {backend_cls.max_workers} trial at a "
            "time; the audit reruns trials across worker processes, which needs a simulator backend"
        )
    base_dir = Path(source).resolve().parent
    jobs = sample_jobs(protocol, trials)
    if len(jobs) < 2:
        raise InputError(
            f"{source}: the audit needs at least 2 trials to spread over workers (the sample has "
            f"{len(jobs)}); raise --trials or the protocol's trials"
        )
    workers = min(workers, len(jobs))
    results: dict[str, dict] = {}
    seconds = {}
    for name in RUNS:
        t0 = time.perf_counter()
        n = workers if name == "workers" else 1
        results[name] = {r[0]["run_key"]: r for r in run_jobs(protocol, base_dir, jobs, n, task=audit_task)}
        seconds[name] = round(time.perf_counter() - t0, 2)
        if on_run is not None:
            on_run(name, len(jobs), seconds[name])
    backend_plugin = f"backend {protocol.backend.name}"
    labels = {e.key: e.name for e in protocol.policy_entries()}
    rows = {label: PluginRow(f"policy {label}", "policy") for label in labels}
    backend_row = PluginRow(backend_plugin, "backend")
    differences, errors = [], []
    for job in jobs:
        runs = {name: results[name][job.key] for name in RUNS}
        row = rows[job.policy]
        row.trials += 1
        backend_row.trials += 1
        compared, identical, diff = _first_difference(job.key, row.plugin, backend_plugin, runs)
        for r in (row, backend_row):
            r.attempts_compared += compared
            r.attempts_identical += identical
        if diff is not None:
            differences.append(diff)
            (backend_row if diff.plugin == backend_plugin else row).differences += 1
        for name, (trial, _, _) in runs.items():
            if trial.get("error"):
                errors.append({"trial": job.key, "run": name, "error": trial["error"].splitlines()[0]})
    return AuditResult(
        protocol.name, workers, [j.key for j in jobs], [*rows.values(), backend_row], differences, errors, seconds
    )


def audit_text(result: AuditResult) -> str:
    """The table per plugin, then what differs (the first difference of each plugin), then the verdict."""
    lines = [
        f"audit of {result.protocol}: {len(result.jobs)} trials, each run {len(RUNS)} times ("
        f"{', '.join(RUNS[:2])}, across {result.workers} workers)",
        "",
        "| plugin | trials | attempts compared | identical | first differences | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for r in result.rows:
        verdict = "differs under the same seed" if r.differences else "reproducible"
        lines.append(
            f"| {r.plugin} | {r.trials} | {r.attempts_compared} | {r.attempts_identical} | {r.differences} "
            f"| {verdict} |"
        )
    shown = set()
    for d in result.differences:
        if d.plugin in shown:
            continue
        shown.add(d.plugin)
        where = f"trial {d.trial}, attempt {d.attempt}" if d.attempt is not None else f"trial {d.trial}"
        lines += ["", f"{d.plugin}: outputs differ under the same seed; first at {where} ({d.what}):"]
        lines += [f"  {name}: {json.dumps(v)}" for name, v in d.values.items()]
    if result.trial_errors:
        lines += ["", f"{len(result.trial_errors)} trial run(s) ended with an error:"]
        lines += [f"  {e['trial']} ({e['run']}): {e['error']}" for e in result.trial_errors[:10]]
    lines.append("")
    if result.ok:
        lines.append(f"reproducible: all {result.attempts_compared} attempts identical in the {len(RUNS)} runs")
    elif not result.differences:
        lines.append("nothing to compare: no attempt was made in the sampled trials")
    else:
        lines.append(f"NOT reproducible: {', '.join(result.nondeterministic())}")
    return "\n".join(lines)
