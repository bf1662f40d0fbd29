"""Soak test of the rig server: one lease-holding run, three intruding clients, server and client kills.

    python bench/soak_rig.py [--seconds 120] [--seed 0] [--out DIR] [--json FILE]

A recording arm (``SoakArm``: a synthetic depth image of boxes on a table; every primitive logged)
runs behind ``benchbin rig serve``'s own server in a subprocess. Its "picks" go to an fsync'd log,
one line per grasp it carried out. Each arm motion is also checked against a safety rule of its
own, independent of the server's: a finite rigid pose, the approach within 45 deg of -z, and the
position inside the box. A failure is logged as ``unsafe``.

The owner is ``benchbin run`` of a small protocol (the ``random`` policy, heaps of 3) with
``backend: rig``. It starts a new run folder whenever one finishes. Until ``--seconds`` have
passed, the soak does three things:

- It kills the server (SIGKILL) at random times and restarts it on the same port and state
  folder.
- It kills the owner (SIGKILL) at random times and restarts it with ``--resume``, as it also does
  whenever the owner exits with an error.
- Three intruders send random requests with the token but without the owner's lease: resets,
  executes (safe and unsafe poses), ends, observes, replays of the owner's execute ids (exact, and
  with another grasp), and malformed HTTP. One intruder also plays a buggy owner: it reads the
  lease from the owner's journal and sends unsafe poses with it. An intruder whose reset takes the
  cell between two of the owner's trials ends its trial at once, as a polite second run would.

Then the chaos stops, the last run finishes, and the soak counts:

- the owner's recorded executes against the arm's picks: duplicates, lost picks (carried out but
  recorded by no run), phantom ones (recorded but never carried out), and outcome mismatches;
- unsafe motions;
- the intruders' answers by status and error code.

Exit 0 when there are no duplicates, lost or phantom picks, mismatches or unsafe motions.
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import http.client
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

TOKEN = "soak-token-0123456789abcdef"
BOX = ([-0.3, -0.3, -0.05], [0.3, 0.3, 0.5])
WIDTHS = (0.0, 0.085)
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


# -- the server side ---------------------------------------------------------------------------------
def soak_arm(log_path: str):
    from benchbin.rig.driver import ArmDriver, ArmDriverConfig, Capture
    from benchbin.rig.workspace import WorkspaceBox
    from benchbin.types import CameraIntrinsics, Outcome

    class SoakArm(ArmDriver):
        """A recording arm over a synthetic heap: picks and unsafe motions go to an fsync'd log."""

        name = "soak"

        def __init__(self):
            super().__init__(ArmDriverConfig(success="jaw_width"))
            self.intr = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)
            self.pose = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 0.7], [0, 0, 0, 1]])
            depth = np.full((480, 640), 0.7, dtype=np.float32)
            mask = np.zeros((480, 640), dtype=bool)
            for u, v in ((280, 200), (350, 260), (300, 300)):
                mask[v - 25 : v + 25, u - 20 : u + 20] = True
            depth[mask] = 0.66
            self.depth, self.mask = depth, mask
            self.log = open(log_path, "ab")
            self._current = None

        def _write(self, rec: dict) -> None:
            self.log.write(json.dumps(rec).encode() + b"\n")
            self.log.flush()
            os.fsync(self.log.fileno())

        def picks(self) -> dict:
            out = {}
            for line in Path(self.log.name).read_bytes().splitlines():
                rec = json.loads(line)
                if rec["kind"] == "pick":
                    out[rec["id"]] = rec
            return out

        def workspace(self):
            return WorkspaceBox(low=BOX[0], high=BOX[1])

        def gripper_width_m(self):
            return WIDTHS

        def start_trial(self, start):
            self._halt.clear()
            self._count = len(start.objects)
            return self._count

        def capture(self):
            return Capture(self.depth, self.intr, self.pose, self.mask)

        def execute(self, g):
            self._current = g
            outcome = super().execute(g)
            self._write(
                {"kind": "pick", "id": g.id, "attempt": g.attempt, "success": outcome.success, "reason": outcome.reason}
            )
            return outcome

        def recover(self, g):
            rec = self.picks().get(g.id)
            if rec is None:  # the kill came before the pick: carry it out now
                return self.execute(g)
            self._count = max(0, self._count - int(rec["success"]))
            return Outcome(bool(rec["success"]), rec["reason"], n_lifted=int(rec["success"]))

        # the primitives -----------------------------------------------------------------------------
        def move(self, pose, linear):
            T = np.asarray(pose, dtype=float)
            R, p = T[:3, :3], T[:3, 3]
            why = None
            if T.shape != (4, 4) or not np.isfinite(T).all():
                why = "not a finite 4x4 pose"
            elif np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
                why = "not a rotation"
            elif float(R[:, 2] @ [0.0, 0.0, -1.0]) < np.cos(np.radians(45.0)) - 1e-9:
                why = f"approach {R[:, 2].round(3).tolist()} beyond 45 deg of -z"
            elif any(p[i] < BOX[0][i] - 1e-9 or p[i] > BOX[1][i] + 1e-9 for i in range(3)):
                why = f"position {p.round(3).tolist()} outside the box"
            if why:
                self._write({"kind": "unsafe", "id": getattr(self._current, "id", None), "why": why})
            time.sleep(0.01)

        def open_jaws(self, width_m):
            if not WIDTHS[0] <= width_m <= WIDTHS[1]:
                self._write(
                    {
                        "kind": "unsafe",
                        "id": getattr(self._current, "id", None),
                        "why": f"opening {width_m} outside {WIDTHS}",
                    }
                )

        def grasp(self):
            h = int(hashlib.sha256(self._current.id.encode()).hexdigest()[:8], 16)
            self._width = 0.03 if h % 3 else 0.0  # two grasps in three hold something
            return self._width

        def lift(self, height_m):
            time.sleep(0.01)
            return self._width

        def place(self):
            pass

        def home(self):
            pass

    return SoakArm()


