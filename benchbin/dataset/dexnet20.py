"""The Dex-Net 2.0 dataset: singulated objects in their stable poses, seen by sampled cameras.

One job per object. For each stable resting pose with probability >= ``min_pose_probability``
(the ``max_poses`` most probable; quasi-static poses over the convex hull's faces, trimesh's
``compute_stable_poses``) the object rests on the table at the origin. Its grasps are the database
grasps whose axis is within ``max_axis_tilt_deg`` of the table plane, plus ``pose_grasps``
antipodal grasps sampled with the axis exactly parallel to the table (Dex-Net 2.0 stores grasps per
stable pose with axes parallel to the table). Each grasp's robust epsilon is computed for that pose
with the approach straight down (friction = the database's, 0.5), and a grasp is kept when the
open gripper's straight-down approach does not collide with the object or the table. Then
``cameras_per_pose`` cameras are sampled from the protocol's camera distribution; each renders a
noisy depth image, and every kept grasp whose centre projects into the image becomes a datapoint:
the 32 x 32 crop (``benchbin.vision.crop.grasp_crops``, the function the policies use), the grasp
depth from the camera, the robust epsilon and the label robust epsilon > delta.

Seen from a tilted camera (polar angle up to 10 degrees) the 4-DOF action approaches along the
optical axis, so its jaw axis is the stored axis projected onto the image plane; as in Dex-Net 2.0
the label is the straight-down grasp's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..backends.base import ObjectState
from ..gripper_geometry import GripperGeometry
from ..grasping.collision import approach_collisions
from ..grasping.database import DatabaseConfig, load_or_build
from ..grasping.planar_sampler import sample_planar_grasps
from ..grasping.robust import grasp_quality
from ..run.jobs import derive_seed
from ..sim.camera import sample_camera
from ..sim.noise import apply_noise
from ..sim.render import render_depth, table_depth
from ..types import Grasp3D
from ..vision.crop import grasp_crops

TABLE_HALF_EXTENT_M = 0.5
_DOWN = np.array([0.0, 0.0, -1.0])
COLUMNS = ("object", "pose_id", "camera_id", "grasp_id", "image_id", "pose_probability")


@dataclass(frozen=True)
class ObjectJob:
    index: int
    name: str  # name inside the object set
    seed: int

    @property
    def key(self) -> str:
        return f"object/{self.name}"


def object_jobs(protocol, names: list[str]) -> list[ObjectJob]:
    return [ObjectJob(i, n, derive_seed(protocol.seed, "dexnet-2.0", n)) for i, n in enumerate(names)]


def stable_poses(asset, min_probability: float, max_poses: int) -> list[tuple[np.ndarray, float]]:
    """(world_T_body, probability) of the object resting on the table z = 0, most probable first."""
    com = asset.link_T_com[:3, 3] if asset.urdf_path is not None else np.zeros(3)
    hull = asset.mesh.convex_hull
    transforms, probs = hull.compute_stable_poses(center_mass=com, n_samples=1)
    order = np.argsort(-np.asarray(probs))
    out = [(np.asarray(transforms[i], dtype=float), float(probs[i])) for i in order if probs[i] >= min_probability]
    return out[:max_poses]


def _pose_grasps(asset, T: np.ndarray, db, db_cfg, spec, protocol, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame centres, axes and robust epsilon of the collision-free table-parallel grasps
    (collisions are checked first: robust epsilon is the costly part and only kept grasps need it)."""
    R, t = T[:3, :3], T[:3, 3]
    z_obj = R.T @ _DOWN
    w = protocol.gripper.max_width_m
    c_p, a_p = sample_planar_grasps(
        asset.mesh,
        asset.raycaster(),
        z_obj,
        w,
        protocol.grasp_sampler,
        protocol.quality.contacts,
        rng,
        max_grasps=spec.pose_grasps,
    )
    centers, axes = [c_p], [a_p]
    if len(db):
        tilt = np.abs((db.axes @ R.T) @ _DOWN)
        near = tilt <= np.sin(np.radians(spec.max_axis_tilt_deg))
        a_db = db.axes[near] - (db.axes[near] @ z_obj)[:, None] * z_obj  # onto the table plane
        centers.append(db.centers[near])
        axes.append(a_db / np.linalg.norm(a_db, axis=1, keepdims=True))
    c = np.concatenate(centers)
    a = np.concatenate(axes)
    cw, aw = c @ R.T + t, a @ R.T
    obj = [ObjectState(0, asset.name, T, asset)]
    geometry = GripperGeometry.of(protocol.gripper)
    keep = np.array(
        [
            not approach_collisions(Grasp3D(cw[i], aw[i], _DOWN, w).frame(), w, geometry, obj, 0.0)
            for i in range(len(c))
        ],
        dtype=bool,
    )
    if not keep.any():
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    c, a = c[keep], a[keep]
    q = grasp_quality(
        asset.raycaster(), c, a, w, db_cfg.friction, protocol.quality, rng, np.broadcast_to(z_obj, a.shape)
    )
    return cw[keep], aw[keep], q.robust_epsilon


