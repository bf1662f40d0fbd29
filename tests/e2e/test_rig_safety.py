"""The rig server cannot be driven into harm: one owner per trial (leases), the trial check and the
motion in one critical section, poses checked before any motion on both sides, execute ids that
cannot be reused for another grasp, and the operator's release (strict HTTP and bounded connections:
test_rig_http.py; resuming around lost answers: test_rig_resume.py). Each test here failed on the
server of wire protocol 1."""

import io
import json
import threading
import time

import numpy as np
import pytest

from benchbin.rig.console import Console
from benchbin.types import Grasp3D
from rig_fakes import TOKEN, FakeArm, console_arm, execute_body, journal, request, reset_body, serve


class SlowHeapArm(FakeArm):
    """An arm whose operator takes until ``go`` is set to build a heap (the console's wait)."""

    def __init__(self, **kw):
        super().__init__(console=Console(io.StringIO("3\n" * 20), io.StringIO()), **kw)
        self.go = threading.Event()
        self.building = threading.Event()
        self.slow = False

    def start_trial(self, start):
        if self.slow:
            self.building.set()
            assert self.go.wait(30)
        return super().start_trial(start)


def _post(server, path, body, lease):
    return request(server, "POST", path, body, lease=lease)


# -- 1. the reset/execute race -------------------------------------------------------------------------
def test_an_execute_waiting_for_the_arm_during_another_trials_reset_moves_nothing(tmp_path):
    arm = SlowHeapArm()
    server = serve(arm, tmp_path / "state", lease_idle_s=0.3)
    try:
        lease_b = _post(server, "/v2/reset", reset_body(uid="trialB"), None)[2]["lease"]
        time.sleep(0.5)  # B's lease sits idle past 0.3 s: another run may take the cell
        arm.slow = True
        answers = {}
        a = threading.Thread(
            target=lambda: answers.update(a=_post(server, "/v2/reset", reset_body(uid="trialA"), None))
        )
        a.start()
        assert arm.building.wait(10)  # A's heap is being built: the arm is A's now
        b = threading.Thread(
            target=lambda: answers.update(b=_post(server, "/v2/execute", execute_body("b-1", uid="trialB"), lease_b))
        )
        b.start()
        time.sleep(0.3)  # B's execute was admitted (its trial was current) and waits for the arm
        arm.go.set()
        a.join(10)
        b.join(10)
        assert answers["a"][0] == 200
        status, _, body = answers["b"]
        assert status == 409 and body["error"] == "wrong_trial" and "nothing moved" in body["message"]
        assert arm.motions() == []  # B's grasp never ran on A's heap
        ops = [r["op"] for r in journal(server)]
        assert "begin" not in ops and ops.count("reset") == 2
        ended = [r for r in journal(server) if r["op"] == "end_trial"]
        assert ended == [{**ended[0], "trial_uid": "trialB", "by": "expired"}]
    finally:
        arm.go.set()
        server.close()


