"""A rerun recording of one trial, written to its own ``.rrd`` file while the trial runs.

Timeline ``attempt``: step i holds what the policy saw before attempt i and what came of it; the
step after the last attempt holds the heap as the trial left it and why the trial ended.

    world                      right-handed, z up (the table plane is z = 0)
    world/camera               camera pose (Transform3D) and intrinsics (Pinhole)
    world/camera/depth         the noisy depth image the policy planned on (metres)
    world/camera/grasp         the chosen grasp in the image: jaw axis across the opening
    world/camera/candidates    candidate grasp centres coloured by score (where the policy gives them)
    world/points               the depth image's point cloud in the world frame (every 4th pixel)
    world/heap/<set>/<object>  each object's pose (Transform3D); its mesh is logged once
    world/grasp                the chosen grasp's frame; world/grasp/gripper: jaws + palm (boxes)
    attempt/outcome            "success" or the failure reason with its detail (TextLog)
    attempt/success, /q        1 or 0, and the policy's confidence (Scalars)
    trial                      trial key, seed, objects (TextDocument); trial/end: the stop reason

A policy shows its candidates by putting ``candidates`` in ``GraspPlan.info``: a mapping with
``center_px`` (n, 2) pixel (u, v) and ``q`` (n,) scores in [0, 1] (optionally ``angle_rad``).

One RecordingStream per trial, saved to ``<file>.part`` and renamed when the trial ends, so a
killed trial leaves no file that looks finished and parallel workers never share a stream.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np

from ..errors import ReplayError
from ..gripper_geometry import GripperGeometry

POINT_STRIDE = 4  # point cloud: every 4th pixel in both directions (19,200 points at 640 x 480)
INSTALL_HINT = "pip install 'benchbin[record]'"


def check_rerun() -> None:
    """Raise ReplayError when rerun-sdk is not installed (without importing it: a process that
    forks workers should not start rerun's threads first)."""
    if importlib.util.find_spec("rerun") is None:
        raise ReplayError(f"recording replays needs rerun-sdk, which is not installed: {INSTALL_HINT}")


def _rerun():
    check_rerun()
    import rerun

    return rerun


def _q_colors(q: np.ndarray) -> np.ndarray:
    """Scores in [0, 1] to RGB: red (0) through yellow to green (1)."""
    q = np.clip(np.nan_to_num(np.asarray(q, dtype=float)), 0.0, 1.0)
    r = np.clip(2.0 * (1.0 - q), 0.0, 1.0)
    g = np.clip(2.0 * q, 0.0, 1.0)
    return (np.stack([r, g, np.zeros_like(q)], axis=1) * 255).astype(np.uint8)


def _transform(rr, pose: np.ndarray):
    return rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3])


