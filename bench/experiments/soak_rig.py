"""Soak test of the rig server: one lease-holding run, three intruding clients, server and client kills.

    python -m bench.experiments.soak_rig [--seconds 120] [--seed 0] [--out DIR] [--json [PATH]]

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

The arm and the server it runs behind are in ``soak_rig_arm.py``, the owner and the intruders in
``soak_rig_clients.py``; this file runs the soak and counts.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench.experiments.soak_rig_arm import serve
from bench.experiments.soak_rig_clients import Owner, intruder
from bench.figures import Figures, add_json_argument
from benchbin.rig.release import request_release

ROOT = Path(__file__).resolve().parents[2]  # the repository: the server runs as python -m from there


class Server:
    def __init__(self, state: Path, log: Path, port: int = 0):
        self.args = [sys.executable, "-m", "bench.experiments.soak_rig", "--serve", str(state), str(log)]
        self.port = port
        self.start()

    def start(self) -> None:
        for _ in range(50):  # the port may be held a moment after a kill
            self.proc = subprocess.Popen(
                self.args + [str(self.port)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=ROOT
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
    released = {"at_restart": -1}

    def free_the_cell() -> None:  # what the operator does: benchbin rig release
        if owner.restarts != released["at_restart"] and owner.locked_out():
            released["at_restart"] = owner.restarts
            request_release(folder / "state", "soak: an intruder's reset took the free cell", wait_s=5.0)
            stats["operator_releases"] += 1

    try:
        while time.monotonic() < until:
            owner.poll(more=True)
            free_the_cell()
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
            free_the_cell()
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
    ap.add_argument("--serve", nargs=3, metavar=("STATE", "LOG", "PORT"), help=argparse.SUPPRESS)
    add_json_argument(ap)
    args = ap.parse_args()
    if args.serve:
        state, log, port = args.serve
        serve(state, log, int(port))
        return 0
    with Figures(__spec__, args) as fig:
        folder = Path(args.out).resolve() if args.out else Path(tempfile.mkdtemp(prefix="soak-rig-"))
        report = soak(args.seconds, args.seed, folder, args.trials)
        fig.figures.update(report, clean=clean(report))
        print(json.dumps(report, indent=2))
        print(f"soak folder: {folder}", file=sys.stderr)
    return 0 if clean(report) else 1


if __name__ == "__main__":
    sys.exit(main())
