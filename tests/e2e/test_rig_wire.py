"""The rig server over loopback: idempotent executes, workspace refusals on both ends, malformed
requests, restarts, stop, the operator's console, bin boxes and driver errors (the token, the bind
rules and TLS: test_rig_auth.py)."""

import io
import json

import numpy as np
import pytest

from benchbin.errors import InputError
from benchbin.rig.console import Console
from benchbin.rig.driver import ArmDriverConfig
from benchbin.cell.messages import Refused, decode_observation
from benchbin.types import Grasp3D
from rig_fakes import TOKEN, FakeArm, execute_body, journal, request, reset_body, serve


@pytest.fixture
def cell(tmp_path):
    arm = FakeArm()
    server = serve(arm, tmp_path / "state")
    yield server, arm
    server.close()


def test_observe_is_a_zip_of_npy_arrays(cell):
    server, arm = cell
    assert request(server, "POST", "/v2/reset", reset_body())[2]["n_objects"] == 3
    status, headers, body = request(server, "GET", "/v2/observe?trial_uid=trial0001&seq=0")
    assert status == 200 and headers["Content-Type"] == "application/zip"
    meta, depth, mask = decode_observation(body)
    assert depth.dtype == np.float32 and np.array_equal(depth, arm.depth) and np.array_equal(mask, arm.inside)
    assert meta["intrinsics"]["width"] == 640 and np.allclose(meta["camera_pose"][2], [0, 0, -1, 0.7])
    again = request(server, "GET", "/v2/observe?trial_uid=trial0001&seq=0")[2]
    assert again == body and [c[0] for c in arm.calls] == ["capture"]  # a repeated seq is served from memory
    assert request(server, "GET", "/v2/observe?trial_uid=other0001&seq=1")[2]["error"] == "wrong_trial"


def test_a_repeated_execute_id_returns_the_stored_outcome(cell):
    server, arm = cell
    request(server, "POST", "/v2/reset", reset_body())
    status, _, first = request(server, "POST", "/v2/execute", execute_body("x-1"))
    assert status == 200 and first["outcome"]["success"] and first["n_objects"] == 2 and not first["repeated"]
    moves = arm.motions()
    assert [m[0] for m in moves] == ["open", "move", "move", "grasp", "lift", "place", "home"]
    assert moves[1] == ("move", [0.0, 0.0, 0.12], False) and moves[2] == ("move", [0.0, 0.0, 0.02], True)
    status, _, again = request(server, "POST", "/v2/execute", execute_body("x-1"))
    assert status == 200 and again["repeated"] and again["outcome"] == first["outcome"] and again["n_objects"] == 2
    assert arm.motions() == moves  # executed once
    assert request(server, "GET", "/v2/execute/x-1")[2]["outcome"] == first["outcome"]
    st = request(server, "GET", "/v2/status")[2]
    assert st["trial"]["executed"] == ["x-1"] and st["trial"]["n_objects"] == 2


def test_jaw_width_failure_is_a_miss_and_places_nothing(tmp_path):
    arm = FakeArm(held_width=0.0)
    server = serve(arm, tmp_path / "state")
    try:
        request(server, "POST", "/v2/reset", reset_body())
        out = request(server, "POST", "/v2/execute", execute_body())[2]
        assert out["outcome"]["reason"] == "missed" and not out["outcome"]["success"] and out["n_objects"] == 3
        assert "place" not in [m[0] for m in arm.motions()]
    finally:
        server.close()


def test_server_refuses_a_pose_outside_its_workspace(cell):
    server, arm = cell
    request(server, "POST", "/v2/reset", reset_body())
    status, _, body = request(server, "POST", "/v2/execute", execute_body("x-out", center=(0.0, 0.0, 0.4)))
    assert status == 422 and body["error"] == "out_of_workspace"
    assert (
        "lift top (0.0000, 0.0000, 0.5500) m is outside" in body["message"] and "z 0.5500 > 0.5000" in body["message"]
    )
    assert arm.motions() == []
    assert request(server, "POST", "/v2/execute", execute_body("x-out", center=(0.0, 0.0, 0.4)))[0] == 422
    assert arm.motions() == [] and request(server, "GET", "/v2/status")[2]["trial"]["executed"] == []


