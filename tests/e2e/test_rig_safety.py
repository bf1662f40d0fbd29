"""The rig server cannot be driven into harm: one owner per trial (leases), the trial check and the
motion in one critical section, poses checked before any motion on both sides, bounded
connections, strict HTTP, execute ids that cannot be reused for another grasp, and the operator's
release. Each test here failed on the server of wire protocol 1."""

import io
import json
import socket
import threading
import time

import numpy as np
import pytest

from benchbin.rig.console import Console
from benchbin.types import Grasp3D
from rig_fakes import TOKEN, FakeArm, execute_body, request, reset_body, serve


def _journal(server):
    return [json.loads(l) for l in server.service.state.path.read_text().splitlines()]


def _arm(heaps=20, **kw):
    return FakeArm(console=Console(io.StringIO("3\n" * heaps), io.StringIO()), **kw)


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
        ops = [r["op"] for r in _journal(server)]
        assert "begin" not in ops and ops.count("reset") == 2
        ended = [r for r in _journal(server) if r["op"] == "end_trial"]
        assert ended == [{**ended[0], "trial_uid": "trialB", "by": "expired"}]
    finally:
        arm.go.set()
        server.close()


# -- 2. one owner per trial ----------------------------------------------------------------------------
def test_a_second_run_cannot_take_over_a_trial_under_way(tmp_path):
    arm = _arm()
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
    server = serve(_arm(), tmp_path / "state")
    try:
        first = _post(server, "/v2/reset", reset_body(uid="trialA"), None)[2]
        assert _post(server, "/v2/reset", reset_body(uid="trialA"), None)[2] == first  # the operator asked once
        st, _, body = _post(server, "/v2/reset", reset_body(uid="trialA", request_id="r-other"), None)
        assert st == 409 and body["error"] == "trial_under_way"
        st, _, second = _post(server, "/v2/reset", reset_body(uid="trialB"), first["lease"])  # the owner's next trial
        assert st == 200 and second["lease"] != first["lease"]
        assert [r for r in _journal(server) if r["op"] == "end_trial"][0]["by"] == "next_trial"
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
    server = serve(_arm(), tmp_path / "state")
    try:
        lease = _post(server, "/v2/reset", reset_body(uid="trialA", key="h3/0/random"), None)[2]["lease"]
        code, out, err = cli("rig", "release", "--state-dir", tmp_path / "state", "--reason", "jammed gripper")
        assert code == 0 and "trial h3/0/random (trialA) released" in out, err
        st, _, body = _post(server, "/v2/execute", execute_body("a-0", uid="trialA"), lease)
        assert st == 409 and body["error"] == "trial_ended" and "operator" in body["message"]
        rec = [r for r in _journal(server) if r["op"] == "end_trial"]
        assert rec[0]["by"] == "operator" and "jammed gripper" in rec[0]["reason"]
        assert _post(server, "/v2/reset", reset_body(uid="trialB"), None)[0] == 200
    finally:
        server.close()
    # with no server running, the release goes to the journal, and a restarted server honours it
    code, out, _ = cli("rig", "release", "--state-dir", tmp_path / "state")
    assert code == 0 and "trialB" in out
    server = serve(_arm(), tmp_path / "state")
    try:
        trial = request(server, "GET", "/v2/status")[2]["trial"]
        assert trial["uid"] == "trialB" and trial["ended"]["by"] == "operator" and not trial["held"]
    finally:
        server.close()


def test_a_lease_survives_a_server_restart(tmp_path):
    server = serve(_arm(), tmp_path / "state")
    lease = _post(server, "/v2/reset", reset_body(uid="trialA"), None)[2]["lease"]
    server.close()
    server = serve(_arm(), tmp_path / "state")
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
        serve(_arm(), state)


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
    arm = _arm()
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
    arm = _arm()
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

    arm = _arm()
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
        assert arm.motions() == [] and not any(r["op"] in ("begin", "refused") for r in _journal(server))
        # a direction of any length is normalised before it is sent
        ok = rig.execute(Grasp3D(c, x * 3, np.array([0.0, 0, -0.5]), 0.05))
        assert ok.success
        rig.end_trial()
        assert request(server, "GET", "/v2/status")[2]["trial"]["ended"]["by"] == "client"
    finally:
        server.close()