def object_task(ctx, job: ObjectJob) -> tuple[str, dict, dict, str | None]:
    """All datapoints of one object: (job key, arrays, index columns, problem). ``problem`` says
    why an object gave no datapoint (no stable pose, no grasp), else None."""
    protocol = ctx.protocol
    spec = protocol.dataset
    objset = ctx.object_set(None)
    asset = objset.asset(job.name)
    rng = np.random.default_rng(job.seed)
    db_cfg = DatabaseConfig(
        sampler=protocol.grasp_sampler, quality=protocol.quality, width_m=protocol.gripper.max_width_m
    )
    db = load_or_build(asset, db_cfg)
    poses = stable_poses(asset, spec.min_pose_probability, spec.max_poses)
    delta = protocol.quality.metric.threshold
    crops, depth, eps, cols = (
        [],
        [],
        [],
        {k: [] for k in ("pose_id", "camera_id", "grasp_id", "image_id", "pose_probability")},
    )
    for pid, (T, prob) in enumerate(poses):
        cw, aw, reps = _pose_grasps(asset, T, db, db_cfg, spec, protocol, rng)
        verts = asset.mesh.vertices @ T[:3, :3].T + T[:3, 3]
        for cid in range(spec.cameras_per_pose):
            cam = sample_camera(protocol.camera, rng)
            intr = cam.intrinsics
            cam_T_w = np.linalg.inv(cam.pose)
            background = table_depth(intr, cam.pose, 0.0, TABLE_HALF_EXTENT_M)
            v_cam = verts @ cam_T_w[:3, :3].T + cam_T_w[:3, 3]
            clean, _ = render_depth([(v_cam, asset.mesh.faces)], intr, background)
            noisy = apply_noise(clean, protocol.noise, rng)
            if len(cw) == 0:
                continue
            zc = cam.pose[:3, 2]
            g2 = [
                Grasp3D(c, a - (a @ zc) * zc, zc, protocol.gripper.max_width_m).project(intr, cam.pose)
                for c, a in zip(cw, aw)
            ]
            uv = np.array([g.center_px for g in g2])
            inside = (uv[:, 0] >= 0) & (uv[:, 0] <= intr.width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= intr.height - 1)
            idx = np.flatnonzero(inside)
            if len(idx) == 0:
                continue
            crops.append(grasp_crops(noisy, uv[idx], np.array([g2[i].angle_rad for i in idx])))
            depth.append(np.array([g2[i].depth_m for i in idx], dtype=np.float32))
            eps.append(reps[idx].astype(np.float32))
            cols["pose_id"] += [pid] * len(idx)
            cols["camera_id"] += [cid] * len(idx)
            cols["grasp_id"] += idx.tolist()
            cols["image_id"] += [job.index * 1_000_000 + pid * 1000 + cid] * len(idx)
            cols["pose_probability"] += [prob] * len(idx)
    n = sum(len(d) for d in depth)
    e = np.concatenate(eps) if eps else np.zeros(0, np.float32)
    arrays = {
        "crops": np.concatenate(crops) if crops else np.zeros((0, 32, 32), np.float32),
        "depth_m": np.concatenate(depth) if depth else np.zeros(0, np.float32),
        "robust_epsilon": e,
        "label": (e > delta).astype(np.uint8),
    }
    columns = {"object": [objset.qualified(job.name)] * n, **cols}
    problem = None
    if not poses:
        problem = f"no stable pose with probability >= {spec.min_pose_probability} (dataset.min_pose_probability)"
    elif n == 0:
        problem = "no collision-free grasp parallel to the table in any stable pose"
    return job.key, arrays, columns, problem