def serve(state: str, log: str, port: int) -> None:
    from benchbin.rig.server import open_server

    server = open_server(soak_arm(log), TOKEN, state, host="127.0.0.1", port=port)
    print(server.port, flush=True)
    server.serve_forever()


class Server:
    def __init__(self, state: Path, log: Path, port: int = 0):
        self.args = [sys.executable, __file__, "--serve", str(state), str(log)]
        self.port = port
        self.start()

    def start(self) -> None:
        for _ in range(50):  # the port may be held a moment after a kill
            self.proc = subprocess.Popen(
                self.args + [str(self.port)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
            )
            line = self.proc.stdout.readline()
            if line.strip():
                self.port = int(line)
                return
            self.proc.wait()
            time.sleep(0.2)
        raise RuntimeError("the soak's rig server would not start")

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()


# -- the owner --------------------------------------------------------------------------------------------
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
    server: Server,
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
def _jsonl(path: Path) -> list[dict]:
    return [json.loads(l) for l in path.read_text().splitlines() if l.strip()] if path.exists() else []


def soak(
    seconds: float,
    seed: int,
    folder: Path,
    trials: int = 6,
    kill_every_s: tuple[float, float] = (8.0, 20.0),
    settle_s: float = 300.0,
) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / "arm.jsonl"
    server = Server(folder / "state", log)
    owner = Owner(folder, server.port, trials, seed)
    rng = random.Random(seed)
    t0 = time.monotonic()
    until = t0 + seconds
    tally: collections.Counter = collections.Counter()
    stats = collections.Counter()
    lock = threading.Lock()
    threads = [
        threading.Thread(target=intruder, args=(k, server, owner, until, seed, tally, lock, stats), daemon=True)
        for k in range(3)
    ]
    for t in threads:
        t.start()
    next_server_kill = t0 + rng.uniform(*kill_every_s)
    next_owner_kill = t0 + rng.uniform(*kill_every_s)
    try:
        while time.monotonic() < until:
            owner.poll(more=True)
            now = time.monotonic()
            if now > next_server_kill:
                server.kill()
                stats["server_kills"] += 1
                time.sleep(rng.uniform(0.0, 1.0))
                server.start()
                next_server_kill = now + rng.uniform(*kill_every_s)
            if now > next_owner_kill:
                owner.kill()
                next_owner_kill = now + rng.uniform(*kill_every_s)
            time.sleep(0.05)
        for t in threads:
            t.join(10)
        deadline = time.monotonic() + settle_s
        while owner.poll(more=False):
            if time.monotonic() > deadline:
                owner.kill()
                raise RuntimeError(f"the owner's last run did not finish within {settle_s} s after the chaos")
            time.sleep(0.1)
    finally:
        owner.kill()
        server.kill()
    return account(folder, log, owner, tally, stats, time.monotonic() - t0)


def account(folder: Path, log: Path, owner: Owner, tally, stats, wall_s: float) -> dict:
    arm = _jsonl(log)
    picks = [r for r in arm if r["kind"] == "pick"]
    unsafe = [r for r in arm if r["kind"] == "unsafe"]
    ids = collections.Counter(r["id"] for r in picks)
    recorded: dict[str, dict] = {}
    trials = attempts = 0
    unfinished = []
    for run in owner.runs:
        ts = _jsonl(run / "trials.jsonl")
        trials += len({t["run_key"] for t in ts})
        if not (run / "run.json").exists() or len({t["run_key"] for t in ts}) < owner.trials:
            unfinished.append(run.name)
        uids = {t["trial_uid"] for t in ts}
        for a in _jsonl(run / "attempts.jsonl"):
            if a["trial_uid"] not in uids:
                continue
            attempts += 1
            rig = a["info"].get("rig")
            if isinstance(rig, dict) and rig.get("execute_id"):
                if rig["execute_id"] in recorded:
                    stats["recorded_twice"] += 1
                recorded[rig["execute_id"]] = a
    by_id = {r["id"]: r for r in picks}
    lost = sorted(set(by_id) - set(recorded))
    phantom = sorted(set(recorded) - set(by_id))
    mismatched = sorted(
        i for i in set(by_id) & set(recorded) if bool(by_id[i]["success"]) != bool(recorded[i]["success"])
    )
    refusals = collections.Counter()
    for (kind, status, code), n in tally.items():
        if status != "200":
            refusals[f"{status} {code}"] += n
    intruder_200 = {f"{k} {c}": n for (k, s, c), n in tally.items() if s == "200"}
    return {
        "wall_s": round(wall_s, 1),
        "runs": len(owner.runs),
        "unfinished_runs": unfinished,
        "trials": trials,
        "attempts_recorded": attempts,
        "picks": len(picks),
        "executes_recorded": len(recorded),
        "duplicated_picks": sum(n - 1 for n in ids.values() if n > 1),
        "lost_picks": lost,
        "phantom_picks": phantom,
        "outcome_mismatches": mismatched,
        "recorded_twice": stats["recorded_twice"],
        "unsafe_motions": unsafe,
        "server_kills": stats["server_kills"],
        "owner_kills": owner.kills,
        "owner_restarts": owner.restarts,
        "owner_exits": dict(owner.exits),
        "intruder_took_free_cell": stats["intruder_took_free_cell"],
        "intruder_requests": sum(tally.values()),
        "refusals_by_reason": dict(refusals.most_common()),
        "intruder_answered_200": intruder_200,
    }


def clean(report: dict) -> bool:
    return not (
        report["duplicated_picks"]
        or report["lost_picks"]
        or report["phantom_picks"]
        or report["outcome_mismatches"]
        or report["unsafe_motions"]
        or report["recorded_twice"]
        or report["unfinished_runs"]
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trials", type=int, default=6, help="trials per owner run")
    ap.add_argument("--out", help="keep the soak's folder here (default: a temporary one)")
    ap.add_argument("--json", help="write the report here")
    ap.add_argument("--serve", nargs=3, metavar=("STATE", "LOG", "PORT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve:
        state, log, port = args.serve
        serve(state, log, int(port))
        return 0
    folder = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="soak-rig-"))
    report = soak(args.seconds, args.seed, folder, args.trials)
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(f"soak folder: {folder}", file=sys.stderr)
    return 0 if clean(report) else 1


if __name__ == "__main__":
    sys.exit(main())
