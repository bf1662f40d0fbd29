import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchbin import registry
from benchbin.policy import Policy
from benchbin.results import load_run
from builders import protocol_file


def _run_file(tmp_path, name, trials, policies, **sections):
    """``tmp_path / "p.yaml"``: ``trials`` short trials of ``policies`` on heaps of three."""
    return protocol_file(
        tmp_path / "p.yaml",
        name=name,
        seed=4,
        conditions=[{"name": "h3", "heap": {"count": 3}, "trials": trials}],
        stop={"consecutive_failures": 2, "max_attempts": 3},
        policies=policies,
        **sections,
    )


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(l) for l in path.read_text().splitlines() if l.strip()]


@pytest.mark.smoke
def test_tiny_protocol_end_to_end(cli, tiny_protocol, tmp_path):
    out = tmp_path / "run"
    code, stdout, err = cli("run", tiny_protocol, "--out", out, "--workers", "1", "--no-progress")
    assert code == 0, err
    meta = json.loads((out / "run.json").read_text())
    for key in ("protocol", "protocol_hash", "versions", "git_commit", "backend", "trial_seeds", "plugins"):
        assert key in meta
    assert meta["backend"]["name"] == "pybullet" and "pybullet" in meta["versions"]
    trials, attempts = _jsonl(out / "trials.jsonl"), _jsonl(out / "attempts.jsonl")
    assert sorted(t["run_key"] for t in trials) == ["heap3/0/force-closure", "heap3/0/random"]
    assert sum(t["n_attempts"] for t in trials) == len(attempts)
    assert all(a["plan_time_s"] is not None and a["plan_time_s"] >= 0 for a in attempts)
    # both policies met the same heap
    assert trials[0]["objects"] == trials[1]["objects"] and trials[0]["seed"] == trials[1]["seed"]
    code, stdout, err = cli("report", out, "--json")
    payload = json.loads(stdout)
    rows = payload["rows"]
    assert [(c["policy"], c["reference"]) for c in payload["comparisons"]][:1] == [("force-closure", "random")]
    assert {r["policy"] for r in rows} == {"random", "force-closure"}
    for r in rows:
        for k in (
            "condition",
            "policy",
            "trials",
            "attempts",
            "successes",
            "success_rate",
            "ap",
            "percent_cleared",
            "pph",
        ):
            assert k in r
        assert r["attempts"] == sum(t["n_attempts"] for t in trials if t["policy"] == r["policy"])
    code, stdout, err = cli("report", out, "--out", tmp_path / "rep")
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "heap3 Success %" in md and "| random |" in md and "PPH" in md
    assert (tmp_path / "rep" / "report.html").exists() and (tmp_path / "rep" / "figures" / "clearance.png").exists()


def _strip(rows, drop=("plan_time_s", "exec_time_s", "trial_uid", "wall_s", "info")):
    return [
        {k: v for k, v in r.items() if k not in drop and not (isinstance(v, dict) and "plan_time_s" in v)} for r in rows
    ]


