"""One trial: build the heap, then observe -> plan -> execute until the stop rule fires.

A policy that raises, or returns something that is not a GraspPlan, costs one failed attempt
(recorded with the message) and the trial goes on. A backend failure ends the trial as an error.
"""

from __future__ import annotations

import math
import time
import traceback
import uuid
from pathlib import Path

from ..backends import make_backend
from ..errors import BackendUnavailable, BenchbinError, PlanTimeoutError
from ..heaps.record import record_heap
from .heap_jobs import placed_heap
from ..objects import open_object_set
from ..policy import PolicyContext, make_policy
from ..sim.heap import sample_heap
from ..sim.stop import StopRule
from ..types import AttemptRecord, Grasp3D, GraspPlan, Outcome, TrialRecord
from .jobs import TrialJob, policy_seed
from .timeout import plan_within, replace_policy


class TrialContext:
    """Per-process state reused across trials: the backend, the policies and the object sets."""

    def __init__(self, protocol, base_dir: Path):
        self.protocol = protocol
        self.base_dir = Path(base_dir)
        self.run_dir: Path | None = None  # set by in_run_dir: where journaling backends write
        self._backend = None
        self._policies: dict = {}
        self._sets: dict = {}
        self.entries = {p.key: p for p in protocol.policy_entries()}
        self.conditions = {c.name: c for c in protocol.conditions}

    @property
    def backend(self):
        if self._backend is None:
            self._backend = make_backend(self.protocol)
        return self._backend

    def drop_backend(self) -> None:
        if self._backend is not None:
            try:
                self._backend.close()
            finally:
                self._backend = None

    def policy(self, label: str):
        if label not in self._policies:
            e = self.entries[label]
            self._policies[label] = make_policy(e.name, e.params, PolicyContext.from_protocol(self.protocol))
        return self._policies[label]

    def forget_policy(self, label: str) -> None:
        """Drop the cached policy object of ``label`` (the next ``policy(label)`` builds a new one)."""
        self._policies.pop(label, None)

    def object_set(self, condition=None):
        """The object set of a condition (None: the protocol's own ``objects``)."""
        spec = self.protocol.objects if condition is None else self.protocol.objects_for(condition)
        key = spec.model_dump_json()
        if key not in self._sets:
            self._sets[key] = open_object_set(spec, self.base_dir)
        return self._sets[key]

    def close(self) -> None:
        try:
            for policy in self._policies.values():  # out-of-process policies stop their children
                if hasattr(policy, "close"):
                    policy.close()
        finally:
            self._policies.clear()
            self.drop_backend()


def in_run_dir(ctx: TrialContext, job: TrialJob, task, run_dir: str):
    """``task(ctx, job)`` with ``ctx.run_dir`` set (the runner binds this with functools.partial)."""
    ctx.run_dir = Path(run_dir)
    return task(ctx, job)


def _check_plan(plan) -> str | None:
    if plan is None:
        return None
    if not isinstance(plan, GraspPlan):
        return f"plan() returned {type(plan).__name__}, expected GraspPlan or None"
    if not isinstance(plan.q, (int, float)) or not math.isfinite(plan.q) or not 0.0 <= plan.q <= 1.0:
        return f"plan() returned q = {plan.q!r}, expected a number in [0, 1]"
    if plan.grasp_world is not None and not isinstance(plan.grasp_world, Grasp3D):
        return f"plan() returned grasp_world = {type(plan.grasp_world).__name__}, expected Grasp3D or None"
    return None


def _random_state(policy) -> dict | None:
    get = getattr(policy, "random_state", None)  # a policy class not derived from Policy may have none
    return get() if get is not None else None


def run_trial(
    ctx: TrialContext, job: TrialJob, on_attempt=None, on_observe=None
) -> tuple[TrialRecord, list[AttemptRecord]]:
    """Run one trial, and then tell the backend it ended (``end_trial``: a rig gives its cell back)
    once its record is made; not when the trial stops unfinished (BackendUnavailable), so that
    ``--resume`` continues it."""
    began: list = []
    record, attempts = _run_trial(ctx, job, on_attempt, on_observe, began)
    for backend in began:
        end = getattr(backend, "end_trial", None)
        if end is not None:
            try:
                end()
            except BenchbinError as exc:  # the record stands; the rig's lease expires by itself
                record.info = {**record.info, "end_trial_error": f"{type(exc).__name__}: {exc}"}
    return record, attempts


