"""``benchbin grasps build|show|score``: the grasp database and single-grasp debugging."""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1 (worker counts, sample counts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (a mesh scale)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _db_config(args):
    from ..grasping.database import DatabaseConfig

    cfg = DatabaseConfig()
    if getattr(args, "samples", None):
        cfg.quality.uncertainty.samples = args.samples
    return cfg


@dataclass
class Objects:
    """What an OBJECTS argument names: a whole object set or mesh folder (``whole``), one entry of a
    set (``SET/NAME``), or one mesh file (``objset`` None, ``asset`` given)."""

    text: str
    objset: object | None  # ObjectSet
    names: list[str]  # bare names in objset
    whole: bool
    asset: object | None = None  # ObjectAsset of a mesh file

    def assets(self) -> list[tuple[str, object]]:
        """(display name, asset) of every object named."""
        if self.objset is None:
            return [(self.asset.name, self.asset)]
        return [(self.objset.qualified(n), self.objset.asset(n)) for n in self.names]


def _file_suffixes() -> tuple[str, ...]:
    from ..objects.mesh import MESH_EXTENSIONS

    return (".urdf",) + MESH_EXTENSIONS


def _mesh_file(path: Path, scale) -> Objects:
    from ..objects.asset import asset_from_file
    from ..protocol.schema import ObjectsSpec

    spec = ObjectsSpec(path=str(path.parent.resolve()), scale=scale)
    return Objects(str(path), None, [path.stem], False, asset_from_file(path.stem, path, spec))


def resolve_objects(text: str, split: str, scale) -> Objects:
    """Resolve what ``grasps build`` and ``grasps show`` take: a registered object-set name
    (``primitives``), one entry of it (``primitives/box_40x40x40``), a folder of meshes, or one mesh
    file (``meshes/mug.obj``, or ``meshes/mug`` when exactly that file exists)."""
    import difflib

    from .. import registry
    from ..errors import UnknownPluginError
    from ..objects import open_object_set
    from ..protocol.schema import ObjectsSpec

    suffixes = _file_suffixes()
    p = Path(text)
    if p.is_dir():
        objs = open_object_set(ObjectsSpec(path=str(p.resolve()), scale=scale))
        return Objects(text, objs, objs.valid_names(), True)
    if p.is_file():
        if p.suffix.lower() not in suffixes:
            raise InputError(
                f"{text}: expected an object-set name, SET/NAME, a folder of meshes or a mesh file "
                f"({', '.join(suffixes)})"
            )
        return _mesh_file(p, scale)
    if p.suffix.lower() in suffixes + (".npz",):
        raise InputError(f"{text}: file not found")
    head, sep, rest = text.partition("/")
    if head not in registry.objectsets.names():
        if sep and p.parent.is_dir():  # FOLDER/NAME, as `grasps build FOLDER` prints it: the mesh file NAME.*
            found = sorted(
                (f for f in p.parent.iterdir() if f.is_file() and f.stem == p.name and f.suffix.lower() in suffixes),
                key=lambda f: suffixes.index(f.suffix.lower()),
            )  # a URDF wins, as in a folder set
            if not found:
                raise InputError(
                    f"{text}: no such file, and {p.parent} has no mesh file {p.name}.* ({', '.join(suffixes)})"
                )
            return _mesh_file(found[0], scale)
        try:
            registry.objectsets.entry(head)  # raises, suggesting close names
        except UnknownPluginError as exc:
            raise InputError(f"{text}: no such file or folder, and {exc}") from None
    if not rest:  # SET or SET/
        objs = open_object_set(ObjectsSpec(set=head, split=split, scale=scale))
        return Objects(text, objs, objs.valid_names(), True)
    known = open_object_set(ObjectsSpec(set=head, split="all", scale=scale)).all_names()
    if rest not in known:
        close = difflib.get_close_matches(rest, known, n=3)
        listing = ", ".join(known[:10]) + (", ..." if len(known) > 10 else "")
        hint = f"; did you mean {', '.join(close)}?" if close else f"; it has {len(known)} objects: {listing}"
        raise InputError(f"{text}: object set {head!r} has no object {rest!r}{hint}")
    objs = open_object_set(ObjectsSpec(set=head, names=[rest], scale=scale))
    return Objects(text, objs, objs.valid_names(), False)  # a bad mesh is an error here, not a skip


def _stats(db, name: str | None = None) -> dict:
    r = db.robust_epsilon
    q = np.percentile(r, [0, 25, 50, 75, 100]).tolist() if len(r) else []
    return {
        "object": name or db.name,
        "grasps": len(db),
        "build_s": round(db.build_s, 3),
        "robust_epsilon_quartiles": q,
        "fraction_above_delta": float((r > 0.002).mean()) if len(r) else 0.0,
        "epsilon_median": float(np.median(db.epsilon)) if len(r) else None,
    }


def _build_command(args) -> str:
    """The ``grasps build`` command that builds what ``args`` (of build or show) names."""
    cmd = f"benchbin grasps build {shlex.quote(args.objects)}"
    if args.split != "test":
        cmd += f" --split {args.split}"
    if args.scale is not None:
        cmd += f" --scale {args.scale}"
    if getattr(args, "samples", None):
        cmd += f" --samples {args.samples}"
    return cmd


def cmd_build(args) -> int:
    from ..grasping.database import build_set, load_or_build

    target = resolve_objects(args.objects, args.split, args.scale)
    cfg = _db_config(args)
    t0 = time.perf_counter()
    rows = []
    if target.objset is not None:
        built = build_set(target.objset, target.names, cfg, workers=args.workers)
        built = ((target.objset.qualified(n), db) for n, db in built)
    else:
        built = iter([(target.asset.name, load_or_build(target.asset, cfg))])
    for name, db in built:
        rows.append(_stats(db, name))
        if not args.json:
            print(
                f"{name:32s} {len(db):4d} grasps  {db.build_s:6.2f} s  "
                f"{100 * rows[-1]['fraction_above_delta']:5.1f}% above delta"
            )
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps({"objects": rows, "wall_s": wall}, indent=2))
    else:
        n = sum(r["grasps"] for r in rows)
        empty = [r["object"] for r in rows if r["grasps"] == 0]
        print(
            f"{len(rows)} object{'s' * (len(rows) != 1)}, {n} grasps in {wall:.1f} s "
            f"({args.workers} worker{'s' * (args.workers != 1)})"
        )
        if empty:
            print(f"no graspable grasp found on: {', '.join(empty)}")
    return 0


