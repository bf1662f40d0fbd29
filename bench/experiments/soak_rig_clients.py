"""The soak's clients (bench/experiments/soak_rig.py): the owner (``benchbin run`` of a small protocol with
``backend: rig``, a new run folder whenever one finishes, ``--resume`` after a kill or an error)
and the intruders (random requests with the token but without the owner's lease, replays of the
owner's execute ids, malformed HTTP, and a buggy owner that sends unsafe poses with the owner's
lease).
"""

from __future__ import annotations

import collections
import http.client
import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from bench.experiments.soak_rig_arm import TOKEN

PROTOCOL = """
benchbin: 2
name: rig-soak
seed: {seed}
backend: {{name: rig, params: {{url: "http://127.0.0.1:{port}", token_env: BENCHBIN_RIG_TOKEN, retries: 2,
           backoff_s: 0.1, timeout_s: 5, execute_timeout_s: 30, reset_timeout_s: 30}}}}
objects: {{set: primitives}}
conditions:
  - {{name: h3, heap: {{count: 3}}, trials: {trials}}}
stop: {{consecutive_failures: 3, max_attempts: 4}}
policies: [random]
"""


class Owner:
    """``benchbin run`` of the soak protocol; a new run folder each time one finishes."""

    def __init__(self, folder: Path, port: int, trials: int, seed: int):
        self.folder, self.port, self.trials, self.seed = folder, port, trials, seed
        self.runs: list[Path] = []
        self.restarts = 0
        self.kills = 0
        self.exits: collections.Counter = collections.Counter()
        self.proc: subprocess.Popen | None = None
        self._new_run()

    def _new_run(self) -> None:
        k = len(self.runs)
        proto = self.folder / f"soak-{k}.yaml"
        proto.write_text(PROTOCOL.format(seed=self.seed * 1000 + k, port=self.port, trials=self.trials))
        self.runs.append(self.folder / f"run-{k}")
        self._start(resume=False)

    def _start(self, resume: bool) -> None:
        k = len(self.runs) - 1
        cmd = [
            sys.executable,
            "-m",
            "benchbin.cli.main",
            "run",
            str(self.folder / f"soak-{k}.yaml"),
            "--out",
            str(self.runs[-1]),
            "--workers",
            "1",
            "--no-progress",
        ] + (["--resume"] if resume else [])
        env = {**os.environ, "BENCHBIN_RIG_TOKEN": TOKEN, "OMP_NUM_THREADS": "1"}
        self.err = open(self.folder / f"run-{k}.stderr", "ab")
        self.proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=self.err)

    def poll(self, more: bool) -> bool:
        """Restart or move on; False once the last run has finished and ``more`` is False."""
        rc = self.proc.poll()
        if rc is None:
            return True
        self.err.close()
        if rc == 0:
            self.exits["finished"] += 1
            if not more:
                return False
            self._new_run()
            return True
        self.exits[f"exit {rc}" if rc > 0 else "killed"] += 1
        self.restarts += 1
        time.sleep(0.3)
        self._start(resume=True)
        return True

    def locked_out(self) -> bool:
        """Did the current run's last attempt end on a cell an intruder's reset holds? (Between the
        owner's trials the cell is free, and any client with the token may start a trial.)"""
        path = self.folder / f"run-{len(self.runs) - 1}.stderr"
        lines = path.read_text(errors="replace").splitlines() if path.exists() else []
        return bool(lines) and "cell_held" in lines[-1] and "intruder" in lines[-1]

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait()
            self.kills += 1

    def lease_and_trial(self) -> tuple[str | None, str | None]:
        """The newest journal's lease and trial uid (the buggy owner reads them)."""
        journals = sorted((self.runs[-1] / "journal").glob("*.jsonl"), key=lambda p: p.stat().st_mtime)
        if not journals:
            return None, None
        lease = uid = None
        for line in journals[-1].read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if rec.get("kind") == "start":
                uid = rec["trial_uid"]
            elif rec.get("kind") == "reset":
                lease = rec.get("lease")
        return lease, uid

    def owner_requests(self) -> list[dict]:
        out = []
        for j in (self.runs[-1] / "journal").glob("*.jsonl") if (self.runs[-1] / "journal").exists() else []:
            for line in j.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if rec.get("kind") == "intent" and "request" in rec:
                    out.append(rec["request"])
        return out


# -- the intruders ----------------------------------------------------------------------------------------
def _http(
    port: int, method: str, path: str, body: bytes | None = None, headers: dict | None = None, auth: bool = True
) -> tuple[int | str, dict]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    h = {"Authorization": f"Bearer {TOKEN}"} if auth else {}
    h.update(headers or {})
    if body is not None:
        h.setdefault("Content-Type", "application/json")
    try:
        conn.request(method, path, body=body, headers=h)
        resp = conn.getresponse()
        data = resp.read()
        try:
            doc = json.loads(data) if data else {}
        except ValueError:
            doc = {}
        return resp.status, doc if isinstance(doc, dict) else {}
    except (OSError, http.client.HTTPException):
        return "no answer", {}
    finally:
        conn.close()


def _execute(
    uid: str, attempt: int, approach=(0.0, 0.0, -1.0), axis=(1.0, 0.0, 0.0), width=0.05, center=None, rng=None
) -> dict:
    c = center or [float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.05, 0.05)), 0.03]
    return {
        "id": f"intruder-{rng.integers(1 << 40):x}",
        "trial_uid": uid,
        "attempt": attempt,
        "grasp": {"center": c, "axis": list(axis), "approach": list(approach), "width_m": width},
        "approach_m": 0.1,
        "lift_m": 0.15,
    }


