"""What a ``subprocess`` policy's child gets of benchbin's environment, and that secrets it echoes
back (on stderr, on stdout, in a reply) never reach the records or an error message."""

import json

import pytest

from benchbin.errors import InputError, ProtocolError
from benchbin.policy import make_policy
from benchbin.types import Observation
from benchbin.wire.child_env import DENY_PATTERNS, RIG_TOKEN_ENV, Redactor, child_environment, withheld
from conftest import box_scene
from pipe_runs import FAULTS, pipe_protocol, pipe_trial

RIG = "rig-0123456789abcdef-token"
API = "api-fedcba9876543210-key"


@pytest.fixture
def secrets_env(monkeypatch):
    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", RIG)
    monkeypatch.setenv("MY_API_TOKEN", API)
    monkeypatch.setenv("BENCHBIN_TEST_PLAIN", "plain-value-123")


# -- the scrub and the redactor ---------------------------------------------------------------------
def test_the_scrub_withholds_credential_names_and_sets_env_on_top():
    environ = {
        "PATH": "/bin",
        "BENCHBIN_RIG_TOKEN": RIG,
        "my_api_token": API,
        "GH_Auth": "short",
        "DB_PASSWORD": "hunter2hunter2",
        "HF_TOKEN": "hf_abcdefgh12345",
        "LANG": "C",
    }
    child, secrets = child_environment(environ, {"LANG": "C.UTF-8", "EXTRA": "1"}, ["HF_TOKEN", "UNSET_TOKEN"])
    assert child == {"PATH": "/bin", "LANG": "C.UTF-8", "EXTRA": "1", "HF_TOKEN": "hf_abcdefgh12345"}
    # withheld values of 8 characters or more are the secrets; "short" is withheld but not one
    assert secrets == {"BENCHBIN_RIG_TOKEN": RIG, "my_api_token": API, "DB_PASSWORD": "hunter2hunter2"}
    assert all(withheld(f"x_{p.lower()}_y") for p in DENY_PATTERNS) and not withheld("CUDA_VISIBLE_DEVICES")
    with pytest.raises(InputError, match=r"env_pass: 'BENCHBIN_RIG_TOKEN' cannot be passed"):
        child_environment(environ, None, ["BENCHBIN_RIG_TOKEN"])


def test_the_redactor_replaces_whole_escaped_and_cut_secrets():
    r = Redactor({"MY_API_TOKEN": API, "QUOTED_SECRET": 'pa"ss\\word9'}, environ={RIG_TOKEN_ENV: RIG})
    assert r.text(f"a {API} b {RIG}") == "a [redacted MY_API_TOKEN] b [redacted BENCHBIN_RIG_TOKEN]"
    assert r.text(json.dumps({"k": 'pa"ss\\word9'})) == '{"k": "[redacted QUOTED_SECRET]"}'
    assert r.text(API[10:] + " end", cut_start=True) == "[redacted MY_API_TOKEN] end"  # a tail that starts mid-secret
    assert r.text("start " + API[:10], cut_end=True) == "start [redacted MY_API_TOKEN]"
    assert r.binary(b"x" + RIG.encode()[:12], cut_end=True) == b"x[redacted BENCHBIN_RIG_TOKEN]"
    assert r.value({"a": [f"<{API}>", 3, None], API: {"b": RIG}}) == {
        "a": ["<[redacted MY_API_TOKEN]>", 3, None],
        "[redacted MY_API_TOKEN]": {"b": "[redacted BENCHBIN_RIG_TOKEN]"},
    }


# -- what the child sees ----------------------------------------------------------------------------
@pytest.mark.parametrize("env_pass", [[], ["MY_API_TOKEN", "UNSET_TOKEN"]])
def test_a_child_sees_no_secret_unless_passed(secrets_env, monkeypatch, env_pass):
    monkeypatch.delenv("UNSET_TOKEN", raising=False)
    depth, intr, inside = box_scene()
    params = {"command": FAULTS + ["env"], "env": {"SET_HERE": "1"}, **({"env_pass": env_pass} if env_pass else {})}
    p = make_policy("subprocess", params)
    try:
        p.reset(0)
        env = p.plan(Observation(depth, intr, None, inside)).info["env"]
    finally:
        p.close()
    assert "BENCHBIN_RIG_TOKEN" not in env and "UNSET_TOKEN" not in env
    assert env["BENCHBIN_TEST_PLAIN"] == "plain-value-123" and env["SET_HERE"] == "1"
    if env_pass:  # passed on purpose: it arrives, and the child may echo it
        assert env["MY_API_TOKEN"] == API
    else:
        assert "MY_API_TOKEN" not in env


