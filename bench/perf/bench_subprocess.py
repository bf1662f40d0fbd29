"""Overhead of the ``subprocess`` policy per plan call: a 640x480 observation over loopback pipes to a
child that replies at once (it reads the whole request, then answers a fixed grasp).

    .venv/bin/python bench/bench_subprocess.py [--calls 500] [--views 1] [--no-mask] [--pipe-bytes N]

Prints the median and p90 wall time per ``policy.plan`` call (request built, written, read by the
child, reply read and checked), the parent's CPU time per call, and the request's size; the encode
step alone (``plan_request``) is timed too.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.wire.pipe_client import serve

ROOT = Path(__file__).resolve().parents[2]  # the repository: the child runs as python -m from there


class _Child:
    """Reply at once: the payload is read (by ``serve``), a fixed grasp answered."""

    def hello(self, req):
        return {"version": 1}

    def plan(self, req, payload):
        return {
            "grasp": {"center_px": [320, 240], "angle_rad": 0.0, "depth_m": 0.7, "width_m": 0.05},
            "q": 0.5,
            "info": {"cpu_s": time.process_time()},
        }


def child() -> None:
    """The child's side: the reference client's request loop with a handler that answers at once."""
    serve(_Child())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=500)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--views", type=int, default=1, help="views per observation (VGN: 6)")
    ap.add_argument("--no-mask", action="store_true", help="send no segmask")
    ap.add_argument(
        "--pipe-bytes",
        type=int,
        default=None,
        help="resize the request pipe after the start (65536: Linux's default, against the 1 MiB benchbin asks for)",
    )
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:

    from benchbin.policy import make_policy
    from benchbin.types import CameraIntrinsics, Observation, View
    from benchbin.wire.policy_pipe import plan_request

    rng = np.random.default_rng(0)
    intr = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)
    depths = [rng.uniform(0.6, 0.75, (480, 640)).astype(np.float32) for _ in range(args.views)]
    mask = None if args.no_mask else rng.random((480, 640)) < 0.3
    pose = np.eye(4)
    obs = Observation(
        depths[0], intr, pose, mask, views=[View(d, intr, pose) for d in depths] if args.views > 1 else None
    )
    request_bytes = len(plan_request(1, obs))

    t = []
    for _ in range(200):
        t0 = time.perf_counter()
        plan_request(1, obs)
        t.append(time.perf_counter() - t0)
    encode_ms = 1e3 * float(np.median(t))

    policy = make_policy(
        "subprocess",
        {
            "command": [sys.executable, "-m", "bench.perf.bench_subprocess", "--child"],
            "cwd": str(ROOT),
            "timeout_s": 10,
        },
    )
    try:
        policy.reset(0)
        pipe_bytes = policy._child.pipe_bytes
        if args.pipe_bytes:
            import fcntl

            fd = policy._child.proc.stdin.fileno()
            fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, args.pipe_bytes)
            pipe_bytes = fcntl.fcntl(fd, fcntl.F_GETPIPE_SZ)
        for _ in range(args.warmup):
            policy.plan(obs)
        walls = []
        c0 = time.process_time()
        first = policy.plan(obs).info["cpu_s"]  # the child's own CPU clock
        for _ in range(args.calls):
            t0 = time.perf_counter()
            plan = policy.plan(obs)
            walls.append(time.perf_counter() - t0)
        cpu_ms = 1e3 * (time.process_time() - c0) / (args.calls + 1)
        child_ms = 1e3 * (plan.info["cpu_s"] - first) / args.calls
        assert plan is not None and plan.q == 0.5
    finally:
        policy.close()
    w = 1e3 * np.asarray(walls)
    out = {
        "calls": args.calls,
        "views": args.views,
        "mask": not args.no_mask,
        "request_bytes": request_bytes,
        "pipe_bytes": pipe_bytes,
        "median_ms": round(float(np.median(w)), 3),
        "p90_ms": round(float(np.percentile(w, 90)), 3),
        "max_ms": round(float(w.max()), 3),
        "parent_cpu_ms": round(cpu_ms, 3),
        "child_cpu_ms": round(child_ms, 3),
        "encode_ms": round(encode_ms, 3),
    }
    fig.figures.update(out)
    print(
        f"{args.calls} calls, {args.views} view(s) 640x480{' + mask' if out['mask'] else ''}, "
        f"{request_bytes:,} bytes per request ({pipe_bytes} B pipe): median {out['median_ms']} ms, "
        f"p90 {out['p90_ms']} ms, "
        f"max {out['max_ms']} ms; CPU per call: parent {out['parent_cpu_ms']} ms, child {out['child_cpu_ms']} ms "
        f"(encoding alone {out['encode_ms']} ms)"
    )


if __name__ == "__main__":
    if sys.argv[1:] == ["--child"]:
        child()
    else:
        main()
