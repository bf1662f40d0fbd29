"""Who may talk to the rig server: the bearer token before anything else (on the server and at the
client), the token and bind rules, TLS with a self-signed certificate."""

import json
import shutil
import subprocess

import pytest

from benchbin.errors import BackendUnavailable, InputError, RigAuthError, RigError
from benchbin.cell.auth import bearer_matches, check_bind, read_token_file, server_token
from rig_fakes import TOKEN, FakeArm, execute_body, journal, request, reset_body, serve


@pytest.fixture
def cell(tmp_path):
    arm = FakeArm()
    server = serve(arm, tmp_path / "state")
    yield server, arm
    server.close()


def test_status_needs_the_token(cell):
    server, _ = cell
    status, headers, body = request(server, "GET", "/v2/status", token=None)
    assert status == 401 and body["error"] == "unauthorized" and "Bearer" in headers["WWW-Authenticate"]
    assert request(server, "GET", "/v2/status", token=TOKEN[:-1] + "x")[0] == 401
    assert request(server, "GET", "/v2/status", token=None, headers={"Authorization": TOKEN})[0] == 401  # no "Bearer"
    status, headers, body = request(server, "GET", "/v2/status")
    assert status == 200 and body["protocol"] == 2 and headers["Benchbin-Rig-Protocol"] == "2"
    assert body["driver"]["name"] == "fake" and body["trial"] is None


def test_wrong_or_missing_token_moves_nothing(cell):
    server, arm = cell
    for token in (None, "not-the-token-at-all-1234"):
        assert request(server, "POST", "/v2/reset", reset_body(), token=token)[0] == 401
        assert request(server, "POST", "/v2/execute", execute_body(), token=token)[0] == 401
        assert request(server, "POST", "/v2/stop", {}, token=token)[0] == 401
        assert request(server, "GET", "/v2/observe?trial_uid=trial0001&seq=0", token=token)[0] == 401
    assert arm.calls == [] and not server.service.stopped
    assert [r["op"] for r in journal(server)] == ["server"]  # the journal's header, nothing else
    assert request(server, "GET", "/v2/execute/x-1")[0] == 404  # nothing was stored under the id either


def test_wrong_token_at_the_client_is_an_input_error(cell, monkeypatch, tiny_protocol):
    from benchbin.backends.rig import RigBackend, RigConfig
    from benchbin.protocol import load_protocol

    server, _ = cell
    monkeypatch.setenv("RIG_T", "wrong-token-wrong-token")
    rig = RigBackend(load_protocol(tiny_protocol), RigConfig(url=server.url, token_env="RIG_T"))
    with pytest.raises(RigAuthError, match=r"refused the token on status \(401\): check \$RIG_T"):
        rig.info()
    monkeypatch.delenv("RIG_T")
    with pytest.raises(InputError, match="environment variable RIG_T is not set"):
        RigBackend(load_protocol(tiny_protocol), RigConfig(url=server.url, token_env="RIG_T"))


def test_token_and_bind_rules(tmp_path, monkeypatch):
    monkeypatch.delenv("BENCHBIN_RIG_TOKEN", raising=False)
    with pytest.raises(InputError, match="needs a bearer token"):
        server_token()
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", "short")
    with pytest.raises(InputError, match="has 5 characters; use at least 16"):
        server_token()
    f = tmp_path / "token"
    f.write_text(TOKEN + "\n")
    f.chmod(0o644)
    with pytest.raises(InputError, match="readable by others"):
        read_token_file(f)
    f.chmod(0o600)
    assert server_token(f) == TOKEN
    assert bearer_matches(f"Bearer {TOKEN}", TOKEN) and bearer_matches(f"bearer {TOKEN}", TOKEN)
    assert not bearer_matches(f"Basic {TOKEN}", TOKEN) and not bearer_matches(None, TOKEN)
    with pytest.raises(InputError, match="needs TLS"):
        check_bind("0.0.0.0", tls=False, allow_insecure_remote=False)
    check_bind("0.0.0.0", tls=True, allow_insecure_remote=False)
    check_bind("0.0.0.0", tls=False, allow_insecure_remote=True)
    check_bind("::1", tls=False, allow_insecure_remote=False)


def _self_signed(folder):
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "1",
            "-subj",
            "/CN=127.0.0.1",
            "-addext",
            "subjectAltName=IP:127.0.0.1,DNS:localhost",
            "-keyout",
            str(key),
            "-out",
            str(cert),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    return cert, key


@pytest.mark.skipif(
    shutil.which("openssl") is None, reason="needs the openssl command to make a self-signed certificate"
)
def test_tls_with_a_self_signed_certificate(tmp_path):
    from benchbin.backends.rig.client import RigClient

    cert, key = _self_signed(tmp_path)
    server = serve(FakeArm(), tmp_path / "state", cert=str(cert), key=str(key))
    try:
        assert server.url.startswith("https://127.0.0.1:")
        client = RigClient(server.url, TOKEN, ca_file=str(cert), retries=0)
        ans = client.call("GET", "/v2/status")
        assert ans.status == 200 and json.loads(ans.body)["protocol"] == 2
        assert (
            RigClient(server.url, "wrong-token-wrong-token", ca_file=str(cert), retries=0)
            .call("GET", "/v2/status")
            .status
            == 401
        )
        with pytest.raises(RigError, match="TLS certificate is not trusted"):
            RigClient(server.url, TOKEN, retries=0).call("GET", "/v2/status")
        plain = RigClient(server.url.replace("https", "http"), TOKEN, retries=0)
        with pytest.raises(BackendUnavailable, match="got no answer after 1 tries"):  # plain HTTP to a TLS port
            plain.call("GET", "/v2/status")
    finally:
        server.close()