@pytest.mark.parametrize(
    "params, field",
    [
        ({"env_pass": ["HF_TOKEN", "BENCHBIN_RIG_TOKEN"]}, "env_pass"),
        ({"env": {"BENCHBIN_RIG_TOKEN": "x" * 20}}, "env"),
    ],
)
def test_the_rig_token_cannot_be_given_to_a_child(params, field):
    with pytest.raises(ProtocolError, match=rf"params\.{field}: Value error, 'BENCHBIN_RIG_TOKEN' cannot be"):
        make_policy("subprocess", {"command": FAULTS + ["env"], **params})


# -- what the child says ----------------------------------------------------------------------------
def test_secrets_a_crashing_child_prints_are_not_in_its_error(tmp_path, secrets_env):
    _, attempts = pipe_trial(tmp_path, FAULTS + ["leak", "crash", RIG], failures=1, attempts=1)
    err = attempts[0].error
    assert "exited with code 3 before it answered plan request" in err
    assert "rig token None, api token None, told [redacted BENCHBIN_RIG_TOKEN]" in err  # its stderr tail
    assert RIG not in err and API not in err


@pytest.mark.parametrize(
    "where, shown",
    [
        ("hang", "told [redacted BENCHBIN_RIG_TOKEN]"),
        ("stdout", "my token is [redacted BENCHBIN_RIG_TOKEN]"),
        ("reason", "my token is [redacted BENCHBIN_RIG_TOKEN]"),
        ("error", "failed holding [redacted BENCHBIN_RIG_TOKEN]"),
        ("q", "must be a number (got '[redacted BENCHBIN_RIG_TOKEN]')"),
    ],
)
def test_a_secret_the_child_echoes_is_redacted_in_the_records(cli, tmp_path, secrets_env, where, shown):
    proto = pipe_protocol(tmp_path, FAULTS + ["leak", where, RIG], failures=1, attempts=1, timeout=1)
    code, _, err = cli("run", proto, "--out", tmp_path / "r", "--no-progress")
    assert code == 0, err
    text = (tmp_path / "r" / "attempts.jsonl").read_text()
    assert shown in text.replace('\\"', '"')
    assert RIG not in text and API not in text


def test_a_secret_in_a_plans_info_is_redacted(secrets_env):
    """``info`` is not in attempts.jsonl but goes on with the plan (replays, on_attempt hooks)."""
    depth, intr, inside = box_scene()
    p = make_policy("subprocess", {"command": FAULTS + ["leak", "info", RIG]})
    try:
        p.reset(0)
        info = p.plan(Observation(depth, intr, None, inside)).info
    finally:
        p.close()
    mark = "[redacted BENCHBIN_RIG_TOKEN]"
    assert info == {"debug": {"token": mark, "notes": [f"token={mark};", 7]}, mark: "a key"}


def test_a_rig_token_under_another_name_is_withheld_too(tmp_path):
    from benchbin.policy import PolicyContext
    from benchbin.protocol import load_protocol
    from benchbin.wire.child_env import child_environment

    proto = tmp_path / "p.yaml"
    proto.write_text(
        "benchbin: 2\nname: t\nseed: 1\nobjects: {set: primitives}\npolicies: [random]\n"
        "conditions: [{name: a, heap: {count: 2}, trials: 1}]\n"
        "backend: {name: rig, params: {url: 'http://127.0.0.1:9', token_env: CELL_KEY}}\n"
    )
    ctx = PolicyContext.from_protocol(load_protocol(proto))
    assert ctx.token_env == ("CELL_KEY",)
    env, secrets = child_environment({"CELL_KEY": "k", "PATH": "/bin"}, tokens=ctx.token_env)
    assert "CELL_KEY" not in env and secrets == {"CELL_KEY": "k"} and env["PATH"] == "/bin"
    with pytest.raises(InputError, match="CELL_KEY"):
        child_environment({"CELL_KEY": "k"}, env_pass=["CELL_KEY"], tokens=ctx.token_env)
