"""The ``rig`` backend: the backend contract over the rig wire protocol (benchbin/cell/messages.py).

Policies plan on the rig's depth images; the 4-DOF image grasp becomes a robot-frame pose through
the rig's calibration (the observation's camera_pose is robot_T_camera). The grasp is refused here
when its pose breaks the pose limits (benchbin/cell/pose_limits.py: the stricter of this config's
and the server's) or a waypoint leaves the protocol's workspace box, and is otherwise sent with an
execute id. The reset's lease goes with every later call of the trial, and ``end_trial`` gives the
cell back when the trial's record is made. Attempts go to the trial's journal
(benchbin/results/journal.py) as they happen: the intent before the execute is sent, the outcome
after; a resumed trial settles an open intent by asking the rig for that id's answer and continues
at the next attempt, with the lease from its journal (``resume.py``). An observation answer is
read back by ``observation.py``.
"""

from __future__ import annotations

import os
import secrets
import time
from pathlib import Path
from urllib.parse import quote

import numpy as np
from pydantic import ValidationError

from ...errors import BackendError, BackendUnavailable, InputError, ResultsError, RigError
from ...results.journal import AttemptJournal
from ...cell.auth import read_token_file
from ...cell.pose_limits import UNIT_TOL, PoseLimits, check_grasp_pose, unit_or_problem
from ...cell.messages import (
    LEASE_HEADER,
    PREFIX,
    PROTOCOL_VERSION,
    EndRequest,
    ExecuteRequest,
    GraspPose,
    ImageGrasp,
    OutcomeWire,
    ResetRequest,
    heap_digest,
)
from ...cell.workspace import default_box
from ...types import Grasp3D, Observation, Outcome
from ..base import Backend, BackendInfo
from .client import Answer, RigClient, check
from .config import RigConfig
from .observation import decode_observation_answer
from .resume import TrialResume


def client_token(config: RigConfig) -> str:
    if config.token_file is not None:
        return read_token_file(config.token_file)
    token = os.environ.get(config.token_env, "").strip()
    if not token:
        raise InputError(
            f"backend.params.token_env: the environment variable {config.token_env} is not set (it "
            "must hold the rig server's bearer token)"
        )
    return token


def _wire_unit(given, unit: np.ndarray) -> list[float]:
    """The policy's vector as it is when it is unit length within the server's tolerance (so a rig
    run computes what a direct run does, bit for bit), else normalised."""
    g = np.asarray(given, dtype=float)
    return (g if abs(float(np.linalg.norm(g)) - 1.0) <= UNIT_TOL / 10 else unit).tolist()