def test_client_refuses_a_pose_outside_the_protocol_box(cell, monkeypatch, tiny_protocol):
    from benchbin.backends.rig import RigBackend, RigConfig
    from benchbin.protocol import load_protocol
    from benchbin.run.jobs import TrialJob

    server, arm = cell
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    protocol = load_protocol(tiny_protocol)
    rig = RigBackend(
        protocol, RigConfig(url=server.url, workspace_box_m={"low": [-0.1, -0.1, 0.0], "high": [0.1, 0.1, 0.3]})
    )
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
    down = np.array([0.0, 0.0, -1.0])
    out = rig.execute(Grasp3D(np.array([0.15, 0.0, 0.02]), np.array([1.0, 0, 0]), down, 0.05))
    assert out.reason == "invalid_grasp" and out.info["refused_by"] == "client"
    assert "approach start (0.1500, 0.0000, 0.1200) m is outside" in out.info["detail"]
    assert "x 0.1500 > 0.1000" in out.info["detail"]
    nan = rig.execute(Grasp3D(np.array([np.nan, 0.0, 0.02]), np.array([1.0, 0, 0]), down, 0.05))
    assert nan.reason == "invalid_grasp" and "NaN" in nan.info["detail"]
    assert arm.motions() == [] and not any(r["op"] == "begin" for r in journal(server))
    ok = rig.execute(Grasp3D(np.array([0.0, 0.0, 0.02]), np.array([1.0, 0, 0]), down, 0.05))
    assert ok.success and ok.info["rig"]["execute_id"].startswith("trial0002-a0-") and rig.num_objects() == 2
    rig.close()


GOOD = execute_body()


@pytest.mark.parametrize(
    "raw,headers,status,code,says",
    [
        (b"{not json", {}, 400, "bad_json", "not valid JSON"),
        (b"[1, 2]", {}, 400, "bad_json", "must be a JSON object"),
        (json.dumps(GOOD).replace("0.02", "NaN").encode(), {}, 400, "bad_json", "NaN is not a number"),
        (
            json.dumps({**GOOD, "grasp": {**GOOD["grasp"], "center": [0.0, 0.1]}}).encode(),
            {},
            422,
            "invalid",
            "grasp.center: List should have at least 3 items",
        ),
        (
            json.dumps({**GOOD, "id": "../../etc/passwd"}).encode(),
            {},
            422,
            "invalid",
            "id: String should match pattern",
        ),
        (
            json.dumps({**GOOD, "command": "rm -rf /"}).encode(),
            {},
            422,
            "invalid",
            "command: Extra inputs are not permitted",
        ),
        (
            json.dumps(GOOD).encode(),
            {"Content-Type": "text/plain"},
            415,
            "unsupported_media_type",
            "send application/json",
        ),
        (b"", {"Content-Length": str(2 << 20)}, 413, "too_large", "exceeds the limit of 1048576 bytes"),
    ],
)
def test_malformed_execute_is_refused_with_a_message(cell, raw, headers, status, code, says):
    server, arm = cell
    request(server, "POST", "/v2/reset", reset_body())
    if "Content-Length" in headers:  # the header alone: the server must answer without reading a body
        import http.client

        conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=30)
        conn.putrequest("POST", "/v2/execute")
        conn.putheader("Authorization", f"Bearer {TOKEN}")
        conn.putheader("Content-Type", "application/json")
        conn.putheader("Content-Length", headers["Content-Length"])
        conn.endheaders()
        resp = conn.getresponse()
        got_status, body = resp.status, json.loads(resp.read())
        conn.close()
    else:
        got_status, _, body = request(server, "POST", "/v2/execute", raw=raw, headers=headers)
    assert (got_status, body["error"]) == (status, code) and says in body["message"], body
    assert arm.motions() == []


