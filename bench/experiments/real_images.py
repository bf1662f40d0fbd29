"""Policies on real depth images: does the grasp land on an object with room for both jaws?

    python -m bench.experiments.real_images FOLDER [FOLDER ...] [--policy NAME ...] [--param K=V ...] [--no-segmask]
        [--json [PATH]]

Each FOLDER holds ``depth_<i>.npy`` (metres; H x W or H x W x 1; zeros/NaN are holes), optionally
``segmask_<i>.png``, and one intrinsics file (``*.intr`` from autolab_core / gqcnn, or a JSON with
fx, fy, cx, cy, width, height) in the folder or its parent, or given with ``--intrinsics``. gqcnn's
``data/examples`` (Primesense tabletop clutter and single objects, PhoXi bins) have this layout.

A grasp counts as good when
- its centre pixel lies on an object: inside the segmask (dilated 2 px) when there is one, else
  above the table plane fitted to the image by RANSAC (``benchbin.vision.table``; tilted views work);
- both jaws have room: each jaw's footprint (finger thickness along the axis x finger breadth across
  it, centred ``width/2 + thickness/2`` from the grasp centre, sized in pixels at the grasp depth)
  holds no surface nearer than the fingertips (grasp depth + ``finger_tip_beyond_m``) by more than
  5 mm in more than 2 % of its valid pixels (``benchbin.vision.jaw_room``, on the raw image: holes
  in the footprint are not counted either way). The GQ-CNN policies use the same test, on the
  hole-filled image, as their collision constraint (``jaw_room``), so for them the figure says how
  often they find a free grasp at all; ``--param jaw_room=false`` shows the network on its own.
Prints, per policy: images, on object %, jaws free %, good %, median and p95 plan time.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

from bench.figures import Figures, add_json_argument
from benchbin.policy import PolicyContext, make_policy
from benchbin.protocol.load import params_from_overrides
from benchbin.protocol.schema import GripperSpec
from benchbin.types import Observation
from benchbin.vision.depth import load_depth, load_intrinsics, load_segmask
from benchbin.vision.jaw_room import obstructed_fractions
from benchbin.vision.table import above_table_mask

TOLERANCE_M = 0.005
MAX_OBSTRUCTED = 0.02


def find_intrinsics(folder: Path, given: Path | None) -> Path:
    if given is not None:
        return given
    for d in (folder, folder.parent, folder.parent.parent):
        found = sorted(d.glob("*.intr")) + sorted(d.glob("intrinsics.json"))
        if found:
            return found[0]
    raise SystemExit(f"{folder}: no *.intr or intrinsics.json here or in the two folders above; pass --intrinsics")


def judge(grasp, depth, intr, object_mask, gripper: GripperSpec) -> dict:
    u, v = int(round(grasp.center_px[0])), int(round(grasp.center_px[1]))
    on_object = bool(0 <= v < depth.shape[0] and 0 <= u < depth.shape[1] and object_mask[v, u])
    frac = obstructed_fractions(
        depth,
        np.array([grasp.center_px]),
        np.array([grasp.angle_rad]),
        np.array([grasp.depth_m]),
        grasp.width_m,
        intr,
        gripper.finger_thickness_m,
        gripper.finger_breadth_m,
        gripper.finger_tip_beyond_m,
        -TOLERANCE_M,
    )[0]
    jaws_free = bool((frac <= MAX_OBSTRUCTED).all())
    return {
        "on_object": on_object,
        "jaws_free": jaws_free,
        "good": on_object and jaws_free,
        "obstructed": [float(f) for f in frac],
    }


def images(folder: Path):
    for path in sorted(folder.glob("depth_*.npy"), key=lambda p: int(p.stem.split("_")[1])):
        mask = path.with_name(path.name.replace("depth_", "segmask_").replace(".npy", ".png"))
        yield path, (mask if mask.exists() else None)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--policy", action="append", help="policy name (repeatable; default force-closure)")
    ap.add_argument("--intrinsics", type=Path)
    ap.add_argument(
        "--no-segmask", action="store_true", help="ignore segmasks (policies and judge use the table plane)"
    )
    ap.add_argument("--param", action="append", default=[], help="KEY=VALUE policy param for every policy (YAML value)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--finger-tip-m",
        type=float,
        default=None,
        help="the gripper's finger_tip_beyond_m for the policies and the judge (default: the "
        "protocol default; 0.005 gives the figures measured before the 10 mm default)",
    )
    add_json_argument(ap)
    args = ap.parse_args(argv)
    with Figures(__spec__, args, argv) as fig:
        measure(args, fig)
    return 0


def measure(args, fig) -> None:
    gripper = GripperSpec() if args.finger_tip_m is None else GripperSpec(finger_tip_beyond_m=args.finger_tip_m)
    context = dataclasses.replace(PolicyContext.default(), gripper=gripper)
    rows = []
    for name in args.policy or ["force-closure"]:
        policy = make_policy(name, params_from_overrides(args.param), context)
        for folder in args.folders:
            intr = load_intrinsics(find_intrinsics(folder, args.intrinsics))
            for i, (dpath, mpath) in enumerate(images(folder)):
                depth = load_depth(dpath, intr)
                seg = None if (args.no_segmask or mpath is None) else load_segmask(mpath, depth.shape)
                valid = np.where(np.isfinite(depth), depth, 0.0)
                if seg is not None:
                    obj = ndimage.binary_dilation(seg, iterations=2)
                else:
                    obj = above_table_mask(valid, intr, np.random.default_rng(args.seed))
                policy.reset(args.seed + i)
                t0 = time.perf_counter()
                plan = policy.plan(Observation(depth, intr, None, seg, info={"source": str(dpath)}))
                dt = time.perf_counter() - t0
                row = {"policy": name, "image": str(dpath), "plan_time_s": dt}
                if plan is None:
                    row.update(on_object=False, jaws_free=False, good=False, reason=policy.last_failure)
                else:
                    row.update(judge(plan.grasp, valid, intr, obj, gripper), grasp=plan.grasp.to_dict(), q=plan.q)
                rows.append(row)
                print(
                    f"{name:>16} {dpath.parent.name}/{dpath.name}: "
                    + (
                        "no grasp"
                        if plan is None
                        else f"on object {row['on_object']}, jaws free {row['jaws_free']} "
                        f"(obstructed {row['obstructed'][0]:.0%}/{row['obstructed'][1]:.0%}), q {plan.q:.2f}"
                    )
                    + f", {dt:.2f} s",
                    file=sys.stderr,
                )
    summary = []
    for name in dict.fromkeys(r["policy"] for r in rows):
        rs = [r for r in rows if r["policy"] == name]
        t = np.array([r["plan_time_s"] for r in rs])
        summary.append(
            {
                "policy": name,
                "images": len(rs),
                "on_object_pct": 100 * np.mean([r["on_object"] for r in rs]),
                "jaws_free_pct": 100 * np.mean([r["jaws_free"] for r in rs]),
                "good_pct": 100 * np.mean([r["good"] for r in rs]),
                "plan_median_s": float(np.median(t)),
                "plan_p95_s": float(np.percentile(t, 95)),
            }
        )
    fig.figures.update(summary=summary, rows=rows)
    print("| policy | images | on object % | jaws free % | good % | plan median s | plan p95 s |")
    print("|---|---|---|---|---|---|---|")
    for s in summary:
        print(
            f"| {s['policy']} | {s['images']} | {s['on_object_pct']:.0f} | {s['jaws_free_pct']:.0f} | "
            f"{s['good_pct']:.0f} | {s['plan_median_s']:.3f} | {s['plan_p95_s']:.3f} |"
        )


if __name__ == "__main__":
    raise SystemExit(main())
