"""What the rig server's endpoints do, apart from HTTP. One trial at a time, owned by one run
(``lease.py``), and one motion at a time. Every step is journaled (``state.py``) before it is
answered.

- ``reset`` starts a trial and answers with its lease. It is refused (409 ``cell_held``) while
  another trial's lease holds the cell, unless it carries that lease (the owner moving on). A
  retried reset (the same request id) gets the same answer, and the heap is not rebuilt.
- ``observe`` captures. ``seq`` numbers the captures of a trial, and a repeated ``seq`` gets the
  same bytes.
- ``execute``: the lease, the attempt number (one id per attempt) and the pose
  (``pose_limits.py``) are checked first, then the workspace box; a refused grasp moves nothing.
  Then it waits for the arm. Once the arm is its own it checks again that its trial is still the
  current one, in the same critical section, so a reset that ran meanwhile gets it refused 409
  with nothing moved. It journals ``begin``, moves, journals ``end``. A repeated id gets the
  stored answer (409 ``in_progress`` while it runs); the same id with another request gets 409
  ``id_conflict``.
- ``end`` (client) and ``release`` (operator) end the trial; ``stop`` halts the driver at once
  (no lock) and refuses executes until the next reset.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from ..versions import __version__
from ..errors import InputError
from ..types import Outcome
from .admission import admit_reset, owned_trial
from .cell_trial import CellTrial
from .driver import Driver, GraspCommand, TrialStart
from .driver_calls import call_driver, encode_capture, outcome_dict, outcome_problem
from .journal_replay import check_journal_head, replay_journal
from .lease import DEFAULT_IDLE_S, lease_matches, new_lease
from ..cell.pose_limits import PoseLimits, check_grasp_pose
from .state import StateLog
from ..cell.messages import PREFIX, PROTOCOL_VERSION, EndRequest, ExecuteRequest, Refused, ResetRequest, plain
from ..cell.workspace import WorkspaceBox

log = logging.getLogger("benchbin.rig")


class RigService:
    def __init__(
        self,
        driver: Driver,
        state: StateLog,
        workspace: WorkspaceBox,
        limits: PoseLimits,
        lease_idle_s: float = DEFAULT_IDLE_S,
    ):
        self.driver = driver
        self.state = state
        self.workspace = workspace
        self.limits = limits
        self.lease_idle_s = float(lease_idle_s)
        self.trial: CellTrial | None = None
        self.answers: dict[str, tuple[int, dict]] = {}
        self.requests: dict[str, dict] = {}  # id -> the execute request stored under it
        self.running: dict[str, ExecuteRequest] = {}  # ids admitted, waiting for or holding the motion
        self.stopped = False
        self._resetting: str | None = None  # request id of a reset waiting for the operator
        self._lock = threading.Lock()  # the state above
        self._motion = threading.Lock()  # one driver call at a time (stop excepted)
        self._obs_cache: tuple[str, int, bytes] | None = None
        self._driver_info = plain(driver.info())
        self._restore()

    # -- restart -----------------------------------------------------------------------------------
    def _restore(self) -> None:
        records = self.state.records
        if not records:
            self.state.append({"op": "server", "protocol": PROTOCOL_VERSION})
            return
        check_journal_head(self.state.path, records)
        replayed = replay_journal(records, self.lease_idle_s)
        self.trial, self.answers, self.requests = replayed.trial, replayed.answers, replayed.requests
        begun = replayed.begun
        if self.trial is None:
            return
        log.warning(
            "restoring trial %s (%d executes%s) from %s",
            self.trial.start.key,
            len(self.trial.executed),
            ", ended" if self.trial.ended else "",
            self.state.path,
        )
        self.driver.restore(self.trial.start, list(self.trial.ops), self.trial.n_objects)
        for req in begun.values():
            if self.trial is None or req.trial_uid != self.trial.start.uid:
                continue
            log.warning("execute %s was running when the server stopped; asking the driver what came of it", req.id)
            cmd = GraspCommand.from_request(req)
            t0 = time.perf_counter()
            outcome = self.driver.recover(cmd)
            problem = outcome_problem(self.driver, outcome)
            if problem:
                raise InputError(f"recovering execute {req.id}: {problem}")
            outcome.info = {**outcome.info, "recovered_after_restart": True}
            self._finish(req, outcome, time.perf_counter() - t0)

    # -- endpoints ---------------------------------------------------------------------------------
    def status(self) -> dict:
        with self._lock:
            t = self.trial
            trial = (
                None
                if t is None
                else {
                    "uid": t.start.uid,
                    "key": t.start.key,
                    "n_objects": t.n_objects,
                    "executed": list(t.executed),
                    "last_seq": t.last_seq,
                    "running": next(iter(self.running), None),
                    "ended": t.ended,
                    "held": t.holds(),
                    "idle_s": round(t.clock.idle_for(), 3),
                }
            )
            return {
                "protocol": PROTOCOL_VERSION,
                "server": "benchbin-rig",
                "benchbin": __version__,
                "driver": self._driver_info,
                "stopped": self.stopped,
                "trial": trial,
                "workspace_box_m": self.workspace.model_dump(),
                "pose_limits": self.limits.model_dump(),
                "lease_idle_s": self.lease_idle_s,
            }

    def reset(self, req: ResetRequest, lease: str | None) -> dict:
        with self._lock:
            answer = admit_reset(self.trial, req, lease, self._resetting, self.running)
            if answer is not None:
                return answer
            self._resetting = req.request_id
        try:
            with self._motion:
                with self._lock:
                    answer = admit_reset(self.trial, req, lease, self._resetting, self.running, waited=True)
                    if answer is not None:
                        return answer
                start = TrialStart.from_request(req)
                n = call_driver(self.driver, self.driver.start_trial, start)
                if not isinstance(n, (int, np.integer)) or n < 0:
                    raise Refused(
                        500,
                        "driver_error",
                        f"driver {self.driver.name!r} start_trial returned {n!r}, expected an object count >= 0",
                    )
                lease_id = new_lease()
                answer = {"trial_uid": req.trial_uid, "n_objects": int(n), "info": {}, "lease": lease_id}
                with self._lock:
                    old = self.trial
                    if old is not None and old.ended is None:
                        by = "next_trial" if lease_matches(lease, old.lease) else "expired"
                        self._end_trial(old, by, f"reset of trial {req.trial_key} ({req.trial_uid})")
                    self.state.append(
                        {"op": "reset", "request": req.model_dump(), "n_objects": int(n), "info": {}, "lease": lease_id}
                    )
                    self.trial = CellTrial(start, answer, req.request_id, lease_id, self.lease_idle_s)
                    self.stopped = False
                    self._obs_cache = None
                return answer
        finally:
            with self._lock:
                if self._resetting == req.request_id:
                    self._resetting = None

    def observe(self, trial_uid: str, seq: int, lease: str | None) -> bytes:
        with self._motion:
            with self._lock:
                t = owned_trial(self.trial, trial_uid, lease)
                cache = self._obs_cache
                if cache is not None and cache[0] == trial_uid and cache[1] == seq:
                    return cache[2]
                if t.last_seq is not None and seq < t.last_seq:
                    raise Refused(
                        409,
                        "stale_seq",
                        f"observation {seq} of trial {t.start.key} is older than the last one served ({t.last_seq})",
                    )
                t.clock.enter()
            try:
                cap = call_driver(self.driver, self.driver.capture)
                body = encode_capture(self.driver, cap, trial_uid, seq)
            finally:
                with self._lock:
                    t.clock.leave()
            with self._lock:
                self.state.append({"op": "observe", "trial_uid": trial_uid, "seq": seq})
                t.last_seq = seq
                t.ops.append(("observe", seq))
                self._obs_cache = (trial_uid, seq, body)
            return body

    def execute(self, req: ExecuteRequest, lease: str | None) -> tuple[int, dict]:
        asked = req.model_dump()
        with self._lock:
            if req.id in self.answers or req.id in self.running:
                stored = self.requests.get(req.id)
                if stored is not None and stored != asked:
                    raise Refused(
                        409,
                        "id_conflict",
                        f"execute id {req.id} was used for another request (trial "
                        f"{stored['trial_uid']}, attempt {stored['attempt']}); a retry must repeat the request "
                        "exactly, a new grasp needs a new id",
                    )
                if req.id in self.running:
                    raise Refused(409, "in_progress", f"execute {req.id} is running; ask GET {PREFIX}/execute/{req.id}")
                status, answer = self.answers[req.id]
                return status, {**answer, "repeated": True} if status == 200 else answer
            t = owned_trial(self.trial, req.trial_uid, lease)
            if self.stopped:
                raise Refused(409, "stopped", f"the rig was halted by POST {PREFIX}/stop; the next reset releases it")
            other = t.attempts.get(req.attempt)
            if other is not None:
                raise Refused(
                    409,
                    "attempt_taken",
                    f"attempt {req.attempt} of trial {t.start.key} is execute {other}; "
                    "one execute per attempt (a retry repeats that id)",
                )
            g = req.grasp
            why = check_grasp_pose(g.axis, g.approach, g.width_m, self.limits, require_unit=True)
            code = "unsafe_pose"
            if why is None:
                why = self.workspace.check_motion(g.center, g.approach, req.approach_m, req.lift_m)
                code = "out_of_workspace"
            if why:
                answer = {"error": code, "message": f"refused by the rig, nothing moved: {why}"}
                self.state.append({"op": "refused", "id": req.id, "status": 422, "answer": answer, "request": asked})
                self.answers[req.id] = (422, answer)
                self.requests[req.id] = asked
                t.attempts[req.attempt] = req.id
                return 422, answer
            self.running[req.id] = req
            self.requests[req.id] = asked
            t.attempts[req.attempt] = req.id
            t.clock.enter()
        try:
            return self._move(req, t, lease)
        finally:
            with self._lock:
                t.clock.leave()

    def _move(self, req: ExecuteRequest, t: CellTrial, lease: str | None) -> tuple[int, dict]:
        """The motion of an admitted execute: its trial checked again once the motion is ours, so a
        reset that ran meanwhile makes it 409 with nothing moved."""
        with self._motion:
            with self._lock:
                try:
                    if owned_trial(self.trial, req.trial_uid, lease) is not t:
                        raise Refused(409, "wrong_trial", f"trial {req.trial_uid} was replaced")
                    if self.stopped:
                        raise Refused(409, "stopped", f"the rig was halted by POST {PREFIX}/stop")
                except Refused as exc:
                    self.running.pop(req.id, None)
                    self.requests.pop(req.id, None)
                    if t.attempts.get(req.attempt) == req.id:
                        del t.attempts[req.attempt]
                    raise Refused(
                        exc.status,
                        exc.code,
                        f"{exc.message}; execute {req.id} waited for the arm meanwhile, and nothing moved",
                    ) from None
                self.state.append({"op": "begin", "request": req.model_dump()})
            cmd = GraspCommand.from_request(req)
            t0 = time.perf_counter()
            try:
                try:
                    outcome = call_driver(self.driver, self.driver.execute, cmd)
                except Refused as exc:
                    if exc.code != "stopped":
                        raise
                    # halted part-way: only the operator can say what came of it
                    outcome = self.driver.recover(cmd)
                    outcome.info = {**outcome.info, "halted": True}
            except Refused as exc:
                with self._lock:
                    answer = {"error": exc.code, "message": exc.message}
                    self.state.append({"op": "end", "id": req.id, "status": exc.status, "answer": answer})
                    self.answers[req.id] = (exc.status, answer)
                    self.running.pop(req.id, None)
                raise
            dt = time.perf_counter() - t0
            problem = outcome_problem(self.driver, outcome)
            if problem:
                with self._lock:
                    answer = {"error": "driver_error", "message": problem}
                    self.state.append({"op": "end", "id": req.id, "status": 500, "answer": answer})
                    self.answers[req.id] = (500, answer)
                    self.running.pop(req.id, None)
                raise Refused(500, "driver_error", problem)
            return 200, self._finish(req, outcome, dt, t)

    def end(self, req: EndRequest, lease: str | None) -> dict:
        """The owner says its trial is over; repeated, the same answer."""
        with self._lock:
            t = self.trial
            if (
                t is not None
                and t.start.uid == req.trial_uid
                and t.ended is not None
                and t.ended["by"] == "client"
                and lease_matches(lease, t.lease)
            ):
                return {"trial_uid": t.start.uid, "ended": t.ended}
            t = owned_trial(self.trial, req.trial_uid, lease)
            if any(r.trial_uid == t.start.uid for r in self.running.values()):
                raise Refused(409, "in_progress", f"trial {t.start.key} has an execute running; end it afterwards")
            self._end_trial(t, "client", req.reason)
            return {"trial_uid": t.start.uid, "ended": t.ended}

    def release(self, by: str, reason: str) -> dict:
        """The operator ends the current trial (``benchbin rig release``)."""
        with self._lock:
            t = self.trial
            if t is None or t.ended is not None:
                return {"released": None, "message": "no trial holds the cell"}
            self._end_trial(t, "operator", f"{reason} ({by})" if reason else f"released by {by}")
            log.warning("trial %s (%s) released by the operator %s: %s", t.start.key, t.start.uid, by, reason)
            return {"released": {"uid": t.start.uid, "key": t.start.key}, "ended": t.ended}

    def stop(self) -> dict:
        self.driver.stop()  # first, and without waiting for any lock
        with self._lock:
            self.stopped = True
            self.state.append({"op": "stop"})
        log.warning("stopped by POST %s/stop", PREFIX)
        return {"stopped": True}

    # -- helpers -----------------------------------------------------------------------------------
    def _end_trial(self, t: CellTrial, by: str, reason: str) -> None:
        t.ended = {"by": by, "reason": reason}
        self.state.append({"op": "end_trial", "trial_uid": t.start.uid, "by": by, "reason": reason})

    def execute_result(self, id: str) -> tuple[int, dict]:
        with self._lock:
            if id in self.answers:
                status, answer = self.answers[id]
                return status, {**answer, "repeated": True} if status == 200 else answer
            if id in self.running:
                return 202, {"id": id, "state": "running"}
        raise Refused(404, "unknown_execute", f"this rig has no execute {id}")

    def _finish(self, req: ExecuteRequest, outcome: Outcome, dt: float, t: CellTrial | None = None) -> dict:
        with self._lock:
            t = t or self.trial
            n = int(self.driver.num_objects())
            answer = {"id": req.id, "outcome": outcome_dict(outcome), "n_objects": n, "driver_s": dt, "repeated": False}
            self.state.append({"op": "end", "id": req.id, "status": 200, "answer": answer})
            self.answers[req.id] = (200, answer)
            self.running.pop(req.id, None)
            if t is not None and t.start.uid == req.trial_uid:
                t.executed.append(req.id)
                t.n_objects = n
                t.ops.append(("execute", GraspCommand.from_request(req), answer["outcome"]))
            return answer