def _marked_processes(marker: str) -> list[int]:
    """The live processes whose environment holds ``marker`` (Linux /proc)."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if marker.encode() in (d / "environ").read_bytes():
                state = (d / "stat").read_text().split()[2]
                if state != "Z":
                    found.append(int(d.name))
        except OSError:
            continue
    return found


@pytest.mark.slow  # two runs of 24 short trials in subprocesses: CI runs it with the slow set
@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs Linux /proc")
def test_sigterm_stops_the_workers_too(tmp_path):
    """SIGTERM to `benchbin run` ends it like an interrupt: the trial workers stop with it (none is
    left running its trial), it exits 143, and what it finished resumes."""
    proto = _run_file(tmp_path, "term", 12, ["random", "force-closure"])
    out = tmp_path / "run"
    marker = f"BENCHBIN_TEST_MARK=term-{os.getpid()}-{time.time_ns()}"
    env = {**os.environ, marker.split("=")[0]: marker.split("=")[1]}
    cmd = [sys.executable, "-m", "benchbin.cli.main", "run", str(proto), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen([*cmd, "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    trials_file = out / "trials.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline:
        if trials_file.exists() and len(trials_file.read_text().splitlines()) >= 2:
            break
        if proc.poll() is not None:
            pytest.fail(f"run ended before it could be stopped: {proc.stderr.read().decode()}")
        time.sleep(0.05)
    assert len(_marked_processes(marker)) >= 2  # the run and its workers
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    assert "terminated; finished trials are saved" in proc.stderr.read().decode()
    deadline = time.time() + 10
    while _marked_processes(marker) and time.time() < deadline:
        time.sleep(0.1)
    assert _marked_processes(marker) == []
    res = subprocess.run([*cmd, "--resume", "--no-progress"], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    assert len({t["run_key"] for t in _jsonl(trials_file)}) == 24


@pytest.mark.slow  # a few seconds: CI runs it with the slow set
def test_same_seed_same_results(cli, tmp_path):
    proto = _run_file(tmp_path, "det", 2, ["force-closure"])
    for d in ("a", "b"):
        assert cli("run", proto, "--out", tmp_path / d, "--workers", "1", "--no-progress")[0] == 0
    a = sorted(_jsonl(tmp_path / "a" / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"]))
    b = sorted(_jsonl(tmp_path / "b" / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"]))
    assert _strip(a) == _strip(b)
    # two workers give the same results as one
    assert cli("run", proto, "--out", tmp_path / "c", "--workers", "2", "--no-progress")[0] == 0
    c = sorted(_jsonl(tmp_path / "c" / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"]))
    assert _strip(a) == _strip(c)


class Exploding(Policy):
    name = "explode"

    def plan(self, obs):
        raise RuntimeError("kaboom at the policy")


def test_policy_that_raises_is_recorded_and_the_run_goes_on(cli, tmp_path):
    registry.policies.register("explode", Exploding)
    try:
        proto = _run_file(tmp_path, "boom", 1, ["explode", "random"])
        code, out, err = cli("run", proto, "--out", tmp_path / "r", "--workers", "1", "--no-progress")
    finally:
        registry.policies.unregister("explode")
    assert code == 0, err
    attempts = _jsonl(tmp_path / "r" / "attempts.jsonl")
    boom = [a for a in attempts if a["policy"] == "explode"]
    assert len(boom) == 2 and all(a["reason"] == "policy_error" for a in boom)
    assert all("kaboom at the policy" in a["error"] for a in boom)
    assert any(a["policy"] == "random" for a in attempts)
    trials = {t["policy"]: t for t in _jsonl(tmp_path / "r" / "trials.jsonl")}
    assert trials["explode"]["stop_reason"] == "consecutive_failures"
    # the run says so, naming the policy (its row alone would read 0.0 silently)
    assert "policy 'explode' raised on every one of its 2 plan calls" in err
    assert "RuntimeError: kaboom at the policy" in err and "policy 'random'" not in err


def test_existing_run_dir_is_not_overwritten(cli, tiny_protocol, tmp_path):
    out = tmp_path / "run"
    assert cli("run", tiny_protocol, "--out", out, "--workers", "1", "--no-progress")[0] == 0
    before = (out / "attempts.jsonl").read_bytes()
    code, _, err = cli("run", tiny_protocol, "--out", out, "--workers", "1", "--no-progress")
    assert code == 2 and "--resume" in err
    assert (out / "attempts.jsonl").read_bytes() == before
    code, _, err = cli("run", tiny_protocol, "--out", out, "--resume", "--set", "seed=99", "--no-progress")
    assert code == 2 and "first difference at seed (the record's 1, now 99)" in err, err


@pytest.mark.slow
def test_sigkill_then_resume_loses_and_duplicates_nothing(tmp_path):
    proto = _run_file(tmp_path, "kill", 8, ["random", "force-closure"])
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "benchbin.cli.main",
        "run",
        str(proto),
        "--out",
        str(out),
        "--workers",
        "1",
        "--no-progress",
    ]
    env = {**os.environ}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    trials_file = out / "trials.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline:
        if trials_file.exists() and len(trials_file.read_text().splitlines()) >= 3:
            break
        if proc.poll() is not None:
            pytest.fail(f"run ended before it could be killed: {proc.stderr.read().decode()}")
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = len(_jsonl(trials_file))
    assert 3 <= done_before < 16
    res = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    run = load_run(out)
    keys = [t["run_key"] for t in _jsonl(trials_file)]
    assert len(keys) == len(set(keys)) == 16
    assert sum(t["n_attempts"] for t in run.trials) == len(run.attempts)
    pairs = [(a["run_key"], a["attempt"]) for a in run.attempts]
    assert len(pairs) == len(set(pairs))


@pytest.mark.slow  # a few seconds: CI runs it with the slow set
def test_quasi_static_supervisor_runs_are_deterministic(cli, tmp_path):
    quasi_static = {"name": "pybullet", "execution": "quasi_static"}
    proto = _run_file(tmp_path, "qs", 1, ["supervisor", "force-closure"], backend=quasi_static)
    runs = []
    for d in ("a", "b"):
        code, out, err = cli("run", proto, "--out", tmp_path / d, "--workers", "1", "--no-progress")
        assert code == 0, err
        runs.append(sorted(_jsonl(tmp_path / d / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"])))
    assert _strip(runs[0]) == _strip(runs[1])
    sup = [a for a in runs[0] if a["policy"] == "supervisor"]
    assert sup and all(a["success"] for a in sup if a["reason"] != "no_grasp")


@pytest.mark.slow
def test_ray_executor_gives_the_same_results(cli, tmp_path):
    import ray  # noqa: F401  (in the dev extra the README installs)

    proto = _run_file(tmp_path, "ray", 2, ["force-closure", "random"])
    assert cli("run", proto, "--out", tmp_path / "local", "--workers", "1", "--no-progress")[0] == 0
    code, out, err = cli(
        "run", proto, "--out", tmp_path / "ray", "--workers", "2", "--executor", "ray", "--no-progress"
    )
    assert code == 0, err
    a = sorted(_jsonl(tmp_path / "local" / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"]))
    b = sorted(_jsonl(tmp_path / "ray" / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"]))
    assert _strip(a) == _strip(b) and len(_jsonl(tmp_path / "ray" / "trials.jsonl")) == 4


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_two_node_ray_cluster_on_loopback_runs_as_the_local_executor(cli, tmp_path, monkeypatch):
    """The multi-node recipe of docs/platforms.md, on one machine: a head and a worker node started
    with `ray start` on 127.0.0.1, benchbin run --executor ray with RAY_ADDRESS, the same attempts
    as the local executor. It proves the wiring, not the scaling."""
    import subprocess
    import sys

    import ray

    ray_cli = str(Path(sys.executable).parent / "ray")
    address = f"127.0.0.1:{_free_port()}"
    head = [ray_cli, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={address.split(':')[1]}",
            "--num-cpus=1", "--include-dashboard=false", "--disable-usage-stats"]  # fmt: skip
    node = [ray_cli, "start", f"--address={address}", "--num-cpus=1", "--disable-usage-stats"]
    proto = _run_file(tmp_path, "cluster", 2, ["force-closure", "random"])
    assert cli("run", proto, "--out", tmp_path / "local", "--workers", "1", "--no-progress")[0] == 0
    try:
        for cmd in (head, node):
            subprocess.run(cmd, check=True, capture_output=True, timeout=120)
        monkeypatch.setenv("RAY_ADDRESS", address)
        ray.init(logging_level="ERROR")
        try:
            assert len([n for n in ray.nodes() if n["Alive"]]) == 2 and ray.cluster_resources()["CPU"] == 2
        finally:
            ray.shutdown()
        code, out, err = cli(
            "run", proto, "--out", tmp_path / "ray", "--workers", "2", "--executor", "ray", "--no-progress"
        )
        assert code == 0, err
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)
    a = sorted(_jsonl(tmp_path / "local" / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"]))
    b = sorted(_jsonl(tmp_path / "ray" / "attempts.jsonl"), key=lambda r: (r["run_key"], r["attempt"]))
    assert _strip(a) == _strip(b) and len(_jsonl(tmp_path / "ray" / "trials.jsonl")) == 4
