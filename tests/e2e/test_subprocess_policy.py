"""The ``subprocess`` policy and the pipe protocol: full runs through the reference client, the views
and seed a child gets, replies parsed field by field, closing and dropping a child, world-frame
grasps (children that misbehave: test_subprocess_faults.py)."""

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from benchbin.errors import PolicyProcessError, ProtocolError
from benchbin.policy import make_policy
from benchbin.types import CameraIntrinsics, Observation, View
from benchbin.wire import policy_pipe as pipe
from conftest import ROOT, box_scene
from pipe_runs import CLIENT, FAULTS, pipe_protocol, pipe_trial


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(l) for l in path.read_text().splitlines() if l.strip()]


def _strip(rows):
    keep = ("run_key", "attempt", "success", "reason", "n_lifted", "objects_before", "objects_after", "error", "q")
    return [
        {**{k: r[k] for k in keep}, "plan": {**r["plan"], "plan_time_s": None} if r["plan"] else None} for r in rows
    ]


# -- full runs through the reference client ---------------------------------------------------------
@pytest.mark.slow  # a few seconds: CI runs it with the slow set
def test_a_run_through_the_reference_client_is_complete_and_reproducible(cli, tmp_path):
    proto = pipe_protocol(tmp_path, CLIENT, trials=2)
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
    _, attempts = pipe_trial(tmp_path, FAULTS + ["no-grasp"], failures=2)
    assert [a.reason for a in attempts] == ["no_grasp", "no_grasp"]
    assert attempts[0].info["detail"] == "nothing graspable (on purpose)"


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
    proto = pipe_protocol(tmp_path, ["./missing.py"])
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
    trial, attempts = pipe_trial(tmp_path, client, attempts=2)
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
