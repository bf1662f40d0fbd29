"""Misbehaving pipe-protocol children for tests/test_subprocess_policy.py: ``pipe_faults.py MODE [ARG]``.

Modes: ``hang`` (never answers a plan), ``exit-after N`` (answers N plans per process, then exits 3),
``garbage`` (writes text instead of a frame), ``not-json`` (a frame holding text), ``bad-q`` (q = 2),
``error`` (an error reply), ``version V`` (answers the hello with version V), ``print`` (prints to
stdout before its hello), ``no-grasp`` (a null grasp with a reason), ``echo`` (describes the request
it got: views, shapes, poses, sums of the arrays, its pid and seed).
"""

import array
import os
import random
import sys
import time

from benchbin.wire.pipe_client import plan, read_frame, write_frame


def main():
    mode, arg = sys.argv[1], (sys.argv[2] if len(sys.argv) > 2 else None)
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    if mode == "print":
        print("loading my model...", flush=True)
    rng, seed, plans = random.Random(0), None, 0
    while True:
        req = read_frame(inp)
        if req is None or req["type"] == "bye":
            return
        reply = {"type": req["type"], "id": req["id"]}
        if req["type"] == "hello":
            reply["version"] = int(arg) if mode == "version" else 1
        elif req["type"] == "reset":
            seed = req["seed"]
            rng = random.Random(seed)
        elif req["type"] == "plan":
            payload = inp.read(req["payload_bytes"])
            plans += 1
            if mode == "hang":
                sys.stderr.write("hanging on purpose\n")
                sys.stderr.flush()
                time.sleep(3600)
            if mode == "exit-after" and plans > int(arg):
                sys.stderr.write(f"dying on purpose at plan {plans} of pid {os.getpid()}\n")
                sys.exit(3)
            if mode == "garbage":
                out.write(b"this is not a frame\n")
                out.flush()
                time.sleep(3600)
            if mode == "not-json":
                out.write(b"\x05\x00\x00\x00hello")
                out.flush()
                continue
            if mode == "error":
                reply = {"type": "error", "id": req["id"], "message": "CUDA out of memory (on purpose)"}
            elif mode == "no-grasp":
                reply.update(grasp=None, reason="nothing graspable (on purpose)")
            elif mode == "echo":
                reply.update(plan(req, payload, rng))
                sums = []
                for v in req["views"]:
                    d = v["depth"]
                    sums.append(sum(array.array("f", payload[d["offset"]:d["offset"] + d["nbytes"]])))
                m = req["segmask"]
                reply["info"] = {"views": req["views"], "depth_sums": sums, "pid": os.getpid(), "seed": seed,
                                 "version": req.get("version"),
                                 "mask_sum": sum(payload[m["offset"]:m["offset"] + m["nbytes"]]) if m else None,
                                 "payload_bytes": len(payload)}
            else:
                reply.update(plan(req, payload, rng))
                if mode == "bad-q":
                    reply["q"] = 2.0
        write_frame(out, reply)


if __name__ == "__main__":
    main()