# -- 2. one owner per trial ----------------------------------------------------------------------------
def test_a_second_run_cannot_take_over_a_trial_under_way(tmp_path):
    arm = console_arm()
    server = serve(arm, tmp_path / "state")
    try:
        st, _, a = _post(server, "/v2/reset", reset_body(uid="trialA", key="h3/0/random"), None)
        assert st == 200 and len(a["lease"]) >= 24
        lease_a = a["lease"]
        for k in range(2):
            assert _post(server, "/v2/execute", execute_body(f"a-{k}", uid="trialA", attempt=k), lease_a)[0] == 200
        moves = len(arm.motions())
        # run B: its reset and its executes are refused, naming the trial that holds the cell
        st, _, body = _post(server, "/v2/reset", reset_body(uid="trialB", key="h3/1/random"), None)
        assert st == 409 and body["error"] == "cell_held" and "h3/0/random (trialA)" in body["message"]
        assert (
            _post(server, "/v2/reset", reset_body(uid="trialB"), "not-the-lease-0000000000")[2]["error"] == "cell_held"
        )
        for lease in (None, "not-the-lease-0000000000"):
            st, _, body = _post(server, "/v2/execute", execute_body("b-0", uid="trialA", attempt=2), lease)
            assert st == 409 and body["error"] == "cell_held"
            st, _, body = request(server, "GET", "/v2/observe?trial_uid=trialA&seq=0", lease=lease)
            assert st == 409 and body["error"] == "cell_held"
        assert len(arm.motions()) == moves
        trial = request(server, "GET", "/v2/status")[2]["trial"]
        assert trial["uid"] == "trialA" and trial["held"] and "lease" not in json.dumps(trial)
        # A goes on, then ends its trial; then B may start
        assert _post(server, "/v2/execute", execute_body("a-2", uid="trialA", attempt=2), lease_a)[0] == 200
        assert (
            _post(server, "/v2/end", {"trial_uid": "trialA", "reason": "done"}, lease_a)[2]["ended"]["by"] == "client"
        )
        assert _post(server, "/v2/end", {"trial_uid": "trialA"}, lease_a)[0] == 200  # repeated: the same answer
        st, _, body = _post(server, "/v2/execute", execute_body("a-3", uid="trialA", attempt=3), lease_a)
        assert st == 409 and body["error"] == "trial_ended"
        assert _post(server, "/v2/reset", reset_body(uid="trialB"), None)[0] == 200
    finally:
        server.close()


def test_the_owner_moves_on_with_its_lease_and_a_retried_reset_gets_the_same_lease(tmp_path):
    server = serve(console_arm(), tmp_path / "state")
    try:
        first = _post(server, "/v2/reset", reset_body(uid="trialA"), None)[2]
        assert _post(server, "/v2/reset", reset_body(uid="trialA"), None)[2] == first  # the operator asked once
        st, _, body = _post(server, "/v2/reset", reset_body(uid="trialA", request_id="r-other"), None)
        assert st == 409 and body["error"] == "trial_under_way"
        st, _, second = _post(server, "/v2/reset", reset_body(uid="trialB"), first["lease"])  # the owner's next trial
        assert st == 200 and second["lease"] != first["lease"]
        assert [r for r in journal(server) if r["op"] == "end_trial"][0]["by"] == "next_trial"
    finally:
        server.close()


class BlockingArm(FakeArm):
    """An arm whose grasp waits on the operator (``release`` set) while the lease would expire."""

    def __init__(self):
        super().__init__(console=Console(io.StringIO("3\n" * 5), io.StringIO()))
        self.release = threading.Event()
        self.grasping = threading.Event()

    def grasp(self):
        self.grasping.set()
        assert self.release.wait(30)
        return super().grasp()


def test_a_lease_does_not_expire_while_a_call_waits_on_the_operator(tmp_path):
    arm = BlockingArm()
    server = serve(arm, tmp_path / "state", lease_idle_s=0.2)
    try:
        lease = _post(server, "/v2/reset", reset_body(uid="trialA"), None)[2]["lease"]
        out = {}
        t = threading.Thread(
            target=lambda: out.update(a=_post(server, "/v2/execute", execute_body("a-0", uid="trialA"), lease))
        )
        t.start()
        assert arm.grasping.wait(10)
        time.sleep(0.5)  # well past the idle limit, but a call of the trial is running
        st, _, body = _post(server, "/v2/reset", reset_body(uid="trialB"), None)
        assert st == 409 and body["error"] == "cell_held"
        arm.release.set()
        t.join(10)
        assert out["a"][0] == 200
        time.sleep(0.4)  # now idle past the limit: another run may take the cell
        assert _post(server, "/v2/reset", reset_body(uid="trialB"), None)[0] == 200
    finally:
        arm.release.set()
        server.close()