def _run_trial(
    ctx: TrialContext, job: TrialJob, on_attempt, on_observe, began: list
) -> tuple[TrialRecord, list[AttemptRecord]]:
    """Run one trial. ``on_attempt(obs, plan, outcome, record)``, when given, sees every attempt
    with the observation it was planned on (dataset generation records crops from it).
    ``on_observe(step, obs, backend)``, when given, sees every observation before the policy plans
    on it, with the backend in that state (a replay recorder reads the heap's poses there); it must
    not change the backend."""
    t_start = time.perf_counter()
    protocol = ctx.protocol
    cond = ctx.conditions[job.condition]
    uid = uuid.uuid4().hex[:12]
    stop = StopRule.from_spec(protocol.stop)
    attempts: list[AttemptRecord] = []
    names: list[str] = []

    def trial_record(reason: str, n0: int, n_now: int, error: str | None = None, info=None) -> TrialRecord:
        return TrialRecord(
            job.key,
            uid,
            job.condition,
            job.trial,
            job.policy,
            job.seed,
            names,
            n0,
            n_now,
            len(attempts),
            sum(a.success for a in attempts),
            reason,
            time.perf_counter() - t_start,
            error,
            info or {},
        )

    try:
        objset = ctx.object_set(cond)
        if job.heap_source is not None:  # a recorded heap, placed by pose (benchbin/heaps/replay.py)
            heap, assets, files = placed_heap(ctx, objset, job)
            names[:] = [a.name for a in assets]
        else:
            heap = sample_heap(protocol, cond, objset.valid_names(), job.seed)
            names[:] = [objset.qualified(n) for n in heap.objects]
        policy = ctx.policy(job.policy)
        policy.reset(policy_seed(job.seed, job.policy))
        if job.heap_source is None:
            assets = [objset.asset(n) for n in heap.objects]
            files = [objset.source_files(n) for n in heap.objects]
        backend = ctx.backend
        journal = backend.begin_trial(job, uid, ctx.run_dir)  # a rig's: attempts on disk as they happen
        began.append(backend)
        obs = backend.reset(heap, assets)
        if getattr(heap, "scene", None) == "packed":  # heap.objects are its placement attempts: keep what stands
            names[:] = backend.object_names()
        heap_info = record_heap(ctx, job, backend, heap, assets, files)  # RUN_DIR/heaps/<condition>/<trial>.json
    except BackendUnavailable:
        ctx.drop_backend()
        raise  # the trial stays unfinished: --resume continues it
    except BenchbinError as exc:
        ctx.drop_backend()
        return trial_record("error", len(names), len(names), f"{type(exc).__name__}: {exc}"), attempts
    except Exception as exc:
        ctx.drop_backend()
        return trial_record(
            "error", len(names), len(names), f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"
        ), attempts
    n0 = backend.num_objects()
    info = {"backend": dict(getattr(backend, "stats", {})), "friction": heap.friction, **heap_info}
    if journal is not None:  # a resumed trial goes on from the attempts it already made
        uid, n0 = journal.uid, journal.n0
        attempts.extend(journal.attempts)
        if journal.policy_state is not None and hasattr(policy, "set_random_state"):
            policy.set_random_state(journal.policy_state)  # its draws go on where they stopped
    while True:
        n_before = backend.num_objects()
        reason = stop.check(n_before, len(attempts), stop.failures(attempts), attempts[-1].reason if attempts else None)
        if reason:
            return trial_record(reason, n0, n_before, info=info), attempts
        if policy.needs_state:
            obs.state = backend.state()
        if on_observe is not None:
            on_observe(len(attempts), obs, backend)
        policy.last_failure = None
        error, abandoned = None, False
        t0 = time.perf_counter()
        try:
            plan = plan_within(policy, obs, protocol.timing.plan_timeout_s)
        except Exception as exc:
            plan, error = None, f"{type(exc).__name__}: {exc}"
            abandoned = isinstance(exc, PlanTimeoutError) and exc.abandoned
        plan_time = time.perf_counter() - t0
        if error is None:
            error = _check_plan(plan)
        t1 = time.perf_counter()
        try:
            if error is not None:
                outcome = Outcome(False, "policy_error")
            elif plan is None:
                outcome = Outcome(False, "no_grasp", info={"detail": policy.last_failure or "policy returned no grasp"})
            else:
                plan.plan_time_s = plan_time
                if journal is not None:
                    journal.intend(len(attempts), plan, plan_time, n_before, _random_state(policy))
                outcome = backend.execute(plan.executed(obs.intrinsics, obs.camera_pose))
            exec_time = time.perf_counter() - t1
            n_after = backend.num_objects()
        except BackendUnavailable:
            ctx.drop_backend()
            raise
        except Exception as exc:
            ctx.drop_backend()
            msg = f"backend failed: {type(exc).__name__}: {exc}"
            return trial_record("error", n0, n_before, msg, info), attempts
        ok_plan = plan if error is None else None
        attempts.append(
            AttemptRecord(
                job.key,
                uid,
                job.condition,
                job.trial,
                job.policy,
                len(attempts),
                ok_plan.to_dict() if ok_plan is not None else None,
                float(ok_plan.q) if ok_plan is not None else None,
                plan_time,
                bool(outcome.success),
                outcome.reason,
                outcome.n_lifted,
                n_before,
                n_after,
                exec_time,
                error,
                {
                    **outcome.info,
                    **({"lifted": outcome.lifted} if outcome.lifted else {}),
                    **({"depth_scale": obs.info["depth_scale"]} if "depth_scale" in obs.info else {}),
                },
            )
        )
        if journal is not None:
            journal.record(attempts[-1], _random_state(policy))
        if on_attempt is not None:
            on_attempt(obs, ok_plan, outcome, attempts[-1])
        # after the attempt is recorded, so a failing plugin loses nothing; optional (a policy written
        # before the hook, not derived from Policy, has none); an abandoned policy is replaced below
        feedback = getattr(policy, "feedback", None)
        try:
            if feedback is not None and not abandoned:
                feedback(ok_plan, bool(outcome.success))
        except Exception as exc:
            return trial_record(
                "error", n0, n_after, f"policy {job.policy!r} failed in feedback: {type(exc).__name__}: {exc}", info
            ), attempts
        if abandoned:  # its plan still runs on a thread: the next attempt plans with a new policy object
            try:
                policy = replace_policy(ctx, job, len(attempts) - 1)
            except Exception as exc:
                return trial_record(
                    "error",
                    n0,
                    n_after,
                    f"policy could not be rebuilt after a plan timeout: {type(exc).__name__}: {exc}",
                    info,
                ), attempts
        try:  # once the attempt is recorded: a camera failing now loses no pick
            obs = backend.observe() if n_after else None
        except BackendUnavailable:
            ctx.drop_backend()
            raise
        except Exception as exc:
            ctx.drop_backend()
            return trial_record("error", n0, n_after, f"backend failed: {type(exc).__name__}: {exc}", info), attempts