def _cached(asset, cfg):
    """The stored database entry of ``asset`` under ``cfg``, or None if it is not built (or unreadable,
    which ``grasps build`` rebuilds)."""
    from ..grasping.database import GraspDatabaseError, ObjectGrasps, entry_path

    path = entry_path(asset, cfg)
    if not path.exists():
        return None
    try:
        return ObjectGrasps.load(path)
    except GraspDatabaseError:
        return None


def _show_entry(db, name: str, as_json: bool) -> None:
    stats = _stats(db, name)
    if as_json:
        stats["grasps_detail"] = [
            {"center": c.tolist(), "axis": a.tolist(), "epsilon": float(e), "robust_epsilon": float(r)}
            for c, a, e, r in zip(db.centers, db.axes, db.epsilon, db.robust_epsilon)
        ]
        print(json.dumps(stats, indent=2))
    else:
        q = stats["robust_epsilon_quartiles"]
        print(f"{name}: {len(db)} grasps (opening {db.width_m} m, friction {db.friction})")
        if q:
            print(f"  robust epsilon min/25/50/75/max: {' / '.join(f'{x:.5f}' for x in q)}")
            print(f"  above delta 0.002: {100 * stats['fraction_above_delta']:.1f}%")


def cmd_show(args) -> int:
    from ..grasping.database import ObjectGrasps, load_or_build

    if Path(args.objects).suffix.lower() == ".npz":
        db = ObjectGrasps.load(Path(args.objects))
        _show_entry(db, db.name, args.json)
        return 0
    target = resolve_objects(args.objects, args.split, args.scale)
    cfg = _db_config(args)
    if not target.whole:  # one object: built on demand if missing (seconds), as a mesh file always was
        ((name, asset),) = target.assets()
        db = _cached(asset, cfg)
        if db is None:
            print(f"benchbin: {name}: not built yet; building it (one object)", file=sys.stderr)
            db = load_or_build(asset, cfg)
        _show_entry(db, name, args.json)
        return 0
    # a whole set: only what is built (building a set can take minutes; `grasps build` does that)
    rows, missing = [], []
    for name, asset in target.assets():
        db = _cached(asset, cfg)
        if db is None:
            missing.append(name)
        else:
            rows.append(_stats(db, name))
    if not rows:
        raise InputError(f"{args.objects}: not built yet: run {_build_command(args)}")
    if args.json:
        print(json.dumps({"objects": rows, "not_built": missing}, indent=2))
        return 0
    print(f"{'object':32s} {'grasps':>6s} {'above delta':>11s} {'build s':>8s}")
    for r in rows:
        print(f"{r['object']:32s} {r['grasps']:6d} {100 * r['fraction_above_delta']:10.1f}% {r['build_s']:8.2f}")
    print(f"{len(rows)} of {len(target.names)} objects built, {sum(r['grasps'] for r in rows)} grasps")
    if missing:
        listing = ", ".join(missing[:10]) + (", ..." if len(missing) > 10 else "")
        print(f"not built yet ({len(missing)}): {listing}; run {_build_command(args)}")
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
    q = grasp_quality(
        Raycaster(centred),
        (center - com)[None],
        axis[None],
        args.width,
        args.friction,
        quality,
        np.random.default_rng(args.seed),
    )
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
        out["contacts"] = [
            {"point": (con.points[0, j] + com).tolist(), "normal": (-con.normals[0, j]).tolist()} for j in range(2)
        ]
        if con.back_face[0]:
            out["reason"] = "a jaw starts inside the mesh (the grasp is wider than the gripper opens)"
    else:
        hit = np.isfinite(con.travel[0])
        out["reason"] = "the jaws miss the mesh" if not hit.any() else "only one jaw touches the mesh"
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"epsilon {out['epsilon']:.5f}, robust epsilon {out['robust_epsilon']:.5f} "
            f"({'above' if out['success'] else 'not above'} delta {out['threshold']})"
        )
        for c in out["contacts"]:
            print(f"  contact at {np.round(c['point'], 5).tolist()}, normal {np.round(c['normal'], 3).tolist()}")
        if "reason" in out:
            print(f"  {out['reason']}")
    return 0