def test_the_operator_releases_a_trial_from_the_cells_machine(tmp_path, cli):
    server = serve(console_arm(), tmp_path / "state")
    try:
        lease = _post(server, "/v2/reset", reset_body(uid="trialA", key="h3/0/random"), None)[2]["lease"]
        code, out, err = cli("rig", "release", "--state-dir", tmp_path / "state", "--reason", "jammed gripper")
        assert code == 0 and "trial h3/0/random (trialA) released" in out, err
        st, _, body = _post(server, "/v2/execute", execute_body("a-0", uid="trialA"), lease)
        assert st == 409 and body["error"] == "trial_ended" and "operator" in body["message"]
        rec = [r for r in journal(server) if r["op"] == "end_trial"]
        assert rec[0]["by"] == "operator" and "jammed gripper" in rec[0]["reason"]
        assert _post(server, "/v2/reset", reset_body(uid="trialB"), None)[0] == 200
    finally:
        server.close()
    # with no server running, the release goes to the journal, and a restarted server honours it
    code, out, _ = cli("rig", "release", "--state-dir", tmp_path / "state")
    assert code == 0 and "trialB" in out
    server = serve(console_arm(), tmp_path / "state")
    try:
        trial = request(server, "GET", "/v2/status")[2]["trial"]
        assert trial["uid"] == "trialB" and trial["ended"]["by"] == "operator" and not trial["held"]
    finally:
        server.close()


def test_a_lease_survives_a_server_restart(tmp_path):
    server = serve(console_arm(), tmp_path / "state")
    lease = _post(server, "/v2/reset", reset_body(uid="trialA"), None)[2]["lease"]
    server.close()
    server = serve(console_arm(), tmp_path / "state")
    try:
        assert _post(server, "/v2/reset", reset_body(uid="trialB"), None)[2]["error"] == "cell_held"
        assert _post(server, "/v2/execute", execute_body("a-0", uid="trialA"), lease)[0] == 200
    finally:
        server.close()


def test_a_journal_of_wire_protocol_1_is_refused_at_start(tmp_path):
    from benchbin.errors import InputError

    state = tmp_path / "state"
    state.mkdir()
    (state / "state.jsonl").write_text(json.dumps({"op": "reset", "request": {}, "n_objects": 3}) + "\n")
    with pytest.raises(InputError, match="another wire protocol.*--fresh"):
        serve(console_arm(), state)


# -- 3. poses checked before any motion ----------------------------------------------------------------
@pytest.mark.parametrize(
    "grasp, field, words",
    [
        ({"approach": [0.0, 0.0, 0.0]}, "grasp.approach", "is zero"),
        ({"axis": [0.0, 0.0, 0.0]}, "grasp.axis", "is zero"),
        ({"axis": [0.0, 0.0, -1.0]}, "grasp.axis", "perpendicular"),  # parallel to the approach
        ({"approach": [0.0, 0.0, 1.0]}, "grasp.approach", "180.0 deg from the robot frame's -z"),  # from below
        ({"approach": [0.0, 1.0, 0.0]}, "grasp.approach", "90.0 deg"),  # from the side
        ({"approach": [0.0, 0.0, -2.0]}, "grasp.approach", "has length 2"),
        ({"width_m": 0.3}, "grasp.width_m", "outside the gripper's range [0, 0.1]"),
    ],
)
def test_the_server_refuses_unsafe_poses_before_any_motion(tmp_path, grasp, field, words):
    arm = console_arm()
    server = serve(arm, tmp_path / "state")
    try:
        lease = _post(server, "/v2/reset", reset_body(), None)[2]["lease"]
        body = execute_body("x-bad")
        body["grasp"].update(grasp)
        st, _, ans = _post(server, "/v2/execute", body, lease)
        assert st == 422 and ans["error"] == "unsafe_pose" and field in ans["message"] and words in ans["message"]
        assert arm.motions() == []
        assert _post(server, "/v2/execute", body, lease)[0] == 422  # stored under its id, still unmoved
        assert arm.motions() == []
    finally:
        server.close()


