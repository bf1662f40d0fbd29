"""The ``subprocess`` policy and the pipe protocol: full runs through the reference client, and
children that hang, die, write garbage or speak another version."""

import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from benchbin.errors import PolicyProcessError, ProtocolError
from benchbin.policy import make_policy
from benchbin.protocol import load_protocol
from benchbin.run.jobs import expand
from benchbin.run.trial import TrialContext, run_trial
from benchbin.types import CameraIntrinsics, Observation, View
from benchbin.wire import policy_pipe as pipe
from conftest import ROOT, box_scene, write

CLIENT = [sys.executable, "-m", "benchbin.wire.pipe_client"]
FAULTS = [sys.executable, str(ROOT / "tests" / "pipe_faults.py")]

PROTO = """
benchbin: 2
name: {name}
seed: 5
backend: {{name: pybullet, execution: {execution}}}
objects: {{set: primitives}}
conditions:
  - {{name: h3, heap: {{count: {count}}}, trials: {trials}}}
stop: {{consecutive_failures: {failures}, max_attempts: {attempts}}}
timing: {timing}
policies:
  - {{name: subprocess, label: {label}, params: {{command: {command}, timeout_s: {timeout}}}}}
"""


def _proto(
    tmp_path,
    command,
    name="pipe",
    execution="quasi_static",
    count=3,
    trials=1,
    failures=3,
    attempts=4,
    timing="{}",
    label="pipe",
    timeout=10,
):
    return write(
        tmp_path / f"{name}.yaml",
        PROTO.format(
            name=name,
            execution=execution,
            count=count,
            trials=trials,
            failures=failures,
            attempts=attempts,
            timing=timing,
            label=label,
            command=json.dumps(command),
            timeout=timeout,
        ),
    )


def _trial(tmp_path, command, **kw):
    proto = load_protocol(_proto(tmp_path, command, **kw), [])
    ctx = TrialContext(proto, tmp_path)
    try:
        return run_trial(ctx, expand(proto)[0])
    finally:
        ctx.close()


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(l) for l in path.read_text().splitlines() if l.strip()]


def _strip(rows):
    keep = ("run_key", "attempt", "success", "reason", "n_lifted", "objects_before", "objects_after", "error", "q")
    return [
        {**{k: r[k] for k in keep}, "plan": {**r["plan"], "plan_time_s": None} if r["plan"] else None} for r in rows
    ]