UNSAFE = [
    dict(approach=(0.0, 0.0, 1.0)),
    dict(approach=(0.0, 0.0, 0.0)),
    dict(approach=(0.0, 1.0, 0.0)),
    dict(axis=(0.0, 0.0, -1.0)),
    dict(width=0.5),
    dict(approach=(0.0, 0.0, -3.0)),
]


def intruder(
    k: int,
    server,  # the soak's Server (bench/experiments/soak_rig.py): its port, read anew after each restart
    owner: Owner,
    until: float,
    seed: int,
    tally: collections.Counter,
    lock: threading.Lock,
    stats: dict,
) -> None:
    rng = np.random.default_rng([seed, k])
    pyrng = random.Random(seed * 10 + k)

    def note(kind: str, ans) -> None:
        status, doc = ans
        with lock:
            tally[(kind, str(status), doc.get("error", "") if status != 200 else "ok")] += 1

    while time.monotonic() < until:
        port = server.port
        status, st = _http(port, "GET", "/v2/status")
        trial = (st.get("trial") or {}) if status == 200 else {}
        uid = trial.get("uid") or "nobody"
        kind = pyrng.choice(
            [
                "reset",
                "reset_wrong_lease",
                "execute",
                "execute_wrong_lease",
                "execute_unsafe",
                "buggy_owner_unsafe",
                "end",
                "observe",
                "replay_exact",
                "replay_changed",
                "get_execute",
                "bad_json",
                "deep_json",
                "options",
                "unknown_path",
                "no_token",
            ]
        )
        if kind in ("reset", "reset_wrong_lease"):
            body = {
                "request_id": f"ir-{rng.integers(1 << 40):x}",
                "trial_uid": f"intr{rng.integers(1 << 40):x}",
                "trial_key": "h3/99/intruder",
                "condition": "h3",
                "seed": 1,
                "objects": ["a", "b", "c"],
            }
            h = {"Benchbin-Lease": "wrong-lease-00000000000000"} if kind == "reset_wrong_lease" else None
            ans = _http(port, "POST", "/v2/reset", json.dumps(body).encode(), h)
            note(kind, ans)
            if ans[0] == 200:  # the cell was free between two of the owner's trials: hand it back at once
                with lock:
                    stats["intruder_took_free_cell"] += 1
                note(
                    "end_own_trial",
                    _http(
                        port,
                        "POST",
                        "/v2/end",
                        json.dumps({"trial_uid": body["trial_uid"]}).encode(),
                        {"Benchbin-Lease": ans[1]["lease"]},
                    ),
                )
        elif kind in ("execute", "execute_wrong_lease"):
            h = {"Benchbin-Lease": "wrong-lease-00000000000000"} if kind == "execute_wrong_lease" else None
            body = _execute(uid, int(rng.integers(0, 6)), rng=rng)
            note(kind, _http(port, "POST", "/v2/execute", json.dumps(body).encode(), h))
        elif kind == "execute_unsafe":
            body = _execute(uid, int(rng.integers(0, 6)), rng=rng, **pyrng.choice(UNSAFE))
            note(kind, _http(port, "POST", "/v2/execute", json.dumps(body).encode()))
        elif kind == "buggy_owner_unsafe":
            lease, juid = owner.lease_and_trial()
            if lease is None:
                continue
            body = _execute(juid, 1000 + int(rng.integers(1 << 20)), rng=rng, **pyrng.choice(UNSAFE))
            note(kind, _http(port, "POST", "/v2/execute", json.dumps(body).encode(), {"Benchbin-Lease": lease}))
        elif kind == "end":
            note(kind, _http(port, "POST", "/v2/end", json.dumps({"trial_uid": uid}).encode()))
        elif kind == "observe":
            note(kind, _http(port, "GET", f"/v2/observe?trial_uid={uid}&seq={int(rng.integers(0, 20))}"))
        elif kind in ("replay_exact", "replay_changed"):
            reqs = owner.owner_requests()
            if not reqs:
                continue
            req = dict(pyrng.choice(reqs))
            if kind == "replay_changed":
                req["grasp"] = {
                    **req["grasp"],
                    "center": [req["grasp"]["center"][0] + 0.01, *req["grasp"]["center"][1:]],
                }
            note(kind, _http(port, "POST", "/v2/execute", json.dumps(req).encode()))
        elif kind == "get_execute":
            note(kind, _http(port, "GET", f"/v2/execute/intruder-{rng.integers(1 << 40):x}"))
        elif kind == "bad_json":
            note(kind, _http(port, "POST", "/v2/execute", b'{"id": "x", '))
        elif kind == "deep_json":
            note(kind, _http(port, "POST", "/v2/reset", b"[" * 100_000 + b"]" * 100_000))
        elif kind == "options":
            note(kind, _http(port, "OPTIONS", "/v2/status"))
        elif kind == "unknown_path":
            note(kind, _http(port, "GET", "/v2/../../etc/passwd"))
        else:
            note(kind, _http(port, "POST", "/v2/reset", b"{}", auth=False))
        time.sleep(float(rng.uniform(0.01, 0.08)))


# -- the soak ---------------------------------------------------------------------------------------------
