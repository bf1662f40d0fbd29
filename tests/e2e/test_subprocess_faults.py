"""``subprocess`` policy children that misbehave: they hang, leave orphans, die mid-trial, write
garbage, print to stdout or speak another version of the pipe protocol."""

import os
import signal
import time
from pathlib import Path

import pytest

from benchbin.errors import PolicyProcessError
from benchbin.policy import make_policy
from benchbin.protocol import load_protocol
from benchbin.run.jobs import expand
from benchbin.run.trial import TrialContext, run_trial
from benchbin.types import Observation
from conftest import box_scene
from pipe_runs import FAULTS, pipe_protocol, pipe_trial


def test_a_hanging_child_times_out_is_killed_and_restarted(tmp_path):
    trial, attempts = pipe_trial(tmp_path, FAULTS + ["hang"], timeout=1.0, failures=3, attempts=3)
    assert [a.reason for a in attempts] == ["policy_error"] * 3
    first = attempts[0].error
    assert first.startswith("PlanTimeoutError: subprocess policy")
    assert "timed out after 1 s (params.timeout_s) waiting for the reply to plan request" in first
    assert "benchbin killed it" in first and "hanging on purpose" in first  # its stderr tail
    assert 1.0 <= attempts[0].plan_time_s < 4
    assert "timed out after 1 s" in attempts[1].error  # the restarted child hangs too
    assert attempts[2].error.startswith("PolicyProcessError:") and "not started again" in attempts[2].error
    assert attempts[2].plan_time_s < 0.5  # fails fast, without waiting for the 1 s limit
    assert trial.stop_reason == "consecutive_failures"


