"""`benchbin rig` on the command line: token, status and stop against a loopback server, and the
errors `rig serve` gives before it opens a socket."""

import pytest

from conftest import write
from rig_fakes import TOKEN, FakeArm, reset_body, request, serve


@pytest.fixture
def cell(tmp_path):
    server = serve(FakeArm(), tmp_path / "state")
    yield server
    server.close()


def test_token_is_fresh_and_long(cli):
    code, a, _ = cli("rig", "token")
    code2, b, _ = cli("rig", "token")
    assert code == code2 == 0 and a != b and len(a.strip()) >= 40


def test_status_and_stop(cli, cell, monkeypatch):
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    request(cell, "POST", "/v2/reset", reset_body())
    code, out, err = cli("rig", "status", "--url", cell.url)
    assert code == 0, err
    assert "driver fake" in out and "trial h3/0/random (trial0001): 3 objects, 0 executes" in out
    code, out, _ = cli("rig", "stop", "--url", cell.url)
    assert code == 0 and "stopped" in out and cell.service.stopped
    assert "STOPPED" in cli("rig", "status", "--url", cell.url)[1]
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", "wrong-wrong-wrong-wrong")
    code, _, err = cli("rig", "status", "--url", cell.url)
    assert code == 2 and "refused the token on /v2/status (401)" in err


def test_a_token_in_the_url_is_not_printed(cli, monkeypatch, tmp_path):
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    code, out, err = cli("rig", "status", "--url", "http://user:s3cret-token-in-url@127.0.0.1:9")
    assert code == 2 and "token goes in token_env" in err and "http://[redacted]@127.0.0.1:9" in err
    assert "s3cret-token-in-url" not in out + err
    proto = write(
        tmp_path / "p.yaml",
        "benchbin: 2\nname: t\nseed: 1\nobjects: {set: primitives}\npolicies: [random]\n"
        "conditions: [{name: a, heap: {count: 2}, trials: 1}]\n"
        "backend: {name: rig, params: {url: 'https://:s3cret-token-in-url@cell.lan:8765'}}\n",
    )
    code, out, err = cli("validate", proto)
    assert code == 2 and "backend.params.url" in err and "s3cret-token-in-url" not in out + err


def test_status_shows_who_holds_the_cell(cli, cell, monkeypatch):
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    request(cell, "POST", "/v2/reset", reset_body())
    assert "held by its run" in cli("rig", "status", "--url", cell.url)[1]
    request(cell, "POST", "/v2/end", {"trial_uid": "trial0001"})
    assert "ended by client" in cli("rig", "status", "--url", cell.url)[1]


def test_status_of_nothing_is_a_clear_error(cli, monkeypatch):
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    code, _, err = cli("rig", "status", "--url", "http://127.0.0.1:9")
    assert code == 1 and "rig at http://127.0.0.1:9: /v2/status got no answer after 2 tries" in err


@pytest.mark.parametrize(
    "args,says",
    [
        (["--driver", "simm"], "unknown rig driver 'simm'. Did you mean 'sim'?"),
        (["--driver", "sim"], "rig serve --driver sim: protocol: Field required"),
        (["--driver", "replay", "--folder", "nowhere"], "--folder nowhere: not a folder"),
        (
            ["--driver", "sim", "--protocol", "P", "--host", "0.0.0.0"],
            "--host 0.0.0.0: serving beyond the loopback interface needs TLS",
        ),
        (["--driver", "sim", "--protocol", "P", "--workspace", "0,0,0,1,1"], "expected six numbers"),
        (["--driver", "sim", "--protocol", "P", "--workspace", "0,0,0,1,-1,1"], "must be below high"),
        (["--driver", "sim", "--protocol", "P", "--cert", "c.pem"], "--cert and --key go together"),
    ],
)
def test_serve_refuses_bad_settings(cli, tmp_path, monkeypatch, tiny_protocol, args, says):
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    args = [str(tiny_protocol) if a == "P" else a for a in args]
    code, _, err = cli("rig", "serve", *args, "--port", "0", "--state-dir", tmp_path / "s")
    assert code == 2 and says in err, err


def test_a_rig_protocol_validates_its_params(cli, tmp_path):
    base = (
        "benchbin: 2\nname: r\nobjects: {set: primitives}\nconditions: [{name: h, heap: {count: 2}, trials: 1}]\n"
        "policies: [random]\n"
    )
    ok = write(
        tmp_path / "ok.yaml",
        base + 'backend: {name: rig, params: {url: "http://127.0.0.1:8765", token_env: BENCHBIN_RIG_TOKEN}}\n',
    )
    code, out, err = cli("validate", ok)
    assert code == 0 and "backend: rig" in out, err
    bad = write(
        tmp_path / "bad.yaml", base + 'backend: {name: rig, params: {url: "http://127.0.0.1:8765/x?token=abc"}}\n'
    )
    code, _, err = cli("validate", bad)
    assert code == 2 and "backend.params.url" in err and "the token goes in token_env" in err
    box = write(
        tmp_path / "box.yaml",
        base + 'backend: {name: rig, params: {url: "http://h:1", workspace_box_m: {low: [0, 0, 0], high: [1, 1]}}}\n',
    )
    code, _, err = cli("validate", box)
    assert code == 2 and "backend.params.workspace_box_m.high" in err