class TrialRecorder:
    """Logs one trial. Hand ``observe`` and ``attempt`` to ``run_trial`` as its hooks, then call
    ``finish`` with the trial record."""

    def __init__(self, path: str | Path, job, gripper, recording_id: str):
        self.rr = rr = _rerun()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.part = self.path.with_name(self.path.name + ".part")
        self.job = job
        self.gripper = gripper
        self.rec = rr.RecordingStream("benchbin", recording_id=recording_id)
        self.rec.save(self.part)
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log("trial", rr.TextDocument(f"trial {job.key}, heap seed {job.seed}"), static=True)
        self.shown: set[str] = set()  # heap objects logged so far and not yet cleared
        self.backend = None

    def _step(self, i: int) -> None:
        self.rec.set_time("attempt", sequence=int(i))

    def _heap(self, backend) -> None:
        """Log every heap object's pose (and its mesh the first time); clear those gone."""
        if backend is None or not getattr(type(backend), "grants_state", False):
            return
        rr, rec = self.rr, self.rec
        now = set()
        for obj in backend.state().objects:
            path = "world/heap/" + "/".join(rr.escape_entity_path_part(p) for p in obj.name.split("/"))
            now.add(path)
            if path not in self.shown:
                mesh = obj.asset.mesh
                rec.log(
                    path,
                    rr.Mesh3D(
                        vertex_positions=np.asarray(mesh.vertices, dtype=np.float32),
                        triangle_indices=np.asarray(mesh.faces, dtype=np.uint32),
                        vertex_normals=np.asarray(mesh.vertex_normals, dtype=np.float32),
                    ),
                )
            rec.log(path, _transform(rr, obj.pose))
        for path in self.shown - now:
            rec.log(path, rr.Clear(recursive=True))
        self.shown = now

    # -- hooks of run_trial ------------------------------------------------------------------------
    def observe(self, step: int, obs, backend) -> None:
        rr, rec = self.rr, self.rec
        self.backend = backend
        self._step(step)
        intr = obs.intrinsics
        depth = np.asarray(obs.depth, dtype=np.float32)
        if obs.camera_pose is not None:
            rec.log("world/camera", _transform(rr, obs.camera_pose))
        rec.log(
            "world/camera",
            rr.Pinhole(
                focal_length=[intr.fx, intr.fy],
                principal_point=[intr.cx, intr.cy],
                width=intr.width,
                height=intr.height,
                camera_xyz=rr.ViewCoordinates.RDF,
            ),
        )
        rec.log("world/camera/depth", rr.DepthImage(depth, meter=1.0))
        if obs.camera_pose is not None:
            sub = depth[::POINT_STRIDE, ::POINT_STRIDE]
            v, u = np.indices(sub.shape)
            ok = np.isfinite(sub) & (sub > 0)
            z = sub[ok]
            pts = np.stack(
                [(u[ok] * POINT_STRIDE - intr.cx) * z / intr.fx, (v[ok] * POINT_STRIDE - intr.cy) * z / intr.fy, z],
                axis=1,
            )
            world = pts @ obs.camera_pose[:3, :3].T + obs.camera_pose[:3, 3]
            rec.log("world/points", rr.Points3D(world.astype(np.float32), radii=0.001))
        self._heap(backend)

    def attempt(self, obs, plan, outcome, record) -> None:
        rr, rec = self.rr, self.rec
        self._step(record.attempt)
        if plan is None:
            for path in ("world/camera/grasp", "world/camera/candidates", "world/grasp"):
                rec.log(path, rr.Clear(recursive=True))
        else:
            self._grasp(obs, plan, outcome.success)
        detail = outcome.info.get("detail") or record.error
        text = f"attempt {record.attempt}: {outcome.reason}" + (f" ({detail})" if detail else "")
        rec.log("attempt/outcome", rr.TextLog(text, level="INFO" if outcome.success else "WARN"))
        rec.log("attempt/success", rr.Scalars([1.0 if outcome.success else 0.0]))
        if record.q is not None:
            rec.log("attempt/q", rr.Scalars([float(record.q)]))

    def _grasp(self, obs, plan, success: bool) -> None:
        rr, rec = self.rr, self.rec
        g, intr = plan.grasp, obs.intrinsics
        color = [40, 200, 60] if success else [220, 50, 40]
        half_px = 0.5 * g.width_m * intr.fx / max(g.depth_m, 1e-6)
        axis = np.array([np.cos(g.angle_rad), np.sin(g.angle_rad)])
        c = np.asarray(g.center_px, dtype=float)
        rec.log(
            "world/camera/grasp", rr.LineStrips2D([[c - half_px * axis, c + half_px * axis]], colors=[color], radii=1.5)
        )
        cands = plan.info.get("candidates") if isinstance(plan.info, dict) else None
        if cands is not None and len(cands.get("q", ())):
            q = np.asarray(cands["q"], dtype=float)
            rec.log(
                "world/camera/candidates",
                rr.Points2D(np.asarray(cands["center_px"], dtype=np.float32), colors=_q_colors(q), radii=2.0),
                rr.AnyValues(q=q),
            )
        else:
            rec.log("world/camera/candidates", rr.Clear(recursive=True))
        if obs.camera_pose is None:
            return
        frame = g.to_3d(intr, obs.camera_pose).frame()
        boxes = GripperGeometry.of(self.gripper).swept_boxes(g.width_m, 0.0)
        rec.log("world/grasp", _transform(rr, frame))
        rec.log(
            "world/grasp/gripper",
            rr.Boxes3D(
                centers=boxes.centers,
                half_sizes=boxes.halves,
                colors=[color] * len(boxes.centers),
                labels=["jaw", "jaw", "palm"],
            ),
        )

    def finish(self, trial) -> None:
        """Log how the trial ended (and the heap it left), close the stream, publish the file."""
        rr, rec = self.rr, self.rec
        self._step(trial.n_attempts)
        rec.log(
            "trial",
            rr.TextDocument(
                f"trial {trial.run_key}, heap seed {trial.seed}\n\nobjects: {', '.join(trial.objects)}\n\n"
                f"{trial.n_successes} of {trial.n_attempts} attempts succeeded; {trial.n_objects_remaining} of "
                f"{trial.n_objects_initial} objects left; stopped: {trial.stop_reason}"
            ),
            static=True,
        )
        if trial.stop_reason != "error":
            self._heap(self.backend)
        end = f"trial ended: {trial.stop_reason}" + (f" ({trial.error.splitlines()[0]})" if trial.error else "")
        rec.log("trial/end", rr.TextLog(end, level="ERROR" if trial.stop_reason == "error" else "INFO"))
        self.close()
        os.replace(self.part, self.path)

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