def _running_in_group(pgid: int) -> list[int]:
    """The pids of group ``pgid`` that still run (a zombie waiting for its reaper has ended)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:  # ended meanwhile
            continue
        state, _, pgrp = stat[stat.rindex(")") + 2 :].split()[:3]
        if int(pgrp) == pgid and state not in "ZX":
            pids.append(int(entry.name))
    return pids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
def test_a_child_that_exits_leaving_its_stdout_open_is_ended_whole_within_the_limit(tmp_path):
    """The child starts two processes that hold its stdout and exits 0: the plan times out at the
    limit, the whole process group is killed (no orphans) and the call takes the limit, not more."""
    pids_file = tmp_path / "pids"
    try:
        _, attempts = pipe_trial(
            tmp_path, FAULTS + ["orphans", str(pids_file)], timing={"plan_timeout_s": 1.5}, failures=1, attempts=1
        )
        leader = int(pids_file.read_text().split()[0])
        err = attempts[0].error
        assert err.startswith("PlanTimeoutError:") and "timed out after 1.5 s (timing.plan_timeout_s)" in err
        assert "the child exited with code 0 but a process it started kept its stdout open" in err
        assert "benchbin killed what it had started" in err and "left 2 processes behind" in err
        assert attempts[0].plan_time_s < 1.5 + 0.5
        for _ in range(40):  # SIGKILL was sent to the group; give the kernel a moment to end them
            if not _running_in_group(leader):
                break
            time.sleep(0.05)
        assert _running_in_group(leader) == []
    finally:  # on failure, leave nothing sleeping behind
        for pid in map(int, pids_file.read_text().split()[1:] if pids_file.exists() else []):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_plan_timeout_s_is_the_subprocess_policys_limit_when_shorter(tmp_path):
    _, attempts = pipe_trial(tmp_path, FAULTS + ["hang"], timeout=30, timing={"plan_timeout_s": 0.3}, failures=1)
    assert "timed out after 0.3 s (timing.plan_timeout_s)" in attempts[0].error
    assert attempts[0].plan_time_s < 3


def test_a_child_that_dies_mid_trial_is_restarted_once_then_fails_fast(tmp_path):
    trial, attempts = pipe_trial(tmp_path, FAULTS + ["exit-after", "1"], count=6, failures=10, attempts=6)
    reasons = [a.reason for a in attempts]
    assert reasons[0] != "policy_error" and reasons[2] != "policy_error"  # each process answers one plan
    assert reasons[1] == reasons[3] == reasons[4] == reasons[5] == "policy_error"
    assert "exited with code 3 before it answered plan request" in attempts[1].error
    assert "dying on purpose at plan 2" in attempts[1].error
    assert "exited with code 3" in attempts[3].error
    assert "not started again" in attempts[4].error and "exited with code 3" in attempts[4].error
    assert trial.stop_reason == "max_attempts" and len(attempts) == 6


def test_the_restart_budget_is_per_trial(tmp_path):
    proto = load_protocol(pipe_protocol(tmp_path, FAULTS + ["exit-after", "0"], trials=2, failures=10, attempts=3), [])
    ctx = TrialContext(proto, tmp_path)
    try:
        for job in expand(proto):
            _, attempts = run_trial(ctx, job)
            errors = [a.error for a in attempts]
            assert "exited with code 3" in errors[0] and "exited with code 3" in errors[1]  # then restarted
            assert "not started again" in errors[2]
    finally:
        ctx.close()


@pytest.mark.parametrize(
    "mode, message",
    [
        (
            "garbage",
            "malformed reply: the reply to plan request 3 is not a frame: its length prefix says 1936287860 "
            "bytes (over the 16777216-byte limit); the child wrote b'this is not a frame\\n'. Only frames may "
            "go to stdout: write logs to stderr",
        ),
        ("not-json", "malformed reply: a 5-byte frame that is not JSON"),
    ],
)
def test_garbage_on_stdout_is_a_malformed_reply_and_the_child_is_restarted(tmp_path, mode, message):
    _, attempts = pipe_trial(tmp_path, FAULTS + [mode], failures=3, attempts=3)
    assert all(a.reason == "policy_error" for a in attempts)
    assert message in attempts[0].error and attempts[0].error.startswith("PolicyProcessError: subprocess policy")
    assert message.replace("request 3", "request 6") in attempts[1].error  # a fresh child: hello 4, reset 5, plan 6
    assert "not started again" in attempts[2].error


def test_a_client_that_prints_to_stdout_is_told_so_at_the_hello():
    p = make_policy("subprocess", {"command": FAULTS + ["print"]})
    with pytest.raises(
        PolicyProcessError,
        match=r"the reply to hello request 1 is not a frame: .*the child wrote "
        r"b'load.*write logs to stderr",
    ):
        p.reset(0)


def test_a_wrong_version_is_refused_at_the_hello(tmp_path):
    p = make_policy("subprocess", {"command": FAULTS + ["version", "7"]})
    with pytest.raises(
        PolicyProcessError,
        match=r"version mismatch: benchbin speaks pipe protocol version\(s\) "
        r"\[1\], the child answered version 7",
    ):
        p.reset(0)
    trial, attempts = pipe_trial(tmp_path, FAULTS + ["version", "7"])  # in a run: the trial is an error, with it
    assert trial.stop_reason == "error" and not attempts
    assert trial.error.startswith("PolicyProcessError:") and "version mismatch" in trial.error


@pytest.mark.parametrize(
    "mode, message",
    [
        ("bad-q", "malformed plan reply: q must lie in [0, 1] (got 2.0)"),
        ("error", "the child reported an error for plan request {}: CUDA out of memory (on purpose)"),
    ],
)
def test_a_wrong_but_framed_reply_fails_the_attempt_and_keeps_the_child(mode, message):
    depth, intr, inside = box_scene()
    p = make_policy("subprocess", {"command": FAULTS + [mode]})
    try:
        p.reset(0)
        pid = p._child.pid
        for req_id in (3, 4, 5):  # no restart budget is spent: the child stays in step (hello 1, reset 2)
            with pytest.raises(PolicyProcessError) as e:
                p.plan(Observation(depth, intr, None, inside))
            assert message.format(req_id) in str(e.value)
        assert p._child is not None and p._child.pid == pid and p._child.alive()
    finally:
        p.close()
    assert not p._child