# -- execute ids -----------------------------------------------------------------------------------------
def test_an_execute_id_cannot_be_reused_for_another_grasp_or_trial(tmp_path):
    arm = _arm()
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
    server = serve(_arm(), tmp_path / "state")  # the requests under the ids survive a restart
    try:
        assert (
            _post(server, "/v2/execute", execute_body("x-1", center=(0.05, 0.0, 0.02)), lease)[2]["error"]
            == "id_conflict"
        )
        assert _post(server, "/v2/execute", execute_body("x-3", attempt=0), lease)[2]["error"] == "attempt_taken"
    finally:
        server.close()


# -- HTTP --------------------------------------------------------------------------------------------------
@pytest.fixture
def cell(tmp_path):
    arm = _arm()
    server = serve(arm, tmp_path / "state", request_timeout_s=1.0, max_connections=3)
    yield server, arm
    server.close()


def _raw(server, data: bytes, timeout=5.0) -> bytes:
    with socket.create_connection(("127.0.0.1", server.port), timeout=timeout) as s:
        s.sendall(data)
        out = b""
        while True:
            try:
                chunk = s.recv(65536)
            except (socket.timeout, ConnectionResetError):
                break
            if not chunk:
                break
            out += chunk
    return out


def _answer(raw: bytes) -> tuple[int, dict, bytes]:
    head, _, body = raw.partition(b"\r\n\r\n")
    lines = head.decode().split("\r\n")
    headers = dict(l.split(": ", 1) for l in lines[1:])
    return int(lines[0].split()[1]), headers, body


@pytest.mark.parametrize("method", ["OPTIONS", "HEAD", "TRACE", "FOO"])
def test_every_method_answers_json_after_the_token(cell, method):
    server, _ = cell
    for auth, code in (("", 401), (f"Authorization: Bearer {TOKEN}\r\n", 405)):
        st, headers, body = _answer(_raw(server, f"{method} /v2/status HTTP/1.1\r\nHost: x\r\n{auth}\r\n".encode()))
        assert st == code and headers["Content-Type"] == "application/json"
        if method == "HEAD":
            assert body == b""  # a HEAD answer has headers only
        else:
            assert json.loads(body)["error"] == ("unauthorized" if code == 401 else "method_not_allowed")


def test_deep_json_and_two_content_lengths_are_bad_requests(cell):
    server, _ = cell
    deep = b"[" * 200_000 + b"]" * 200_000
    st, _, body = request(server, "POST", "/v2/execute", raw=deep)
    assert st == 400 and body["error"] == "bad_json" and "nested too deeply" in body["message"]
    data = b'{"trial_uid": "t"}'
    raw = (
        f"POST /v2/end HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(data)}\r\nContent-Length: 2\r\n\r\n"
    ).encode() + data
    st, _, body = _answer(_raw(server, raw))
    assert st == 400 and "2 Content-Length headers" in json.loads(body)["message"]


def test_a_trickling_request_is_cut_off_at_the_deadline(cell):
    server, _ = cell
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as s:
        t0 = time.monotonic()
        closed_after = None
        for ch in b"GET /v2/status HTTP/1.1\r\nHost: x\r\n":  # one byte every 0.2 s: no read ever times out
            try:
                s.sendall(bytes([ch]))
            except OSError:
                closed_after = time.monotonic() - t0
                break
            s.settimeout(0.2)
            try:
                if s.recv(1) == b"":
                    closed_after = time.monotonic() - t0
                    break
            except socket.timeout:
                pass
        assert closed_after is not None and closed_after < 3.0  # the 1 s deadline, not 0.2 s per byte forever


