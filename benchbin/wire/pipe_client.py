#!/usr/bin/env python3
"""Reference client of benchbin's policy pipe protocol, version 1 (Python 3 standard library only).

Copy this file and replace ``plan`` with your policy. Run by the ``subprocess`` policy, e.g.
``params: {command: [python3, pipe_client.py]}``. It grasps the closest depth return inside the
segmask (the top of the heap), 1 cm below that surface, at a seeded random angle.

``serve(handler)`` is the request loop: it hands each request to the handler's method of the
request's type and writes the reply. benchbin's own test and benchmark children call it too.
"""

import array
import json
import math
import random
import struct
import sys

NO_REPLY = object()  # a handler's answer that writes nothing back (only a child testing benchbin wants it)


def read_frame(stream):
    head = stream.read(4)
    if len(head) < 4:
        return None  # EOF: benchbin is gone, exit
    (n,) = struct.unpack("<I", head)
    return json.loads(stream.read(n))


def write_frame(stream, message):
    data = json.dumps(message).encode()
    stream.write(struct.pack("<I", len(data)) + data)
    stream.flush()


def plan(request, payload, rng):
    d = request["views"][0]["depth"]  # the primary view; every view is in request["views"]
    depth = array.array("f", payload[d["offset"] : d["offset"] + d["nbytes"]])
    if sys.byteorder == "big":
        depth.byteswap()  # the payload is little-endian
    m = request["segmask"]
    mask = payload[m["offset"] : m["offset"] + m["nbytes"]] if m else None
    best = -1
    for i, z in enumerate(depth):
        if z > 0 and (mask is None or mask[i]) and (best < 0 or z < depth[best]):
            best = i
    if best < 0:
        return {"grasp": None, "reason": "no depth return inside the segmask"}
    width = d["shape"][1]
    grasp = {
        "center_px": [best % width, best // width],
        "angle_rad": rng.uniform(0.0, math.pi),
        "depth_m": depth[best] + 0.01,
        "width_m": 0.05,
    }
    return {"grasp": grasp, "q": 0.5, "info": {"pixel_index": best}}


def serve(handler, inp=None, out=None):
    """Answer benchbin's requests on ``inp`` (stdin) and ``out`` (stdout) until it says bye or goes.

    A request goes to the handler's method named by its type: ``hello(request)``,
    ``reset(request)``, ``plan(request, payload)`` (its payload already read). The dict the method
    returns is added to the reply ``{"type": ..., "id": ...}``; a ``"type": "error"`` with a
    ``"message"`` in it makes the reply an error. A method that returns None, or a type the handler
    has no method for, gets that reply as it is; ``NO_REPLY`` sends nothing."""
    inp = inp or sys.stdin.buffer
    out = out or sys.stdout.buffer
    sys.stdout = sys.stderr  # stdout carries frames only: print() goes to stderr
    while True:
        request = read_frame(inp)
        if request is None or request["type"] == "bye":
            return
        kind = request["type"]
        method = None if kind.startswith("_") else getattr(handler, kind, None)
        if kind == "plan":
            payload = inp.read(request["payload_bytes"])
            fields = method(request, payload) if method else None
        else:
            fields = method(request) if method else None
        if fields is NO_REPLY:
            continue
        reply = {"type": kind, "id": request["id"]}
        reply.update(fields or {})
        write_frame(out, reply)


class ClosestPoint:
    """This client's handler: the hello (version 1), a seeded reset, and ``plan``."""

    def __init__(self):
        self.rng = random.Random(0)

    def hello(self, request):
        if 1 not in request["versions"]:
            return {"type": "error", "message": "this client speaks version 1 only"}
        return {"version": 1, "name": "closest-point"}

    def reset(self, request):
        self.rng = random.Random(request["seed"])

    def plan(self, request, payload):
        return plan(request, payload, self.rng)


def main():
    serve(ClosestPoint())


if __name__ == "__main__":
    main()