@pytest.mark.parametrize(
    "method,path,status,code",
    [
        ("GET", "/v2/nothing", 404, "not_found"),
        ("GET", "/etc/passwd", 404, "not_found"),
        ("DELETE", "/v2/status", 405, "method_not_allowed"),
        ("GET", "/v2/execute", 405, "method_not_allowed"),
        ("GET", "/v2/observe?trial_uid=t&seq=-1", 400, "bad_request"),
        ("GET", "/v2/observe?trial_uid=t", 400, "bad_request"),
        ("GET", "/v2/observe?trial_uid=trial0001&seq=0&path=/x", 400, "bad_request"),
        ("GET", "/v2/execute/bad%20id", 400, "bad_request"),
    ],
)
def test_bad_paths_and_queries(cell, method, path, status, code):
    server, _ = cell
    got, _, body = request(server, method, path)
    assert (got, body["error"]) == (status, code) and body["message"]


def test_missing_content_length_is_411(cell):
    import socket

    server, _ = cell
    with socket.create_connection(("127.0.0.1", server.port), timeout=30) as s:
        s.sendall(f"POST /v2/stop HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\n\r\n".encode())
        reply = b""
        while chunk := s.recv(4096):  # until the server closes the connection
            reply += chunk
        reply = reply.decode()
    assert reply.startswith("HTTP/1.1 411") and "length_required" in reply


def test_reset_is_idempotent_until_the_first_execute(cell):
    server, arm = cell
    first = request(server, "POST", "/v2/reset", reset_body())[2]
    assert request(server, "POST", "/v2/reset", reset_body())[2] == first  # the operator was asked once
    assert arm.console.input.read() == ""  # the one answer ("3") was used, nothing else read
    request(server, "POST", "/v2/execute", execute_body())
    status, _, body = request(server, "POST", "/v2/reset", reset_body())
    assert status == 409 and body["error"] == "trial_under_way"


def test_stop_halts_until_the_next_reset(cell):
    server, arm = cell
    request(server, "POST", "/v2/reset", reset_body())
    assert request(server, "POST", "/v2/stop", {})[2] == {"stopped": True}
    status, _, body = request(server, "POST", "/v2/execute", execute_body())
    assert status == 409 and body["error"] == "stopped" and arm.motions() == []
    assert request(server, "GET", "/v2/status")[2]["stopped"]
    assert request(server, "POST", "/v2/stop", {"why": "x"})[0] == 422  # stop takes an empty object
    arm.console.input = io.StringIO("2\n")
    request(server, "POST", "/v2/reset", reset_body(uid="trial0009"))
    assert request(server, "POST", "/v2/execute", execute_body(uid="trial0009"))[0] == 200


def test_a_restarted_server_keeps_answers_and_settles_an_interrupted_execute(tmp_path):
    state = tmp_path / "state"
    server = serve(FakeArm(), state)
    request(server, "POST", "/v2/reset", reset_body())
    done = request(server, "POST", "/v2/execute", execute_body("x-1"))[2]
    server.close()
    with open(state / "state.jsonl", "a") as f:  # as if the server died while x-2 moved
        f.write(json.dumps({"op": "begin", "request": execute_body("x-2", attempt=1)}) + "\n")
        f.write('{"op": "end", "id": "x-2", "sta')  # torn last line
    console_out = io.StringIO()
    arm = FakeArm(console=Console(io.StringIO("y\n2\n"), console_out))
    server = serve(arm, state)
    try:
        assert request(server, "POST", "/v2/execute", execute_body("x-1"))[2]["outcome"] == done["outcome"]
        x2 = request(server, "GET", "/v2/execute/x-2")[2]
        assert x2["outcome"]["success"] and x2["outcome"]["n_lifted"] == 2
        assert x2["outcome"]["info"]["recovered_after_restart"] and "attempt 1 (x-2)" in console_out.getvalue()
        st = request(server, "GET", "/v2/status")[2]["trial"]
        assert st["executed"] == ["x-1", "x-2"] and st["uid"] == "trial0001"
        assert arm.motions() == []  # nothing moved again
    finally:
        server.close()


def test_one_server_per_state_dir(tmp_path):
    server = serve(FakeArm(), tmp_path / "state")
    try:
        with pytest.raises(InputError, match="another rig server is using it"):
            serve(FakeArm(), tmp_path / "state")
    finally:
        server.close()


