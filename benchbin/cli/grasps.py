"""``benchbin grasps build|show|score``: the grasp database and single-grasp debugging."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..errors import InputError


def _db_config(args):
    from ..grasping.database import DatabaseConfig

    cfg = DatabaseConfig()
    if getattr(args, "samples", None):
        cfg.quality.uncertainty.samples = args.samples
    return cfg


def _open_objects(spec_text: str, split: str, scale):
    from .. import registry
    from ..objects import open_object_set
    from ..protocol.schema import ObjectsSpec

    p = Path(spec_text)
    if p.is_dir():
        return open_object_set(ObjectsSpec(path=str(p.resolve()), scale=scale))
    if p.exists():
        raise InputError(f"{spec_text}: expected an object-set name or a folder of meshes")
    registry.objectsets.entry(spec_text)  # unknown name: did-you-mean error
    return open_object_set(ObjectsSpec(set=spec_text, split=split, scale=scale))


def _stats(db) -> dict:
    r = db.robust_epsilon
    q = np.percentile(r, [0, 25, 50, 75, 100]).tolist() if len(r) else []
    return {"object": db.name, "grasps": len(db), "build_s": round(db.build_s, 3),
            "robust_epsilon_quartiles": q, "fraction_above_delta": float((r > 0.002).mean()) if len(r) else 0.0,
            "epsilon_median": float(np.median(db.epsilon)) if len(r) else None}


def cmd_build(args) -> int:
    from ..grasping.database import build_set

    objs = _open_objects(args.objects, args.split, args.scale)
    names = objs.valid_names()
    cfg = _db_config(args)
    t0 = time.perf_counter()
    rows = []
    for _, db in build_set(objs, names, cfg, workers=args.workers):
        rows.append(_stats(db))
        if not args.json:
            print(f"{db.name:32s} {len(db):4d} grasps  {db.build_s:6.2f} s  "
                  f"{100 * rows[-1]['fraction_above_delta']:5.1f}% above delta")
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps({"objects": rows, "wall_s": wall}, indent=2))
    else:
        n = sum(r["grasps"] for r in rows)
        empty = [r["object"] for r in rows if r["grasps"] == 0]
        print(f"{len(rows)} objects, {n} grasps in {wall:.1f} s ({args.workers} workers)")
        if empty:
            print(f"no graspable grasp found on: {', '.join(empty)}")
    return 0


def cmd_show(args) -> int:
    from ..grasping.database import ObjectGrasps, load_or_build
    from ..objects.asset import asset_from_file
    from ..protocol.schema import ObjectsSpec

    path = Path(args.db_or_mesh)
    if path.suffix == ".npz":
        db = ObjectGrasps.load(path)
    else:
        spec = ObjectsSpec(path=str(path.parent), scale=args.scale)
        db = load_or_build(asset_from_file(path.stem, path, spec), _db_config(args))
    stats = _stats(db)
    if args.json:
        stats["grasps_detail"] = [
            {"center": c.tolist(), "axis": a.tolist(), "epsilon": float(e), "robust_epsilon": float(r)}
            for c, a, e, r in zip(db.centers, db.axes, db.epsilon, db.robust_epsilon)
        ]
        print(json.dumps(stats, indent=2))
    else:
        q = stats["robust_epsilon_quartiles"]
        print(f"{db.name}: {len(db)} grasps (opening {db.width_m} m, friction {db.friction})")
        if q:
            print(f"  robust epsilon min/25/50/75/max: {' / '.join(f'{x:.5f}' for x in q)}")
            print(f"  above delta 0.002: {100 * stats['fraction_above_delta']:.1f}%")
    return 0


def _vec(values, name):
    v = np.array(values, dtype=float)
    if not np.isfinite(v).all():
        raise InputError(f"--{name}: values must be finite numbers (got {values})")
    return v


def cmd_score(args) -> int:
    from ..grasping.database import DatabaseConfig
    from ..grasping.raycast import Raycaster
    from ..grasping.robust import grasp_quality
    from ..objects.mesh import check_geometry, read_mesh

    center, axis = _vec(args.center, "center"), _vec(args.axis, "axis")
    if np.linalg.norm(axis) < 1e-12:
        raise InputError("--axis: zero-length axis")
    axis = axis / np.linalg.norm(axis)
    cfg = DatabaseConfig()
    if not (math.isfinite(args.width) and 0 < args.width <= cfg.width_m):
        raise InputError(f"--width: {args.width} m is not in (0, {cfg.width_m}] (the gripper's opening)")
    if not (math.isfinite(args.friction) and 0 <= args.friction <= 1):
        raise InputError(f"--friction: {args.friction} is not in [0, 1]")
    mesh = check_geometry(read_mesh(args.mesh), str(args.mesh))  # used as given: no scaling
    try:
        com = mesh.center_mass if mesh.is_watertight and mesh.volume > 0 else mesh.convex_hull.center_mass
    except Exception:
        com = mesh.vertices.mean(axis=0)
    com = np.asarray(com, dtype=float)
    centred = mesh.copy()
    centred.apply_translation(-com)
    quality = cfg.quality
    quality.uncertainty.samples = args.samples
    q = grasp_quality(Raycaster(centred), (center - com)[None], axis[None], args.width, args.friction, quality,
                      np.random.default_rng(args.seed))
    con = q.contacts
    out = {
        "epsilon": float(q.epsilon[0]),
        "robust_epsilon": float(q.robust_epsilon[0]),
        "success": bool(q.robust_epsilon[0] > quality.metric.threshold),
        "threshold": quality.metric.threshold,
        "contacts": [],
        "watertight": bool(mesh.is_watertight),
        "friction": args.friction,
        "width_m": args.width,
        "samples": args.samples,
    }
    if con.found[0]:
        out["contacts"] = [{"point": (con.points[0, j] + com).tolist(), "normal": (-con.normals[0, j]).tolist()}
                           for j in range(2)]
        if con.back_face[0]:
            out["reason"] = "a jaw starts inside the mesh (the grasp is wider than the gripper opens)"
    else:
        hit = np.isfinite(con.travel[0])
        out["reason"] = "the jaws miss the mesh" if not hit.any() else "only one jaw touches the mesh"
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"epsilon {out['epsilon']:.5f}, robust epsilon {out['robust_epsilon']:.5f} "
              f"({'above' if out['success'] else 'not above'} delta {out['threshold']})")
        for c in out["contacts"]:
            print(f"  contact at {np.round(c['point'], 5).tolist()}, normal {np.round(c['normal'], 3).tolist()}")
        if "reason" in out:
            print(f"  {out['reason']}")
    return 0


def add_parser(sub, parser_class) -> None:
    g = sub.add_parser("grasps", help="build, inspect and score grasp databases",
                       description="The per-object grasp database (antipodal samples + robust epsilon) and "
                                   "single-grasp scoring.")
    gs = g.add_subparsers(dest="grasps_cmd", required=True, parser_class=parser_class)
    b = gs.add_parser("build", help="build (or refresh) the database of an object set or mesh folder",
                      description="Sample up to 100 antipodal grasps per object and compute their robust "
                                  "epsilon; cached by mesh content and config.")
    b.add_argument("objects", help="object-set name (random_urdfs, primitives, ...) or a folder of meshes")
    b.add_argument("--split", default="test", choices=["train", "test", "all"])
    b.add_argument("--scale", type=float, default=None, help="mesh scale (default: fit the gripper)")
    b.add_argument("--workers", type=int, default=1)
    b.add_argument("--samples", type=int, default=None, help="Monte-Carlo samples (default 25)")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_build)
    s = gs.add_parser("show", help="counts and epsilon distribution of a database entry",
                      description="Show a database file (.npz) or the entry of a mesh (built if missing).")
    s.add_argument("db_or_mesh")
    s.add_argument("--scale", type=float, default=None, help="for a mesh: its scale (default: fit the gripper)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_show)
    sc = gs.add_parser("score", help="epsilon and robust epsilon of one grasp on a mesh",
                       description="Score one parallel-jaw grasp: the jaws open to --width, centred on --center, "
                                   "close along --axis (mesh frame, metres; the mesh is used as given).")
    sc.add_argument("mesh")
    sc.add_argument("--center", type=float, nargs=3, required=True, metavar=("X", "Y", "Z"))
    sc.add_argument("--axis", type=float, nargs=3, required=True, metavar=("AX", "AY", "AZ"))
    sc.add_argument("--width", type=float, default=0.05, help="jaw opening in metres (default 0.05)")
    sc.add_argument("--friction", type=float, default=0.5)
    sc.add_argument("--samples", type=int, default=25)
    sc.add_argument("--seed", type=int, default=0)
    sc.add_argument("--json", action="store_true")
    sc.set_defaults(func=cmd_score)