# -- full runs through the reference client ---------------------------------------------------------
def test_a_run_through_the_reference_client_is_complete_and_reproducible(cli, tmp_path):
    proto = _proto(tmp_path, CLIENT, trials=2)
    runs = {}
    for name, workers in (("a", 1), ("b", 1), ("c", 2)):
        code, out, err = cli("run", proto, "--out", tmp_path / name, "--workers", workers, "--no-progress")
        assert code == 0, err
        runs[name] = sorted(_jsonl(tmp_path / name / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"]))
    a = runs["a"]
    assert {r["run_key"] for r in a} == {"h3/0/pipe", "h3/1/pipe"}
    assert all(r["reason"] not in ("policy_error", "no_grasp") and r["plan"] and r["q"] == 0.5 for r in a)
    assert _strip(a) == _strip(runs["b"]) == _strip(runs["c"])
    trials = _jsonl(tmp_path / "a" / "trials.jsonl")
    assert all(t["stop_reason"] in ("cleared", "consecutive_failures", "max_attempts") for t in trials)
    meta = json.loads((tmp_path / "a" / "run.json").read_text())
    assert meta["plugins"]["pipe"]["policy"] == "subprocess"


def test_the_seed_reaches_the_child_and_every_view_arrives_intact():
    depth, intr, inside = box_scene()
    side = np.full((120, 160), 0.9, dtype=np.float32)
    side_intr = CameraIntrinsics(200.0, 200.0, 79.5, 59.5, 160, 120)
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.2, 0.7]
    obs = Observation(depth, intr, pose, inside, views=[View(depth, intr, pose), View(side, side_intr, None)])
    p = make_policy("subprocess", {"command": FAULTS + ["echo"]})
    try:
        p.reset(1234)
        plan = p.plan(obs)
        first_angle = plan.grasp.angle_rad
        info = plan.info
        assert info["seed"] == 1234 and info["version"] == 1
        v0, v1 = info["views"]
        assert v0["intrinsics"] == intr.to_dict() and v1["intrinsics"] == side_intr.to_dict()
        assert v0["camera_pose"] == pose.tolist() and v1["camera_pose"] is None
        assert v0["depth"] == {"shape": [480, 640], "dtype": "<f4", "offset": 0, "nbytes": 480 * 640 * 4}
        assert v1["depth"]["shape"] == [120, 160] and v1["depth"]["offset"] == 480 * 640 * 4
        assert info["depth_sums"] == pytest.approx([float(depth.sum(dtype=np.float64)), 0.9 * 120 * 160], rel=1e-6)
        assert info["mask_sum"] == int(inside.sum())
        assert info["payload_bytes"] == 480 * 640 * 4 + 120 * 160 * 4 + 480 * 640
        # the reference client's grasp: the top of the box (closest return inside the mask), 1 cm below it
        u, v = plan.grasp.center_px
        assert inside[int(v), int(u)] and plan.grasp.depth_m == pytest.approx(depth[inside].min() + 0.01)
        p.reset(1234)  # the same seed gives the child the same random stream
        assert p.plan(obs).grasp.angle_rad == first_angle
        p.reset(99)
        assert p.plan(obs).grasp.angle_rad != first_angle
    finally:
        p.close()


def test_a_single_view_observation_is_one_view_without_a_mask():
    depth, intr, _ = box_scene()
    p = make_policy("subprocess", {"command": FAULTS + ["echo"]})
    try:
        p.reset(0)
        info = p.plan(Observation(depth, intr)).info
    finally:
        p.close()
    assert len(info["views"]) == 1 and info["views"][0]["camera_pose"] is None and info["mask_sum"] is None


def test_no_grasp_is_a_no_grasp_attempt_with_the_childs_reason(tmp_path):
    _, attempts = _trial(tmp_path, FAULTS + ["no-grasp"], failures=2)
    assert [a.reason for a in attempts] == ["no_grasp", "no_grasp"]
    assert attempts[0].info["detail"] == "nothing graspable (on purpose)"


# -- children that misbehave ------------------------------------------------------------------------
def test_a_hanging_child_times_out_is_killed_and_restarted(tmp_path):
    trial, attempts = _trial(tmp_path, FAULTS + ["hang"], timeout=1.0, failures=3, attempts=3)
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
        _, attempts = _trial(
            tmp_path, FAULTS + ["orphans", str(pids_file)], timing="{plan_timeout_s: 1.5}", failures=1, attempts=1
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
    _, attempts = _trial(tmp_path, FAULTS + ["hang"], timeout=30, timing="{plan_timeout_s: 0.3}", failures=1)
    assert "timed out after 0.3 s (timing.plan_timeout_s)" in attempts[0].error
    assert attempts[0].plan_time_s < 3


def test_a_child_that_dies_mid_trial_is_restarted_once_then_fails_fast(tmp_path):
    trial, attempts = _trial(tmp_path, FAULTS + ["exit-after", "1"], count=6, failures=10, attempts=6)
    reasons = [a.reason for a in attempts]
    assert reasons[0] != "policy_error" and reasons[2] != "policy_error"  # each process answers one plan
    assert reasons[1] == reasons[3] == reasons[4] == reasons[5] == "policy_error"
    assert "exited with code 3 before it answered plan request" in attempts[1].error
    assert "dying on purpose at plan 2" in attempts[1].error
    assert "exited with code 3" in attempts[3].error
    assert "not started again" in attempts[4].error and "exited with code 3" in attempts[4].error
    assert trial.stop_reason == "max_attempts" and len(attempts) == 6


def test_the_restart_budget_is_per_trial(tmp_path):
    proto = load_protocol(_proto(tmp_path, FAULTS + ["exit-after", "0"], trials=2, failures=10, attempts=3), [])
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
    _, attempts = _trial(tmp_path, FAULTS + [mode], failures=3, attempts=3)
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
    trial, attempts = _trial(tmp_path, FAULTS + ["version", "7"])  # in a run: the trial is an error, with it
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


def test_close_says_bye_and_the_child_exits_cleanly():
    p = make_policy("subprocess", {"command": CLIENT})
    p.reset(0)
    child = p._child
    p.close()
    assert child.proc.returncode == 0  # it read the bye and left on its own


def test_a_command_that_does_not_exist_is_refused_when_the_protocol_is_checked(cli, tmp_path):
    with pytest.raises(
        ProtocolError,
        match=r"params.command: Value error, command\[0\] 'no-such-policy-binary' "
        r"is not found on PATH",
    ):
        make_policy("subprocess", {"command": ["no-such-policy-binary"]})
    proto = _proto(tmp_path, ["./missing.py"])
    code, out, err = cli("validate", proto)
    assert code == 2 and "policies.0.params.command" in err and "'./missing.py' is not an executable file" in err


def test_reply_parsing_names_the_bad_field():
    with pytest.raises(pipe.ReplyError, match=r"grasp.depth_m must be a number \(got 'deep'\)"):
        pipe.parse_plan({"grasp": {"center_px": [1, 2], "angle_rad": 0, "depth_m": "deep", "width_m": 0.05}, "q": 1})
    with pytest.raises(pipe.ReplyError, match=r"grasp.center_px must be \[u, v\]"):
        pipe.parse_plan({"grasp": {"center_px": [1], "angle_rad": 0, "depth_m": 0.5, "width_m": 0.05}, "q": 1})
    with pytest.raises(pipe.ReplyError, match="carries id 4"):
        pipe.check_reply({"type": "plan", "id": 4}, "plan", 3)
    grasp, q, info, reason = pipe.parse_plan(
        {"grasp": {"center_px": [1, 2], "angle_rad": 0.5, "depth_m": 0.6, "width_m": 0.05}, "q": 0.25}
    )
    assert grasp.center_px == (1.0, 2.0) and q == 0.25 and info == {} and reason is None


def test_the_docs_carry_the_reference_client_verbatim():
    page = (ROOT / "docs" / "subprocess-policies.md").read_text()
    client = (ROOT / "benchbin" / "wire" / "pipe_client.py").read_text()
    assert f"```python\n{client}```" in page


def test_a_policy_dropped_without_close_takes_its_child_with_it():
    import gc
    import time

    p = make_policy("subprocess", {"command": CLIENT})
    p.reset(0)
    proc = p._child.proc
    del p
    gc.collect()
    for _ in range(50):
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    assert proc.returncode == -9  # killed by the finalizer, not left running


def test_a_6dof_world_grasp_is_executed_as_given(tmp_path, monkeypatch):
    """A child replying in the world frame (center_m, axis, approach): the backend executes exactly
    that grasp (a tilted approach, not the camera ray), and the record keeps it beside its projection."""
    import math

    from benchbin.backends.heap.backend import HeapBackend

    seen = []
    real = HeapBackend.execute
    monkeypatch.setattr(HeapBackend, "execute", lambda self, g: (seen.append(g), real(self, g))[1])
    client = [sys.executable, str(ROOT / "tests" / "world_grasp_client.py")]
    trial, attempts = _trial(tmp_path, client, attempts=2)
    assert trial.error is None and attempts and seen
    t = math.radians(20.0)
    for a, g in zip(attempts, seen):
        world = a.plan["world"]
        assert np.allclose(g.approach, [0.0, math.sin(t), -math.cos(t)]) and np.allclose(g.axis, [1, 0, 0])
        assert np.allclose(world["center"], g.center) and np.allclose(world["approach"], g.approach)
        assert a.plan["center_px"] and a.q == pytest.approx(0.7)  # the projection into the view is kept
    bad = {"grasp": {"center_m": [0, 0, 0.1], "axis": [0, 0, 1.0], "approach": [0, 0, -1.0], "width_m": 0.05}, "q": 0.5}
    with pytest.raises(pipe.ReplyError, match="perpendicular"):
        pipe.parse_plan(bad)
    with pytest.raises(pipe.ReplyError, match=r"grasp.axis must be \[x, y, z\]"):
        pipe.parse_plan({**bad, "grasp": {**bad["grasp"], "axis": [1, 0]}})


def test_a_world_grasp_needs_a_camera_pose(tmp_path):
    depth, intr, inside = box_scene()
    pol = make_policy("subprocess", {"command": [sys.executable, str(ROOT / "tests" / "world_grasp_client.py")]})
    try:
        pol.reset(0)
        with pytest.raises(PolicyProcessError, match="no camera pose"):
            pol.plan(Observation(depth, intr, None, inside))
    finally:
        pol.close()
