"""``bench_fidelity shapes``: the collision shapes against the mesh the grasp database uses, by rays
at surface points (pybullet's ray test vs Embree)."""

from __future__ import annotations

import numpy as np
import trimesh

from bench.experiments.fidelity_variants import object_sets, protocol
from benchbin.backends import make_backend
from benchbin.objects import open_object_set


def bench_shapes(args, fig) -> None:
    print(
        "collision shape vs the mesh the grasp database uses: rays at 400 surface points per object "
        "(within 45 deg of the normal), pybullet ray test vs Embree"
    )
    print(
        f"{'objects':<18} {'collision':<14} {'|offset| median':>15} {'p90':>6} {'normal angle median':>20} {'p90':>6}"
    )
    for label, spec in object_sets(args):
        for mode in ("decomposition", "convex_hull", "exact"):
            p = protocol(spec, {"collision": mode})
            objs = open_object_set(p.objects)
            be = make_backend(p)
            off, ang = [], []
            rng = np.random.default_rng(0)
            for name in objs.valid_names()[: args.objects]:
                a = objs.asset(name)
                be.world.reset(0.5)
                uid = be.world.add(a, [0, 0, 0.5], [0, 0, 0, 1])
                T = be.world.pose(uid)
                pts, _ = trimesh.sample.sample_surface(a.mesh, 400, seed=1)
                d = rng.normal(size=(400, 3))
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                o = pts - d * 2 * (a.bounding_radius + 0.02)
                t_mesh, tri = a.raycaster().first_hits(o, d)
                n_mesh = a.raycaster().face_normals[np.where(tri >= 0, tri, 0)]
                ow, dw = o @ T[:3, :3].T + T[:3, 3], d @ T[:3, :3].T
                L = 4 * (a.bounding_radius + 0.02)
                hits = be.world.client.rayTestBatch(ow.tolist(), (ow + dw * L).tolist())
                t_pb = np.array([h[2] * L if h[0] == uid else np.inf for h in hits])
                n_pb = np.array([h[4] for h in hits]) @ T[:3, :3]
                cos = np.abs(np.einsum("ij,ij->i", n_mesh, d))
                ok = np.isfinite(t_mesh) & np.isfinite(t_pb) & (cos > 0.7)
                off.append(np.median(np.abs(t_mesh - t_pb)[ok] * cos[ok]))
                ang.append(
                    np.median(np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n_mesh[ok], n_pb[ok]), -1, 1))))
                )
            be.close()
            off, ang = 1000 * np.asarray(off), np.asarray(ang)
            print(
                f"{label:<18} {mode:<14} {np.median(off):>12.2f} mm {np.percentile(off, 90):>6.2f} "
                f"{np.median(ang):>17.1f} deg {np.percentile(ang, 90):>6.1f}"
            )
            fig.append(
                "shapes",
                {
                    "objects": label,
                    "collision": mode,
                    "offset_mm_median": np.median(off),
                    "offset_mm_p90": np.percentile(off, 90),
                    "normal_deg_median": np.median(ang),
                    "normal_deg_p90": np.percentile(ang, 90),
                    "per_object_offset_mm": off,
                    "per_object_normal_deg": ang,
                },
            )
    print("(per object medians; the offset includes pybullet's 1 mm collision margin around mesh shapes)")
