#!/usr/bin/env python3
"""Reference client of benchbin's policy pipe protocol, version 1 (Python 3 standard library only).

Copy this file and replace ``plan`` with your policy. Run by the ``subprocess`` policy, e.g.
``params: {command: [python3, pipe_client.py]}``. It grasps the closest depth return inside the
segmask (the top of the heap), 1 cm below that surface, at a seeded random angle.
"""

import array
import json
import math
import random
import struct
import sys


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


def main():
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # stdout carries frames only: print() goes to stderr
    rng = random.Random(0)
    while True:
        request = read_frame(inp)
        if request is None or request["type"] == "bye":
            return
        reply = {"type": request["type"], "id": request["id"]}
        if request["type"] == "hello":
            if 1 not in request["versions"]:
                reply = {"type": "error", "id": request["id"], "message": "this client speaks version 1 only"}
            else:
                reply.update(version=1, name="closest-point")
        elif request["type"] == "reset":
            rng = random.Random(request["seed"])
        elif request["type"] == "plan":
            reply.update(plan(request, inp.read(request["payload_bytes"]), rng))
        write_frame(out, reply)


if __name__ == "__main__":
    main()
