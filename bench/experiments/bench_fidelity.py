"""Fidelity of the dynamic gripper, and how well the quasi-static model predicts it.

    python -m bench.experiments.bench_fidelity shapes  [--objects 100]                  # collision shapes vs mesh
    python -m bench.experiments.bench_fidelity single  [--objects 100] [--per-object 8]  # lifts of single objects
    python -m bench.experiments.bench_fidelity lowmu                                     # a 50 g box, low friction
    python -m bench.experiments.bench_fidelity heaps   [--heaps 20] [--size 5]           # the supervisor on heaps
    python -m bench.experiments.bench_fidelity pairs   [--heaps 20] [--physics flat,default]  # same grasps per variant
    python -m bench.experiments.bench_fidelity cost    [--heaps 10]                      # attempt cost, heaps of 10
    python -m bench.experiments.bench_fidelity profile --physics default,tip10 [--heaps 6] [--bullet-profile]

(``profile``: where a dynamic attempt's time goes.) Every one takes ``--json [PATH]`` (bench/README.md).

``single``: each object (``random_urdfs`` test split, then the foreign meshes of
bench/experiments/foreign_meshes.py) is dropped alone on the table in a seeded random orientation; among the
supervisor's executable candidates for its resting pose (database + pose-sampled 4-DOF grasps) that
the model does not reject for a collision, ``--per-object`` are drawn uniformly and each is executed
by the dynamic gripper on a fresh copy of that heap. Every grasp is judged by each model variant, so
one set of physical outcomes scores every model; every physics variant (``--physics``) re-runs them.
Prints per variant: the lift rate of model-accepted grasps, the failure reasons, the lift rate by
robust epsilon (the curve) and by friction for accepted and rejected grasps. Figures depend only on
the seed (``--seed``); times are CPU seconds of this process.

Physics variants (``--physics``, PHYSICS below) are backend params and a gripper setting (where
the fingertips end): ``default`` is the current defaults (finger pad, tips 10 mm past the grasp
centre), ``tip5`` the defaults before December 2026 (tips 5 mm past it), ``flat`` the flat finger
face with 5 mm tips (the defaults before ``finger_pad_m``); the other variants the README measured
with 5 mm tips keep them (PHYSICS in fidelity_variants.py).

The parts: fidelity_variants.py (the physics and model variants, the protocol), fidelity_shapes.py,
fidelity_single.py, fidelity_heaps.py (lowmu, heaps, pairs), fidelity_cost.py (cost, profile).
"""

from __future__ import annotations

import argparse

from bench.experiments.fidelity_cost import bench_cost, bench_profile
from bench.experiments.fidelity_heaps import bench_heaps, bench_lowmu, bench_pairs
from bench.experiments.fidelity_shapes import bench_shapes
from bench.experiments.fidelity_single import bench_single
from bench.experiments.fidelity_variants import BACKEND, MODELS, PHYSICS
from bench.figures import Figures, add_json_argument


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["shapes", "single", "lowmu", "heaps", "pairs", "cost", "profile"])
    ap.add_argument("--objects", type=int, default=100, help="objects per set")
    ap.add_argument("--per-object", type=int, default=8)
    ap.add_argument("--physics", default="flat,tip5,default", help=f"comma-separated, of {list(PHYSICS)}")
    ap.add_argument("--models", default="paper,pad_tip", help=f"comma-separated, of {list(MODELS)} (heaps)")
    ap.add_argument("--heaps", type=int, default=20)
    ap.add_argument("--size", type=int, default=5)
    ap.add_argument("--attempts", type=int, default=5)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--backend",
        default="pybullet",
        help="pybullet or sapien (physics variants: only the params that backend has, e.g. default, step, exact)",
    )
    ap.add_argument(
        "--bullet-profile",
        action="store_true",
        help="profile: also Bullet's own timings (slow: about 40 MB of trace per attempt, read and deleted)",
    )
    ap.add_argument("--list-failures", action="store_true", help="single: list every model-accepted grasp that fails")
    ap.add_argument(
        "--vhacd",
        default=None,
        metavar="HULLS,RESOLUTION,VERTICES",
        help="V-HACD settings of the decompositions instead of benchbin.objects.decompose.VHACD_PARAMS "
        "(cached under their own key)",
    )
    add_json_argument(ap)
    args = ap.parse_args()
    if args.vhacd:
        from benchbin.objects import decompose

        hulls, res, verts = (int(x) for x in args.vhacd.split(","))
        decompose.VHACD_PARAMS = {"maxConvexHulls": hulls, "resolution": res, "maxNumVerticesPerCH": verts}
        print(f"V-HACD: {decompose.VHACD_PARAMS}")
    BACKEND["name"] = args.backend
    what = {
        "shapes": bench_shapes,
        "single": bench_single,
        "lowmu": bench_lowmu,
        "heaps": bench_heaps,
        "pairs": bench_pairs,
        "cost": bench_cost,
        "profile": bench_profile,
    }[args.what]
    with Figures(__spec__, args) as fig:
        what(args, fig)


if __name__ == "__main__":
    main()