class RigBackend(TrialResume, Backend):
    """A physical robot cell (or ``rig serve --driver sim``) behind ``benchbin rig serve``."""

    Config = RigConfig
    grants_state = False
    max_workers = 1  # one cell: one trial at a time
    requires_external = "a rig server (benchbin rig serve)"  # the conformance suite skips it

    def __init__(self, protocol, config: RigConfig):
        super().__init__(protocol, config)
        self.client = RigClient(
            config.url, client_token(config), config.timeout_s, config.retries, config.backoff_s, config.ca_file
        )
        self.box = config.workspace_box_m or default_box(protocol)
        self.journal: AttemptJournal | None = None
        self._job = None
        self._uid: str | None = None
        self._seq = -1
        self._n = 0
        self._attempt = 0
        self._last_obs: Observation | None = None
        self._lease: str | None = None  # the current trial's
        self._ended_on_rig = False  # a resumed trial the rig already ended at our request
        self._limits: PoseLimits | None = None  # the stricter of ours and the server's, once known
        self.stats: dict = {}

    # -- talking to the rig ------------------------------------------------------------------------
    def _answer(self, ans: Answer, what: str) -> dict:
        hint = "backend.params.token_file" if self.config.token_file else f"${self.config.token_env}"
        return check(ans, self.config.url, what, hint)

    def _json(
        self,
        method: str,
        path: str,
        payload: dict | None = None,
        timeout=None,
        what: str = "",
        lease: str | None = None,
    ) -> dict:
        headers = {LEASE_HEADER: lease} if lease else None
        return self._answer(
            self.client.call(method, PREFIX + path, payload, timeout=timeout, what=what, headers=headers), what
        )

    def status(self) -> dict:
        ans = self.client.call("GET", PREFIX + "/status", what="status")
        if ans.status == 404:
            raise RigError(
                f"rig at {self.config.url} has no {PREFIX}/status: it speaks another wire protocol than "
                f"this benchbin ({PROTOCOL_VERSION}); run the same benchbin version on both sides"
            )
        st = self._answer(ans, "status")
        if st.get("protocol") != PROTOCOL_VERSION:
            raise RigError(
                f"rig at {self.config.url} speaks wire protocol {st.get('protocol')!r}; this benchbin "
                f"speaks {PROTOCOL_VERSION}"
            )
        if self._limits is None:
            self._limits = self._pose_limits(st)
        return st

    def _pose_limits(self, st: dict) -> PoseLimits:
        """The stricter of this config's limits (and the protocol's gripper) and the server's."""
        server = st.get("pose_limits") or {}
        try:
            return PoseLimits(
                max_tilt_deg=min(self.config.max_tilt_deg, float(server.get("max_tilt_deg", 90.0))),
                min_width_m=max(0.0, float(server.get("min_width_m", 0.0))),
                max_width_m=min(float(self.protocol.gripper.max_width_m), float(server.get("max_width_m", 1.0))),
            )
        except (ValueError, TypeError) as exc:
            raise RigError(
                f"rig at {self.config.url}: its pose limits {server} and this protocol's gripper "
                f"(max_width_m {self.protocol.gripper.max_width_m}) leave no grasp possible ({exc})"
            ) from None

    def info(self) -> BackendInfo:
        st = self.status()
        d = st.get("driver", {})
        return BackendInfo(
            name="rig",
            engine=f"rig driver {d.get('name', '?')}",
            version=str(st.get("benchbin", "?")),
            renderer=str(d.get("description", "")),
            execution=str(d.get("execution", "unknown")),
            params={
                "url": self.config.url,
                "wire_protocol": PROTOCOL_VERSION,
                "workspace_box_m": self.box.model_dump(),
                "server_workspace_box_m": st.get("workspace_box_m"),
                "driver": d,
                # sim.bin is physical here: the cell's own bin, recorded as the protocol states it
                "bin": None if self.protocol.sim.bin is None else self.protocol.sim.bin.model_dump(),
            },
        )

    def halt(self) -> None:
        """POST /v2/stop at once (one try): what a Ctrl-C during an execute sends."""
        try:
            self.client.call("POST", PREFIX + "/stop", {}, timeout=2.0, retries=0, what="stop")
        except BackendError:
            pass

    # -- a trial -----------------------------------------------------------------------------------
    def begin_trial(self, job, uid: str, run_dir: Path | None) -> AttemptJournal | None:
        self._job, self._uid, self._attempt = job, uid, 0
        if self.journal is not None:
            self.journal.close()
        self.journal = None
        if run_dir is not None:
            try:
                self.journal = AttemptJournal.open(run_dir, job, uid)
            except ResultsError as exc:
                raise BackendUnavailable(str(exc)) from None
            self._uid = self.journal.uid
        return self.journal

    def reset(self, heap, assets: list) -> Observation:
        if self._job is None:
            raise BackendError("the rig backend needs begin_trial(job, uid, run_dir) before reset")
        j = self.journal
        self._ended_on_rig = False
        if j is not None and j.n0 is not None:
            return self._resume(heap)
        if self._limits is None:
            self.status()
        rid = j.reset_request_id if j is not None and j.reset_request_id else secrets.token_hex(8)
        if j is not None and j.reset_request_id is None:
            j.resetting(rid)  # a run killed before the answer arrives retries this very reset
        req = ResetRequest(
            request_id=rid,
            trial_uid=self._uid,
            trial_key=self._job.key,
            condition=self._job.condition,
            seed=int(heap.seed),
            objects=list(heap.objects),
            heap_digest=heap_digest(heap),
        )
        # the lease of this run's previous trial, if it still holds the cell (an end that got no answer)
        ans = self._json(
            "POST",
            "/reset",
            req.model_dump(),
            timeout=self.config.reset_timeout_s,
            what=f"reset of trial {self._job.key}",
            lease=self._lease,
        )
        n0, lease = ans.get("n_objects"), ans.get("lease")
        if not isinstance(n0, int) or n0 < 0:
            raise RigError(f"rig at {self.config.url}: reset answered n_objects {n0!r}")
        if not isinstance(lease, str) or not lease:
            raise RigError(f"rig at {self.config.url}: reset answered no lease")
        self._lease = lease
        if j is not None:
            j.started(n0, lease)
        self._n, self._seq = n0, -1
        self.stats = {"n_objects_confirmed": n0}
        return self.observe()

    def _check_open(self) -> None:
        if self._ended_on_rig:
            raise BackendUnavailable(
                f"cannot continue trial {self._job.key if self._job else self._uid}: the rig ended it at this run's "
                f"request, yet its journal {self.journal.path if self.journal else ''} holds no finished trial; move "
                "that file away to start the trial over"
            )

    def observe(self) -> Observation:
        self._check_open()
        self._seq += 1
        what = f"observation {self._seq} of trial {self._job.key if self._job else '?'}"
        ans = self.client.call(
            "GET",
            f"{PREFIX}/observe?trial_uid={quote(self._uid)}&seq={self._seq}",
            what=what,
            headers={LEASE_HEADER: self._lease} if self._lease else None,
        )
        if ans.status != 200:
            self._answer(ans, what)
        m, self._last_obs = decode_observation_answer(ans, self.config.url, what)
        self._n = m.n_objects
        return self._last_obs

    def num_objects(self) -> int:
        return self._n

    def execute(self, grasp: Grasp3D) -> Outcome:
        self._check_open()
        vals = np.concatenate([grasp.center, grasp.axis, grasp.approach, [grasp.width_m]])
        if not np.isfinite(vals).all():
            return Outcome(False, "invalid_grasp", info={"detail": "grasp has NaN or infinite values"})
        g = self.protocol.gripper
        axis, why = unit_or_problem(grasp.axis, "grasp.axis")
        approach, why2 = unit_or_problem(grasp.approach, "grasp.approach")
        why = why or why2
        if why is None:
            if self._limits is None:
                self.status()
            why = check_grasp_pose(axis, approach, grasp.width_m, self._limits, require_unit=False)
        if why is None:
            why = self.box.check_motion(grasp.center, approach, g.approach_m, g.lift_m)
        if why:
            return Outcome(
                False, "invalid_grasp", info={"detail": f"refused before sending: {why}", "refused_by": "client"}
            )
        j = self.journal
        attempt = j.pending["attempt"] if j is not None and j.pending is not None else self._attempt
        image = None
        if self._last_obs is not None:
            image = ImageGrasp(**grasp.project(self._last_obs.intrinsics, self._last_obs.camera_pose).to_dict())
        req = ExecuteRequest(
            id=f"{self._uid}-a{attempt}-{secrets.token_hex(4)}",
            trial_uid=self._uid,
            attempt=attempt,
            grasp=GraspPose(
                center=grasp.center.tolist(),
                axis=_wire_unit(grasp.axis, axis),
                approach=_wire_unit(grasp.approach, approach),
                width_m=float(grasp.width_m),
            ),
            approach_m=g.approach_m,
            lift_m=g.lift_m,
            image_grasp=image,
        )
        if j is not None:
            j.sent(req.id, req.model_dump())
        self._attempt = attempt + 1
        what = f"execute {req.id} (attempt {attempt} of {self._job.key if self._job else '?'})"
        try:
            ans = self.client.call(
                "POST",
                PREFIX + "/execute",
                req.model_dump(),
                timeout=self.config.execute_timeout_s,
                what=what,
                headers={LEASE_HEADER: self._lease} if self._lease else None,
            )
            if ans.status == 409 and ans.json(what).get("error") == "in_progress":
                status, body = self._poll(req.id, must_exist=True)
            else:
                status, body = ans.status, ans
        except KeyboardInterrupt:
            self.halt()
            raise
        outcome, _, _ = self._outcome(status, body, what)
        return outcome

    def _poll(self, eid: str, must_exist: bool) -> tuple[int, Answer]:
        """GET /v2/execute/<id> until it is no longer running (202); returns (status, answer)."""
        deadline = time.monotonic() + self.config.execute_timeout_s
        wait = max(self.config.backoff_s, 0.05)
        what = f"result of execute {eid}"
        while True:
            ans = self.client.call("GET", f"{PREFIX}/execute/{quote(eid)}", what=what)
            if ans.status == 202:
                if time.monotonic() > deadline:
                    raise BackendUnavailable(
                        f"rig at {self.config.url}: execute {eid} still running after "
                        f"{self.config.execute_timeout_s} s; the trial is kept: --resume continues it"
                    )
                time.sleep(wait)
                wait = min(wait * 2, 5.0)
                continue
            if ans.status == 404 and not must_exist:
                return 404, ans
            return ans.status, ans

    def _outcome(self, status: int, ans: Answer, what: str = "execute") -> tuple[Outcome, int, float]:
        """(outcome, objects after, driver seconds) from an execute answer; a workspace refusal by the
        rig is an invalid grasp that moved nothing."""
        body = ans.json(what)
        if status == 422 and body.get("error") in ("out_of_workspace", "unsafe_pose"):
            return (
                Outcome(False, "invalid_grasp", info={"detail": body.get("message", ""), "refused_by": "rig"}),
                self._n,
                0.0,
            )
        body = self._answer(ans, what)
        try:
            o = OutcomeWire.model_validate(body.get("outcome"))
            n_after, dt = int(body["n_objects"]), float(body.get("driver_s") or 0.0)
        except (ValidationError, KeyError, TypeError, ValueError) as exc:
            raise RigError(f"rig at {self.config.url}: {what}: unusable answer ({exc})") from None
        self._n = n_after
        info = {**o.info, "rig": {"execute_id": body.get("id"), "driver_s": dt, "repeated": bool(body.get("repeated"))}}
        return Outcome(o.success, o.reason, o.n_lifted, list(o.lifted), info), n_after, dt

    def end_trial(self) -> None:
        """The trial's record is made: give the cell back (``POST /v2/end`` with the lease)."""
        if self._lease is None or self._uid is None:
            return
        lease, self._lease = self._lease, None
        if self.journal is not None and not self.journal.ending:
            self.journal.ended()
        try:
            self._json(
                "POST",
                "/end",
                EndRequest(trial_uid=self._uid, reason="the trial's record is made").model_dump(),
                what=f"end of trial {self._job.key if self._job else self._uid}",
                lease=lease,
            )
        except (RigError, BackendUnavailable):
            self._lease = lease  # the next reset carries it: the cell moves on to this run's next trial
            raise

    def close(self) -> None:
        if self.journal is not None:
            self.journal.close()
        self.client.close()