def test_driver_without_a_workspace_needs_one(tmp_path):
    from benchbin.rig.server import open_server

    with pytest.raises(InputError, match="has no default workspace box: pass --workspace"):
        open_server(FakeArm(), TOKEN, tmp_path / "s", None, port=0)


def test_console_parses_answers_and_gives_up_at_the_end_of_input():
    out = io.StringIO()
    c = Console(io.StringIO("x\n4\n"), out)
    assert c.heap_count("h/0/p", ["a", "b"]) == 4 and "whole number" in out.getvalue()
    o = Console(io.StringIO("maybe\nn\nsl\n"), io.StringIO()).outcome("t")
    assert (o.success, o.reason) == (False, "slipped")
    with pytest.raises(Refused) as e:
        Console(io.StringIO(""), io.StringIO()).heap_count("h/0/p", ["a"])
    assert e.value.status == 503 and e.value.code == "operator_unavailable"


def test_operator_labelled_arm(tmp_path):
    arm = FakeArm(
        config=ArmDriverConfig(success="operator"), console=Console(io.StringIO("3\nn\ncollision\n"), io.StringIO())
    )
    server = serve(arm, tmp_path / "state")
    try:
        request(server, "POST", "/v2/reset", reset_body())
        out = request(server, "POST", "/v2/execute", execute_body())[2]
        assert out["outcome"]["reason"] == "collision" and out["outcome"]["info"]["labelled_by"] == "operator"
    finally:
        server.close()


def _backend(server, tiny_protocol, monkeypatch):
    from benchbin.backends.rig import RigBackend, RigConfig
    from benchbin.protocol import load_protocol
    from benchbin.run.jobs import TrialJob

    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    rig = RigBackend(load_protocol(tiny_protocol), RigConfig(url=server.url))
    rig.begin_trial(TrialJob("heap3", 0, "random", 7), "trial0003", None)
    return rig


class _Heap:
    seed, objects, drop_xy, drop_quat, friction = 7, ["a"], [], [], 0.5

    class camera:
        pose = np.eye(4)

        class intrinsics:
            @staticmethod
            def to_dict():
                return {}


def test_a_bin_box_limits_the_policy_to_it(tmp_path, tiny_protocol, monkeypatch):
    class BoxCamera(FakeArm):
        def capture(self):
            cap = super().capture()
            cap.segmask, cap.bin_box_px = None, (100, 50, 300, 200)
            return cap

    server = serve(BoxCamera(), tmp_path / "state")
    try:
        rig = _backend(server, tiny_protocol, monkeypatch)
        obs = rig.reset(_Heap, [])
        assert obs.segmask.sum() == 200 * 150 and obs.segmask[50:200, 100:300].all()
        assert np.allclose(obs.camera_pose[:3, 3], [0, 0, 0.7]) and rig.num_objects() == 3
        rig.close()
    finally:
        server.close()


def test_ctrl_c_during_an_execute_stops_the_rig(cell, tiny_protocol, monkeypatch):
    server, arm = cell
    rig = _backend(server, tiny_protocol, monkeypatch)
    rig.reset(_Heap, [])
    real = rig.client.call

    def interrupted(method, path, *a, **kw):
        if path == "/v2/execute":
            raise KeyboardInterrupt
        return real(method, path, *a, **kw)

    monkeypatch.setattr(rig.client, "call", interrupted)
    with pytest.raises(KeyboardInterrupt):
        rig.execute(Grasp3D(np.array([0.0, 0.0, 0.02]), np.array([1.0, 0, 0]), np.array([0, 0, -1.0]), 0.05))
    assert server.service.stopped and arm.motions() == []
    rig.close()


def test_a_driver_outcome_with_an_unknown_reason_is_a_driver_error(tmp_path):
    from benchbin.types import Outcome

    class Odd(FakeArm):
        def execute(self, g):
            return Outcome(True, "grabbed")

    server = serve(Odd(), tmp_path / "state")
    try:
        request(server, "POST", "/v2/reset", reset_body())
        status, _, body = request(server, "POST", "/v2/execute", execute_body())
        assert status == 500 and body["error"] == "driver_error" and "reason 'grabbed'" in body["message"]
        assert request(server, "POST", "/v2/execute", execute_body())[0] == 500  # stored under the id
    finally:
        server.close()
