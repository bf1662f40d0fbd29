"""What the rig server's endpoints do, apart from HTTP: one trial at a time, one motion at a time,
every step journaled (``state.py``) before it is answered.

- ``reset`` starts a trial (a repeated reset of the current trial, before any execute, gets the
  same answer without rebuilding the heap).
- ``observe`` captures; ``seq`` numbers the captures of a trial, and a repeated ``seq`` gets the
  same bytes.
- ``execute`` refuses a grasp outside the server's workspace box unmoved, journals ``begin``,
  moves, journals ``end``; a repeated id gets the stored answer (409 ``in_progress`` while it runs).
- ``stop`` halts the driver at once (no lock) and refuses executes until the next reset.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from .. import __version__
from ..errors import InputError
from ..types import REASONS, Outcome
from .driver import Capture, Driver, GraspCommand, TrialStart
from .state import StateLog
from .wire import PROTOCOL_VERSION, ExecuteRequest, Refused, ResetRequest, check_pose, encode_observation, plain
from .workspace import WorkspaceBox

log = logging.getLogger("benchbin.rig")


def outcome_dict(o: Outcome) -> dict:
    return {"success": bool(o.success), "reason": str(o.reason), "n_lifted": int(o.n_lifted),
            "lifted": [str(x) for x in o.lifted], "info": plain(o.info)}


class _Trial:
    def __init__(self, start: TrialStart, answer: dict):
        self.start = start
        self.answer = answer
        self.n_objects = int(answer["n_objects"])
        self.executed: list[str] = []  # ids the driver carried out, in order
        self.last_seq: int | None = None
        self.ops: list[tuple] = []  # ("observe", seq) / ("execute", GraspCommand, outcome dict)


class RigService:
    def __init__(self, driver: Driver, state: StateLog, workspace: WorkspaceBox):
        self.driver = driver
        self.state = state
        self.workspace = workspace
        self.trial: _Trial | None = None
        self.answers: dict[str, tuple[int, dict]] = {}
        self.running: dict[str, ExecuteRequest] = {}
        self.stopped = False
        self._lock = threading.Lock()  # the state above
        self._motion = threading.Lock()  # one driver call at a time (stop excepted)
        self._obs_cache: tuple[str, int, bytes] | None = None
        self._driver_info = plain(driver.info())
        self._restore()

    # -- restart -----------------------------------------------------------------------------------
    def _restore(self) -> None:
        begun: dict[str, ExecuteRequest] = {}
        for rec in self.state.records:
            op = rec.get("op")
            if op == "reset":
                req = ResetRequest.model_validate(rec["request"])
                self.trial = _Trial(TrialStart.from_request(req), {"trial_uid": req.trial_uid,
                                                                   "n_objects": rec["n_objects"],
                                                                   "info": rec.get("info", {})})
            elif op == "observe" and self.trial is not None and rec["trial_uid"] == self.trial.start.uid:
                self.trial.last_seq = rec["seq"]
                self.trial.ops.append(("observe", rec["seq"]))
            elif op == "begin":
                req = ExecuteRequest.model_validate(rec["request"])
                begun[req.id] = req
            elif op in ("end", "refused"):
                self.answers[rec["id"]] = (rec["status"], rec["answer"])
                req = begun.pop(rec["id"], None)
                if op == "end" and rec["status"] == 200 and req is not None and self.trial is not None \
                        and req.trial_uid == self.trial.start.uid:
                    self.trial.executed.append(req.id)
                    self.trial.n_objects = rec["answer"]["n_objects"]
                    self.trial.ops.append(("execute", GraspCommand.from_request(req), rec["answer"]["outcome"]))
        if self.trial is None:
            return
        log.warning("restoring trial %s (%d executes) from %s", self.trial.start.key, len(self.trial.executed),
                    self.state.path)
        self.driver.restore(self.trial.start, list(self.trial.ops), self.trial.n_objects)
        for req in begun.values():
            if self.trial is None or req.trial_uid != self.trial.start.uid:
                continue
            log.warning("execute %s was running when the server stopped; asking the driver what came of it", req.id)
            cmd = GraspCommand.from_request(req)
            t0 = time.perf_counter()
            outcome = self.driver.recover(cmd)
            problem = self._bad_outcome(outcome)
            if problem:
                raise InputError(f"recovering execute {req.id}: {problem}")
            outcome.info = {**outcome.info, "recovered_after_restart": True}
            self._finish(req, outcome, time.perf_counter() - t0)

    # -- endpoints ---------------------------------------------------------------------------------
    def status(self) -> dict:
        with self._lock:
            t = self.trial
            trial = None if t is None else {
                "uid": t.start.uid, "key": t.start.key, "n_objects": t.n_objects, "executed": list(t.executed),
                "last_seq": t.last_seq, "running": next(iter(self.running), None),
            }
            return {"protocol": PROTOCOL_VERSION, "server": "benchbin-rig", "benchbin": __version__,
                    "driver": self._driver_info, "stopped": self.stopped, "trial": trial,
                    "workspace_box_m": self.workspace.model_dump()}

    def reset(self, req: ResetRequest) -> dict:
        with self._motion:
            with self._lock:
                t = self.trial
                if t is not None and t.start.uid == req.trial_uid:
                    if t.executed or self.running:
                        raise Refused(409, "trial_under_way", f"trial {t.start.key} ({t.start.uid}) has "
                                      f"{len(t.executed)} executes on this rig: resume it, do not reset it")
                    return t.answer
            start = TrialStart.from_request(req)
            n = self._call(self.driver.start_trial, start)
            if not isinstance(n, (int, np.integer)) or n < 0:
                raise Refused(500, "driver_error", f"driver {self.driver.name!r} start_trial returned {n!r}, "
                              "expected an object count >= 0")
            answer = {"trial_uid": req.trial_uid, "n_objects": int(n), "info": {}}
            with self._lock:
                self.state.append({"op": "reset", "request": req.model_dump(), "n_objects": int(n), "info": {}})
                self.trial = _Trial(start, answer)
                self.stopped = False
                self._obs_cache = None
            return answer

    def observe(self, trial_uid: str, seq: int) -> bytes:
        with self._motion:
            with self._lock:
                t = self._current(trial_uid)
                cache = self._obs_cache
                if cache is not None and cache[0] == trial_uid and cache[1] == seq:
                    return cache[2]
                if t.last_seq is not None and seq < t.last_seq:
                    raise Refused(409, "stale_seq", f"observation {seq} of trial {t.start.key} is older than the "
                                  f"last one served ({t.last_seq})")
            cap = self._call(self.driver.capture)
            body = self._encode(cap, trial_uid, seq)
            with self._lock:
                self.state.append({"op": "observe", "trial_uid": trial_uid, "seq": seq})
                t.last_seq = seq
                t.ops.append(("observe", seq))
                self._obs_cache = (trial_uid, seq, body)
            return body

    def execute(self, req: ExecuteRequest) -> tuple[int, dict]:
        with self._lock:
            if req.id in self.answers:
                status, answer = self.answers[req.id]
                return status, {**answer, "repeated": True} if status == 200 else answer
            if req.id in self.running:
                raise Refused(409, "in_progress", f"execute {req.id} is running; ask GET /v1/execute/{req.id}")
            t = self._current(req.trial_uid)
            if self.stopped:
                raise Refused(409, "stopped", "the rig was halted by POST /v1/stop; the next reset releases it")
            why = self.workspace.check_motion(req.grasp.center, req.grasp.approach, req.approach_m, req.lift_m)
            if why:
                answer = {"error": "out_of_workspace", "message": f"refused by the rig, nothing moved: {why}"}
                self.state.append({"op": "refused", "id": req.id, "status": 422, "answer": answer})
                self.answers[req.id] = (422, answer)
                return 422, answer
            self.state.append({"op": "begin", "request": req.model_dump()})
            self.running[req.id] = req
        cmd = GraspCommand.from_request(req)
        try:
            with self._motion:
                t0 = time.perf_counter()
                try:
                    outcome = self._call(self.driver.execute, cmd)
                except Refused as exc:
                    if exc.code != "stopped":
                        raise
                    # halted part-way: only the operator can say what came of it
                    outcome = self.driver.recover(cmd)
                    outcome.info = {**outcome.info, "halted": True}
                dt = time.perf_counter() - t0
        except Refused as exc:
            with self._lock:
                answer = {"error": exc.code, "message": exc.message}
                self.state.append({"op": "end", "id": req.id, "status": exc.status, "answer": answer})
                self.answers[req.id] = (exc.status, answer)
                self.running.pop(req.id, None)
            raise
        problem = self._bad_outcome(outcome)
        if problem:
            with self._lock:
                answer = {"error": "driver_error", "message": problem}
                self.state.append({"op": "end", "id": req.id, "status": 500, "answer": answer})
                self.answers[req.id] = (500, answer)
                self.running.pop(req.id, None)
            raise Refused(500, "driver_error", problem)
        return 200, self._finish(req, outcome, dt, t)

    def _bad_outcome(self, o) -> str | None:
        name = self.driver.name
        if not isinstance(o, Outcome):
            return f"driver {name!r} execute() returned {type(o).__name__}, expected an Outcome"
        if o.reason not in REASONS or bool(o.success) != (o.reason == "success"):
            return (f"driver {name!r} returned success={o.success!r} with reason {o.reason!r}; reasons are "
                    f"{', '.join(REASONS)} and only 'success' succeeds")
        if not isinstance(o.n_lifted, (int, np.integer)) or o.n_lifted < 0:
            return f"driver {name!r} returned n_lifted={o.n_lifted!r}"
        return None

    def execute_result(self, id: str) -> tuple[int, dict]:
        with self._lock:
            if id in self.answers:
                status, answer = self.answers[id]
                return status, {**answer, "repeated": True} if status == 200 else answer
            if id in self.running:
                return 202, {"id": id, "state": "running"}
        raise Refused(404, "unknown_execute", f"this rig has no execute {id}")

    def stop(self) -> dict:
        self.driver.stop()  # first, and without waiting for any lock
        with self._lock:
            self.stopped = True
            self.state.append({"op": "stop"})
        log.warning("stopped by POST /v1/stop")
        return {"stopped": True}

    # -- helpers -----------------------------------------------------------------------------------
    def _current(self, trial_uid: str) -> _Trial:
        t = self.trial
        if t is None:
            raise Refused(409, "no_trial", "this rig has no trial under way: POST /v1/reset first")
        if t.start.uid != trial_uid:
            raise Refused(409, "wrong_trial", f"this rig is running trial {t.start.key} ({t.start.uid}), not "
                          f"{trial_uid}: one trial at a time (run rig protocols with --workers 1)")
        return t

    def _call(self, fn, *args):
        """A driver call; a driver's input error is a refusal (409), anything else a 500."""
        try:
            return fn(*args)
        except Refused:
            raise
        except InputError as exc:
            raise Refused(409, "driver_refused", f"{self.driver.name}: {exc}") from None
        except Exception as exc:
            log.exception("driver %s failed", self.driver.name)
            raise Refused(500, "driver_error", f"{self.driver.name}: {type(exc).__name__}: {exc}") from None

    def _finish(self, req: ExecuteRequest, outcome: Outcome, dt: float, t: _Trial | None = None) -> dict:
        with self._lock:
            t = t or self.trial
            n = int(self.driver.num_objects())
            answer = {"id": req.id, "outcome": outcome_dict(outcome), "n_objects": n, "driver_s": dt,
                      "repeated": False}
            self.state.append({"op": "end", "id": req.id, "status": 200, "answer": answer})
            self.answers[req.id] = (200, answer)
            self.running.pop(req.id, None)
            if t is not None and t.start.uid == req.trial_uid:
                t.executed.append(req.id)
                t.n_objects = n
                t.ops.append(("execute", GraspCommand.from_request(req), answer["outcome"]))
            return answer

    def _encode(self, cap: Capture, trial_uid: str, seq: int) -> bytes:
        def bad(what: str):
            return Refused(500, "driver_error", f"driver {self.driver.name!r} capture(): {what}")

        if not isinstance(cap, Capture):
            raise bad(f"returned {type(cap).__name__}, expected Capture")
        depth = np.asarray(cap.depth)
        intr = cap.intrinsics
        if depth.ndim != 2 or depth.dtype.kind != "f":
            raise bad(f"depth must be an H x W float array, got shape {depth.shape} dtype {depth.dtype}")
        if depth.shape != (intr.height, intr.width):
            raise bad(f"depth is {depth.shape[0]}x{depth.shape[1]} but the intrinsics say {intr.height}x{intr.width}")
        try:
            pose = check_pose(cap.camera_pose, "camera_pose")
        except ValueError as exc:
            raise bad(str(exc)) from None
        mask = None if cap.segmask is None else np.asarray(cap.segmask, dtype=bool)
        if mask is not None and mask.shape != depth.shape:
            raise bad(f"segmask shape {mask.shape} differs from the depth's {depth.shape}")
        meta = {"trial_uid": trial_uid, "seq": seq, "intrinsics": intr.to_dict(), "camera_pose": pose.tolist(),
                "n_objects": int(self.driver.num_objects()),
                "bin_box_px": None if cap.bin_box_px is None else [int(x) for x in cap.bin_box_px],
                "info": plain(cap.info)}
        try:
            return encode_observation(meta, depth, mask)
        except (TypeError, ValueError) as exc:
            raise bad(f"capture info is not JSON ({exc})") from None