def test_the_cone_is_set_per_cell(tmp_path):
    arm = console_arm()
    server = serve(arm, tmp_path / "state", max_tilt_deg=60)
    try:
        lease = _post(server, "/v2/reset", reset_body(), None)[2]["lease"]
        tilt = np.radians(50)
        body = execute_body("x-50")
        body["grasp"].update(axis=[1.0, 0.0, 0.0], approach=[0.0, float(np.sin(tilt)), -float(np.cos(tilt))])
        assert _post(server, "/v2/execute", body, lease)[0] == 200
        assert request(server, "GET", "/v2/status")[2]["pose_limits"]["max_tilt_deg"] == 60
    finally:
        server.close()


def test_the_client_refuses_unsafe_poses_before_sending(tmp_path, monkeypatch, tiny_protocol):
    from benchbin.backends.rig import RigBackend, RigConfig
    from benchbin.protocol import load_protocol
    from benchbin.run.jobs import TrialJob

    arm = console_arm()
    server = serve(arm, tmp_path / "state")
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    try:
        rig = RigBackend(load_protocol(tiny_protocol), RigConfig(url=server.url))
        rig.begin_trial(TrialJob("heap3", 0, "random", 7), "trial0002", None)
        heap = type(
            "Heap",
            (),
            {
                "seed": 7,
                "objects": ["a"],
                "drop_xy": [],
                "drop_quat": [],
                "friction": 0.5,
                "camera": type("Cam", (), {"pose": np.eye(4), "intrinsics": arm.intr})(),
            },
        )()
        rig.reset(heap, [])
        c, x = np.array([0.0, 0.0, 0.02]), np.array([1.0, 0.0, 0.0])
        for approach, words in (((0, 0, 1.0), "180.0 deg"), ((0, 0, 0.0), "is zero"), ((1.0, 0, 0), "perpendicular")):
            out = rig.execute(Grasp3D(c, x, np.array(approach, dtype=float), 0.05))
            assert out.reason == "invalid_grasp" and out.info["refused_by"] == "client" and words in out.info["detail"]
        wide = rig.execute(Grasp3D(c, x, np.array([0.0, 0, -1.0]), 0.08))  # the protocol's gripper opens 0.05 m
        assert wide.reason == "invalid_grasp" and "width_m" in wide.info["detail"]
        assert arm.motions() == [] and not any(r["op"] in ("begin", "refused") for r in journal(server))
        # a direction of any length is normalised before it is sent
        ok = rig.execute(Grasp3D(c, x * 3, np.array([0.0, 0, -0.5]), 0.05))
        assert ok.success
        rig.end_trial()
        assert request(server, "GET", "/v2/status")[2]["trial"]["ended"]["by"] == "client"
    finally:
        server.close()


# -- execute ids -----------------------------------------------------------------------------------------
def test_an_execute_id_cannot_be_reused_for_another_grasp_or_trial(tmp_path):
    arm = console_arm()
    server = serve(arm, tmp_path / "state")
    try:
        lease = _post(server, "/v2/reset", reset_body(), None)[2]["lease"]
        assert _post(server, "/v2/execute", execute_body("x-1"), lease)[0] == 200
        moves = len(arm.motions())
        for other in (
            execute_body("x-1", center=(0.05, 0.0, 0.02)),
            execute_body("x-1", uid="trial0002"),
            execute_body("x-1", attempt=1),
        ):
            st, _, body = _post(server, "/v2/execute", other, lease)
            assert st == 409 and body["error"] == "id_conflict"
        st, _, body = _post(server, "/v2/execute", execute_body("x-2", attempt=0), lease)  # attempt 0 is x-1's
        assert st == 409 and body["error"] == "attempt_taken" and "x-1" in body["message"]
        assert len(arm.motions()) == moves
        assert _post(server, "/v2/execute", execute_body("x-1"), lease)[2]["repeated"]  # an exact retry
    finally:
        server.close()
    server = serve(console_arm(), tmp_path / "state")  # the requests under the ids survive a restart
    try:
        assert (
            _post(server, "/v2/execute", execute_body("x-1", center=(0.05, 0.0, 0.02)), lease)[2]["error"]
            == "id_conflict"
        )
        assert _post(server, "/v2/execute", execute_body("x-3", attempt=0), lease)[2]["error"] == "attempt_taken"
    finally:
        server.close()