def test_connections_beyond_the_limit_get_503_and_no_thread(cell):
    server, _ = cell
    before = threading.active_count()
    held = [socket.create_connection(("127.0.0.1", server.port), timeout=5) for _ in range(3)]
    try:
        time.sleep(0.3)
        more = [_answer(_raw(server, b"")) for _ in range(3)]  # each closed at once with a 503
        assert all(st == 503 and json.loads(body)["error"] == "busy" for st, _, body in more)
        assert threading.active_count() <= before + 3
    finally:
        for s in held:
            s.close()
    time.sleep(1.5)  # the held connections' threads end (closed, or cut at the 1 s deadline)
    assert request(server, "GET", "/v2/status")[0] == 200


# -- resuming around a lost reset answer and a lost trial record ------------------------------------
def _rig_backend(server, monkeypatch, tiny_protocol, run_dir, uid="trialR"):
    from benchbin.backends.rig import RigBackend, RigConfig
    from benchbin.protocol import load_protocol
    from benchbin.run.jobs import TrialJob

    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    rig = RigBackend(load_protocol(tiny_protocol), RigConfig(url=server.url, retries=0))
    rig.begin_trial(TrialJob("heap3", 0, "random", 7), uid, run_dir)
    return rig


def _heap(arm):
    return type(
        "Heap",
        (),
        {
            "seed": 7,
            "objects": ["a", "b", "c"],
            "drop_xy": [],
            "drop_quat": [],
            "friction": 0.5,
            "camera": type("Cam", (), {"pose": np.eye(4), "intrinsics": arm.intr})(),
        },
    )()


def test_a_reset_whose_answer_was_lost_is_retried_with_its_journaled_id(tmp_path, monkeypatch, tiny_protocol):
    from benchbin.errors import BackendUnavailable

    arm = _arm(heaps=1)  # the operator builds one heap: a second ask would find no answer
    server = serve(arm, tmp_path / "state")
    try:
        rig = _rig_backend(server, monkeypatch, tiny_protocol, tmp_path / "run")
        real = rig.client.call

        def lost(method, path, *a, **kw):
            ans = real(method, path, *a, **kw)
            if path.endswith("/reset"):  # the rig built the heap; its answer never arrived
                raise BackendUnavailable("connection reset before the answer")
            return ans

        monkeypatch.setattr(rig.client, "call", lost)
        with pytest.raises(BackendUnavailable):
            rig.reset(_heap(arm), [])
        rig.close()
        monkeypatch.undo()
        again = _rig_backend(server, monkeypatch, tiny_protocol, tmp_path / "run")
        obs = again.reset(_heap(arm), [])  # the same request id: the stored answer, the same lease
        assert obs.depth.shape == (480, 640) and again.num_objects() == 3
        assert again.observe().depth.shape == (480, 640)  # the lease it got back is the trial's
        assert [r["op"] for r in _journal(server)].count("reset") == 1
    finally:
        server.close()


def test_a_trial_ended_on_the_rig_before_its_record_was_stored_resumes_to_its_end(tmp_path, monkeypatch, tiny_protocol):
    from benchbin.errors import BackendUnavailable

    arm = _arm()
    server = serve(arm, tmp_path / "state")
    try:
        rig = _rig_backend(server, monkeypatch, tiny_protocol, tmp_path / "run")
        rig.reset(_heap(arm), [])
        rig.end_trial()  # ... and the run died before the trial's record reached trials.jsonl
        rig.close()
        again = _rig_backend(server, monkeypatch, tiny_protocol, tmp_path / "run")
        obs = again.reset(_heap(arm), [])
        assert obs.info == {"ended_on_rig": True} and again.num_objects() == 3
        with pytest.raises(BackendUnavailable, match="the rig ended it at this run's request"):
            again.observe()
        again.end_trial()  # repeated: the same answer
        assert [r["by"] for r in _journal(server) if r["op"] == "end_trial"] == ["client"]
    finally:
        server.close()