def add_parser(sub, parser_class) -> None:
    g = sub.add_parser(
        "grasps",
        help="build, inspect and score grasp databases",
        description="The per-object grasp database (antipodal samples + robust epsilon) and single-grasp scoring.",
    )
    gs = g.add_subparsers(dest="grasps_cmd", required=True, parser_class=parser_class)
    objects_help = (
        "object-set name (random_urdfs, primitives, ...), one object of a set (primitives/box_40x40x40), "
        "a folder of meshes or a mesh file"
    )
    b = gs.add_parser(
        "build",
        help="build (or refresh) the database of an object set, mesh folder or mesh",
        description="Sample up to 100 antipodal grasps per object and compute their robust "
        "epsilon; cached by mesh content and config.",
    )
    s = gs.add_parser(
        "show",
        help="counts and epsilon distribution of database entries",
        description="Show what `grasps build` built: a set or folder (a table of its objects; "
        "nothing is built), one object of a set or a mesh file (built if missing), "
        "or a database file (.npz).",
    )
    b.add_argument("objects", help=objects_help)
    s.add_argument("objects", metavar="OBJECTS_OR_NPZ", help=objects_help + ", or a database file (.npz)")
    for p in (b, s):
        p.add_argument(
            "--split", default="test", choices=["train", "test", "all"], help="of an object set (default test)"
        )
        p.add_argument("--scale", type=positive_float, default=None, help="mesh scale (default: fit the gripper)")
        p.add_argument("--samples", type=positive_int, default=None, help="Monte-Carlo samples (default 25)")
        p.add_argument("--json", action="store_true")
    b.add_argument("--workers", type=positive_int, default=1, help="worker processes, at least 1 (default 1)")
    b.set_defaults(func=cmd_build)
    s.set_defaults(func=cmd_show)
    sc = gs.add_parser(
        "score",
        help="epsilon and robust epsilon of one grasp on a mesh",
        description="Score one parallel-jaw grasp: the jaws open to --width, centred on --center, "
        "close along --axis (mesh frame, metres; the mesh is used as given).",
    )
    sc.add_argument("mesh")
    sc.add_argument("--center", type=float, nargs=3, required=True, metavar=("X", "Y", "Z"))
    sc.add_argument("--axis", type=float, nargs=3, required=True, metavar=("AX", "AY", "AZ"))
    sc.add_argument("--width", type=float, default=0.05, help="jaw opening in metres (default 0.05)")
    sc.add_argument("--friction", type=float, default=0.5)
    sc.add_argument("--samples", type=positive_int, default=25)
    sc.add_argument("--seed", type=int, default=0)
    sc.add_argument("--json", action="store_true")
    sc.set_defaults(func=cmd_score)
