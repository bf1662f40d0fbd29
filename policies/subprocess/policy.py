"""``subprocess``: a policy that runs in a process of its own, in any language or Python stack.

benchbin starts ``command`` once, greets it (``hello``, version negotiation), sends ``reset(seed)``
before every trial and one ``plan`` request per attempt over the pipe protocol of
``benchbin.wire.policy_pipe`` (README: "Out-of-process policies"). A child that hangs (past
``timeout_s`` or ``timing.plan_timeout_s``), exits, or breaks the framing is killed and the attempt is
a ``policy_error`` quoting its stderr tail; the next attempt starts it again (start, hello, reset with
the trial's seed), at most once per trial: after a second failure every further plan of that trial
fails at once with the reason. A well-framed reply that is wrong (q outside [0, 1], a missing field)
or an ``error`` reply fails that attempt only; the child keeps running.

The child gets benchbin's environment less its secrets (``benchbin.wire.child_env``: always
``BENCHBIN_RIG_TOKEN``, and every variable whose name holds TOKEN, SECRET, PASSWORD, AUTH...), then
``env`` on top; ``env_pass`` names withheld variables to pass anyway (never the rig token). Every
text taken from the child (its stderr tail, a malformed reply, an ``error`` reply's message, a null
grasp's reason, the strings of a plan's ``info``) has the withheld values redacted before it reaches
a record or a message. Killing the child kills its whole process group, and a failed call ends
within its limit and a fraction of a second (``benchbin.wire.child``).
"""

from __future__ import annotations

import os
import time

from benchbin import __version__
from benchbin.errors import InputError, PlanTimeoutError, PolicyProcessError
from benchbin.policy import Policy
from benchbin.types import Grasp3D, GraspPlan, Observation
from benchbin.wire import policy_pipe as pipe
from benchbin.wire.child import Child, ChildFailed
from benchbin.wire.child_env import Redactor, child_environment

from .config import SubprocessConfig


