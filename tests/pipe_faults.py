"""Misbehaving pipe-protocol children for tests/e2e/test_subprocess_policy.py: ``pipe_faults.py MODE [ARG]``.

Modes: ``hang`` (never answers a plan), ``exit-after N`` (answers N plans per process, then exits 3),
``garbage`` (writes text instead of a frame), ``not-json`` (a frame holding text), ``bad-q`` (q = 2),
``error`` (an error reply), ``version V`` (answers the hello with version V), ``print`` (prints to
stdout before its hello), ``no-grasp`` (a null grasp with a reason), ``echo`` (describes the request
it got: views, shapes, poses, sums of the arrays, its pid and seed), ``env`` (a grasp whose info holds
the child's whole environment), ``leak WHERE SECRET`` (writes ``$BENCHBIN_RIG_TOKEN``, ``$MY_API_TOKEN``
and SECRET to stderr at its first plan, then puts SECRET where WHERE says: ``crash`` exits 3, ``hang``
never answers, ``stdout`` writes it as text instead of a frame, ``info`` / ``reason`` / ``error`` / ``q``
put it in a grasp's info, a null grasp's reason, an error reply's message, the reply's q),
``orphans PIDFILE`` (at its first plan starts two processes that sleep 30 s holding its stdout and
stderr, writes its pid and theirs to PIDFILE, and exits 0).
"""

import array
import os
import random
import sys
import time

from benchbin.wire.pipe_client import NO_REPLY, plan, serve


class FaultyChild:
    """The handler of ``serve``: the reference client's answers, broken as MODE says."""

    def __init__(self, mode: str, arg: str | None, secret: str | None, out):
        self.mode, self.arg, self.secret, self.out = mode, arg, secret, out
        self.rng, self.seed, self.plans = random.Random(0), None, 0

    def hello(self, req):
        return {"version": int(self.arg) if self.mode == "version" else 1}

    def reset(self, req):
        self.seed = req["seed"]
        self.rng = random.Random(self.seed)

    def plan(self, req, payload):
        mode, arg, secret, out = self.mode, self.arg, self.secret, self.out
        self.plans += 1
        if mode == "hang":
            sys.stderr.write("hanging on purpose\n")
            sys.stderr.flush()
            time.sleep(3600)
        if mode == "exit-after" and self.plans > int(arg):
            sys.stderr.write(f"dying on purpose at plan {self.plans} of pid {os.getpid()}\n")
            sys.exit(3)
        if mode == "leak":
            sys.stderr.write(
                f"rig token {os.environ.get('BENCHBIN_RIG_TOKEN')}, api token "
                f"{os.environ.get('MY_API_TOKEN')}, told {secret}\n"
            )
            sys.stderr.flush()
            if arg == "crash":
                sys.exit(3)
            if arg == "hang":
                time.sleep(3600)
            if arg == "stdout":
                out.write(f"my token is {secret}\n".encode())
                out.flush()
                time.sleep(3600)
        if mode == "orphans":
            pids = [os.getpid()]
            for _ in range(2):
                pid = os.fork()
                if pid == 0:  # holds the inherited stdout and stderr open while it sleeps
                    time.sleep(30)
                    os._exit(0)
                pids.append(pid)
            with open(arg, "w") as f:
                f.write(" ".join(map(str, pids)))
            sys.stderr.write("left 2 processes behind\n")
            sys.stderr.flush()
            os._exit(0)
        if mode == "garbage":
            out.write(b"this is not a frame\n")
            out.flush()
            time.sleep(3600)
        if mode == "not-json":
            out.write(b"\x05\x00\x00\x00hello")
            out.flush()
            return NO_REPLY
        if mode == "error":
            return {"type": "error", "message": "CUDA out of memory (on purpose)"}
        if mode == "leak" and arg == "error":
            return {"type": "error", "message": f"failed holding {secret}"}
        if mode == "leak" and arg == "reason":
            return {"grasp": None, "reason": f"nothing graspable; my token is {secret}"}
        if mode == "no-grasp":
            return {"grasp": None, "reason": "nothing graspable (on purpose)"}
        reply = plan(req, payload, self.rng)
        if mode == "echo":
            sums = []
            for v in req["views"]:
                d = v["depth"]
                sums.append(sum(array.array("f", payload[d["offset"] : d["offset"] + d["nbytes"]])))
            m = req["segmask"]
            reply["info"] = {
                "views": req["views"],
                "depth_sums": sums,
                "pid": os.getpid(),
                "seed": self.seed,
                "version": req.get("version"),
                "mask_sum": sum(payload[m["offset"] : m["offset"] + m["nbytes"]]) if m else None,
                "payload_bytes": len(payload),
            }
            return reply
        if mode == "bad-q":
            reply["q"] = 2.0
        if mode == "env":
            reply["info"] = {"env": dict(os.environ)}
        if mode == "leak" and arg == "info":
            reply["info"] = {"debug": {"token": secret, "notes": [f"token={secret};", 7]}, secret: "a key"}
        if mode == "leak" and arg == "q":
            reply["q"] = secret
        return reply


def main():
    mode, arg = sys.argv[1], (sys.argv[2] if len(sys.argv) > 2 else None)
    secret = sys.argv[3] if len(sys.argv) > 3 else None
    out = sys.stdout.buffer
    if mode == "print":
        print("loading my model...", flush=True)
    serve(FaultyChild(mode, arg, secret, out), sys.stdin.buffer, out)


if __name__ == "__main__":
    main()
