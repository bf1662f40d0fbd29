"""Rig wire overhead: the round trip per attempt (observe + execute) over loopback, excluding the
driver, and the bytes per observation.

    python bench/bench_rig.py [--attempts 200] [--tls] [--journal]

A null driver (a fixed 640 x 480 float32 depth image with a heap mask; grasps that take no time)
runs behind ``RigServer`` in its own process; this process is the client, the ``rig`` backend.
Each attempt is one ``GET /v2/observe`` and one ``POST /v2/execute``; the driver's own time (the
server measures it) is subtracted. Printed: wall time per attempt (median, p90; wall time varies on
a loaded machine), CPU time per attempt of the client and of the server (the figure to trust on a
loaded machine), where the client's time goes (decoding the observation), and the bytes of one
observation. ``--tls`` serves HTTPS with a self-signed certificate (needs ``openssl``);
``--journal`` also writes the client's attempt journal (two fsyncs per attempt) as a run does.
The server journals three fsync'd lines per attempt (observe, execute begin, execute end).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument

ROOT = Path(__file__).resolve().parents[2]  # the repository: the server runs as python -m from there
TOKEN = "bench-token-0123456789abcdef"


def null_driver():
    from benchbin.rig.driver import Capture, Driver, DriverConfig
    from benchbin.cell.workspace import WorkspaceBox
    from benchbin.types import CameraIntrinsics, Outcome

    class NullDriver(Driver):
        """A camera that returns one fixed frame and an arm that takes no time."""

        name = "null"

        def __init__(self):
            super().__init__(DriverConfig())
            rng = np.random.default_rng(0)
            self.intr = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)
            self.depth = (0.7 + 0.002 * rng.standard_normal((480, 640))).astype(np.float32)
            self.mask = np.zeros((480, 640), dtype=bool)
            self.mask[180:300, 260:380] = True
            self.depth[self.mask] -= 0.04
            self.pose = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 0.7], [0, 0, 0, 1]])

        def start_trial(self, start):
            return 10

        def capture(self):
            return Capture(self.depth, self.intr, self.pose, self.mask)

        def execute(self, grasp):
            return Outcome(False, "missed", info={"gap_m": 0.0})

        def num_objects(self):
            return 10

        def workspace(self):
            return WorkspaceBox(low=[-0.3, -0.3, -0.05], high=[0.3, 0.3, 0.5])

    return NullDriver()


def serve(state: str, cert: str | None, key: str | None) -> None:
    """The server process: print the port, serve until killed."""
    from benchbin.rig.server import open_server

    server = open_server(null_driver(), TOKEN, state, gripper_width_m=(0.0, 0.1), port=0, cert=cert, key=key)
    print(server.port, flush=True)
    server.serve_forever()


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def self_signed(folder: Path) -> tuple[str, str]:
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "1",
            "-subj",
            "/CN=127.0.0.1",
            "-addext",
            "subjectAltName=IP:127.0.0.1",
            "-keyout",
            str(key),
            "-out",
            str(cert),
        ],
        check=True,
        capture_output=True,
    )
    return str(cert), str(key)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--attempts", type=int, default=200)
    ap.add_argument("--tls", action="store_true")
    ap.add_argument("--journal", action="store_true", help="also write the client's attempt journal")
    ap.add_argument("--serve", nargs=3, metavar=("STATE", "CERT", "KEY"), help=argparse.SUPPRESS)
    add_json_argument(ap)
    args = ap.parse_args()
    if args.serve:
        state, cert, key = args.serve
        return serve(state, cert if cert != "-" else None, key if key != "-" else None)
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    from benchbin.backends.rig import RigBackend, RigConfig
    from benchbin.protocol.schema import Protocol
    from benchbin.cell.messages import decode_observation
    from benchbin.run.jobs import TrialJob
    from benchbin.types import Grasp2D, Grasp3D, GraspPlan

    tmp = Path(tempfile.mkdtemp(prefix="bench-rig-"))
    cert = key = "-"
    if args.tls:
        cert, key = self_signed(tmp)
    proc = subprocess.Popen(
        [sys.executable, "-m", "bench.perf.bench_rig", "--serve", str(tmp / "state"), cert, key],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        port = int(proc.stdout.readline())
        scheme = "https" if args.tls else "http"
        os.environ["BENCHBIN_RIG_TOKEN"] = TOKEN
        protocol = Protocol.model_validate(
            {
                "benchbin": 2,
                "name": "bench-rig",
                "objects": {"set": "primitives"},
                "conditions": [{"name": "h", "heap": {"count": 1}, "trials": 1}],
                "policies": ["random"],
                "backend": {
                    "name": "rig",
                    "params": {"url": f"{scheme}://127.0.0.1:{port}", **({"ca_file": cert} if args.tls else {})},
                },
            }
        )
        rig = RigBackend(protocol, RigConfig.model_validate(protocol.backend.params))
        job = TrialJob("h", 0, "random", 1)
        journal = rig.begin_trial(job, "benchtrial01", tmp / "run" if args.journal else None)

        class Heap:  # what reset reads of a HeapSpec
            seed, objects, drop_xy, drop_quat, friction = 1, ["box"], [], [], 0.5

            class camera:
                pose = np.eye(4)
                intrinsics = rig_intr = None

        from benchbin.types import CameraIntrinsics

        Heap.camera.intrinsics = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)
        rig.reset(Heap, [])
        grasp = Grasp3D(np.array([0.0, 0.0, 0.02]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]), 0.05)
        plan = GraspPlan(Grasp2D((320.0, 240.0), 0.0, 0.68, 0.05), q=0.5, plan_time_s=0.0)
        body = rig.client.call(
            "GET", f"/v2/observe?trial_uid=benchtrial01&seq={rig._seq}", headers={"Benchbin-Lease": rig._lease}
        ).body
        from benchbin.vision.depth import check_depth

        t_dec = time.process_time()
        for _ in range(20):
            check_depth(decode_observation(body)[1], Heap.camera.intrinsics)
        dec_ms = (time.process_time() - t_dec) / 20 * 1e3  # CPU time: the machine may be busy
        for _ in range(10):  # warm up
            rig.observe()
            rig.execute(grasp)
        if journal is not None:
            journal._write({"kind": "reset", "n0": 10})
        obs_ms, exe_ms, drv_ms = [], [], []
        c0, s0 = time.process_time(), cpu_s(proc.pid)
        for k in range(args.attempts):
            t0 = time.perf_counter()
            rig.observe()
            t1 = time.perf_counter()
            if journal is not None:
                journal.intend(k, plan, 0.0, 10)
            out = rig.execute(grasp)
            t2 = time.perf_counter()
            if journal is not None:
                from benchbin.types import AttemptRecord

                journal.record(
                    AttemptRecord(
                        job.key,
                        journal.uid,
                        "h",
                        0,
                        "random",
                        k,
                        None,
                        None,
                        0.0,
                        False,
                        out.reason,
                        0,
                        10,
                        10,
                        t2 - t1,
                        None,
                        out.info,
                    )
                )
            t3 = time.perf_counter()
            obs_ms.append((t1 - t0) * 1e3)
            drv_ms.append(out.info["rig"]["driver_s"] * 1e3)
            exe_ms.append((t3 - t1) * 1e3 - drv_ms[-1])
        c1, s1 = time.process_time(), cpu_s(proc.pid)
        rig.close()
    finally:
        proc.kill()
        proc.wait()
    per = np.array(obs_ms) + np.array(exe_ms)
    n = args.attempts
    print(
        f"rig wire overhead over loopback ({scheme}{', client journal' if args.journal else ''}), {n} attempts, "
        f"640x480 float32 depth + mask:"
    )
    print(
        f"  per attempt (observe + execute, driver excluded): median {np.median(per):.2f} ms, "
        f"p90 {np.percentile(per, 90):.2f} ms"
    )
    print(
        f"    observe median {np.median(obs_ms):.2f} ms, execute median {np.median(exe_ms):.2f} ms (driver "
        f"{np.median(drv_ms):.3f} ms, subtracted)"
    )
    print(
        f"  CPU per attempt: client {(c1 - c0) / n * 1e3:.2f} ms (of which decoding and checking the observation "
        f"{dec_ms:.2f} ms), server {(s1 - s0) / n * 1e3:.2f} ms"
    )
    print(
        f"  bytes per observation: {len(body):,} (depth.npy {480 * 640 * 4 + 128:,} stored, segmask deflated, "
        "meta.json)"
    )
    fig.figures.update(
        attempts=n,
        scheme=scheme,
        journal=args.journal,
        attempt_ms_median=np.median(per),
        attempt_ms_p90=np.percentile(per, 90),
        observe_ms_median=np.median(obs_ms),
        execute_ms_median=np.median(exe_ms),
        driver_ms_median=np.median(drv_ms),
        client_cpu_ms_per_attempt=(c1 - c0) / n * 1e3,
        decode_cpu_ms=dec_ms,
        server_cpu_ms_per_attempt=(s1 - s0) / n * 1e3,
        observation_bytes=len(body),
    )


if __name__ == "__main__":
    main()