class SubprocessPolicy(Policy):
    name = "subprocess"
    Config = SubprocessConfig
    enforces_plan_timeout = True  # the harness's timing.plan_timeout_s becomes our own limit

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self._child: Child | None = None
        self._seed: int | None = None
        self._ids = 0
        self._restarts = 0  # in this trial
        self._given_up: str | None = None  # set after the restarted child failed too
        self._plan_timeout_s: float | None = None
        self.child_hello: dict | None = None  # the child's hello reply (its name and info)
        self._version = pipe.VERSIONS[-1]  # negotiated in the hello
        self._redactor = Redactor()  # the running child's secrets, set at every start

    # -- the harness's hooks ------------------------------------------------------------------------
    def set_plan_timeout(self, seconds: float | None) -> None:
        self._plan_timeout_s = seconds

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self._seed, self._restarts, self._given_up = int(seed), 0, None
        if self._child is None:
            self._start()
        self._send_reset()

    def plan(self, obs: Observation) -> GraspPlan | None:
        if self._given_up is not None:
            raise self._error(
                f"{self._who()}: not started again: the child already failed after its restart in this trial "
                f"(at most one restart per trial); its last failure: {self._given_up}"
            )
        if self._child is None:
            if self._seed is None:  # plan without reset: the seed a fresh Policy has
                self.reset(0)
            else:
                self._restarts += 1
                self._start()
                self._send_reset()
        limit, source = self.config.timeout_s, "params.timeout_s"
        if self._plan_timeout_s is not None and self._plan_timeout_s < limit:
            limit, source = self._plan_timeout_s, "timing.plan_timeout_s"
        reply = self._roundtrip(pipe.plan_request(self._next_id(), obs, self._version), "plan", limit, source)
        try:
            grasp, q, info, reason = pipe.parse_plan(reply)
        except pipe.ReplyError as exc:  # well framed, so the child is still in step: it keeps running
            raise self._error(f"{self._who()}: malformed plan reply: {exc}") from None
        info = self._redactor.value(info)  # it goes on with the plan (replays, on_attempt hooks)
        if grasp is None:
            self.last_failure = self._redactor.text(reason)
            return None
        if isinstance(grasp, Grasp3D):  # 6-DOF, world frame: executed as given, recorded with its projection
            if obs.camera_pose is None:
                raise self._error(
                    f"{self._who()}: replied with a world-frame grasp (center_m), but this "
                    "observation has no camera pose (an image from elsewhere): reply in pixels"
                )
            return GraspPlan.from_world(grasp, q, obs.intrinsics, obs.camera_pose, info=info)
        return GraspPlan(grasp, q, info=info)

    def close(self) -> None:
        if self._child is not None:
            self._child.close(pipe.bye_request(self._next_id(), self._version))
            self._child = None

    # -- the child ----------------------------------------------------------------------------------
    def _next_id(self) -> int:
        self._ids += 1
        return self._ids

    def _who(self) -> str:
        pid = f" (pid {self._child.pid})" if self._child is not None else ""
        return f"subprocess policy {self.config.command!r}{pid}"

    def _start(self) -> None:
        try:
            env, secrets = child_environment(
                os.environ, self.config.env, self.config.env_pass, getattr(self.context, "token_env", ())
            )
        except InputError as exc:  # the config's validators refuse this already
            self._failed(f"{self._who()}: params.{exc}")
        self._redactor = Redactor(secrets)
        try:
            self._child = Child(self.config.command, env=env, cwd=self.config.cwd, redactor=self._redactor)
        except OSError as exc:
            self._failed(f"{self._who()}: could not start the child: {type(exc).__name__}: {exc}")
        reply = self._roundtrip(
            pipe.hello_request(self._next_id(), __version__),
            "hello",
            self.config.startup_timeout_s,
            "params.startup_timeout_s",
        )
        try:
            self._version = pipe.check_hello(reply)
        except pipe.VersionMismatch as exc:
            self._kill(f"{self._who()}: {exc}")
        self.child_hello = self._redactor.value(reply)

    def _send_reset(self) -> None:
        self._roundtrip(
            pipe.reset_request(self._next_id(), self._seed, self._version),
            "reset",
            self.config.timeout_s,
            "params.timeout_s",
        )

    def _roundtrip(self, data: bytes, kind: str, timeout_s: float, source: str) -> dict:
        req_id = self._ids
        what = f"{kind} request {req_id}"
        deadline = time.monotonic() + timeout_s
        limit = f"{timeout_s:g} s ({source})"
        try:
            self._child.send(data, deadline, what, limit)
            return pipe.check_reply(self._child.recv(deadline, what, limit), kind, req_id)
        except pipe.ChildReportedError as exc:
            if kind == "hello":
                self._kill(f"{self._who()}: the child refused the hello: {exc}", until=deadline)
            raise self._error(f"{self._who()}: the child reported an error for {what}: {exc}") from None
        except ChildFailed as exc:
            self._kill(f"{self._who()}: {exc}", timed_out=exc.timed_out, until=deadline)
        except pipe.ReplyError as exc:  # the stream is out of step: the child cannot be trusted any more
            self._kill(f"{self._who()}: malformed reply: {exc}", until=deadline)

    def _kill(self, message: str, timed_out: bool = False, until: float | None = None):
        """Kill the child's process group and raise ``message`` with its stderr tail; the waits end
        by ``until`` (the failed call's deadline) or soon after it (``Child.kill``)."""
        child, self._child = self._child, None
        alive = child.alive()
        hit = child.kill(until)
        killed = (
            "; benchbin killed it" if alive else "; benchbin killed what it had started, which still ran" if hit else ""
        )
        tail = child.stderr_tail()
        text = f"{message}{killed}" + (f"; its stderr ends:\n{tail}" if tail else "; its stderr was empty")
        self._failed(text, timed_out)

    def _error(self, message: str) -> PolicyProcessError:
        """The error for ``message``, with the child's secrets redacted."""
        return PolicyProcessError(self._redactor.text(message))

    def _failed(self, message: str, timed_out: bool = False):
        message = self._redactor.text(message)
        if self._restarts >= 1:
            self._given_up = message
        if timed_out:
            raise PlanTimeoutError(message)
        raise PolicyProcessError(message)
