"""``benchbin heap show MANIFEST [--out layout.png] [--scale 1:N] [--dpi D]`` and the ``--heaps``
options of ``benchbin run``."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError


def add_run_args(p) -> None:
    """``benchbin run``'s options for running recorded heaps."""
    from ..backends.heap.place import DEFAULT_TOLERANCE_M

    p.add_argument(
        "--heaps",
        nargs="+",
        metavar="MANIFEST",
        help="run these recorded heaps (manifest files, folders of them, or glob patterns) instead of "
        "sampling; each becomes one trial of every policy",
    )
    p.add_argument(
        "--heaps-condition",
        metavar="NAME",
        help="with --heaps: run every manifest in this condition (trials numbered in sorted order) "
        "instead of its recorded one",
    )
    p.add_argument(
        "--heap-tolerance",
        type=float,
        default=DEFAULT_TOLERANCE_M,
        metavar="M",
        help=f"with --heaps: refuse a heap whose objects move more than M metres while the placed heap "
        f"comes to rest (default {DEFAULT_TOLERANCE_M})",
    )
    p.add_argument(
        "--heap-moved",
        choices=["refuse", "warn"],
        default="refuse",
        help="with --heaps: a heap that moves more than the tolerance ends its trial as an error "
        "(refuse, the default) or runs as the engine holds it, with a warning (warn)",
    )


def heap_selection(args, protocol):
    """The HeapSelection of ``benchbin run``'s arguments (None without --heaps)."""
    if args.heaps is None:
        if args.heaps_condition is not None:
            raise InputError("--heaps-condition needs --heaps")
        return None
    if protocol.dataset is not None or protocol.train is not None or protocol.classification is not None:
        raise InputError(f"{args.protocol}: --heaps runs trials; this protocol makes a dataset or trains a model")
    from ..run.heap_jobs import select_heaps

    return select_heaps(args.heaps, args.heaps_condition, args.heap_tolerance, args.heap_moved)


def warn_heaps(run_dir) -> None:
    """After a run (stderr): the trials whose placed heap moved past the tolerance, and those whose
    backend built another heap than the trial's manifest (a nondeterministic backend)."""
    import sys

    from ..run.heap_jobs import heap_warnings

    moved, mismatched = heap_warnings(run_dir)
    for msg in mismatched[:5]:
        print(f"benchbin: warning: {msg}", file=sys.stderr)
    if len(mismatched) > 5:
        print(
            f"benchbin: warning: ... {len(mismatched)} trials in all met another heap than their manifest",
            file=sys.stderr,
        )
    if moved:
        print(
            f"benchbin: warning: {len(moved)} trial(s) ran on a heap the engine moved past --heap-tolerance: "
            + "; ".join(moved[:5])
            + (" ..." if len(moved) > 5 else ""),
            file=sys.stderr,
        )


def _scale(text: str) -> float:
    try:
        a, b = text.split(":")
        num, den = float(a), float(b)
    except ValueError:
        raise InputError(f"--scale: expected 1:N, e.g. 1:1 or 1:2 (got {text!r})") from None
    if num <= 0 or den <= 0:
        raise InputError(f"--scale: both sides must be > 0 (got {text!r})")
    return num / den


def cmd_heap_show(args) -> int:
    from ..heaps.layout import heap_table, write_layout
    from ..heaps.manifest import read_manifest

    m = read_manifest(args.manifest)
    if args.out is None:
        print(heap_table(m))
        return 0
    if args.dpi <= 0:
        raise InputError(f"--dpi: must be > 0 (got {args.dpi})")
    info = write_layout(m, Path(args.out), _scale(args.scale), args.dpi)
    print(
        f"wrote {args.out}: {info['width_px']} x {info['height_px']} px at {args.dpi} dpi = "
        f"{info['width_cm']:.1f} x {info['height_cm']:.1f} cm on paper (scale {args.scale}); print at 100 %"
    )
    return 0


def add_parser(sub, parser_class) -> None:
    p = sub.add_parser(
        "heap",
        help="recorded heaps (RUN_DIR/heaps/<condition>/<trial>.json)",
        description="Work with heap manifests, the settled initial heap every trial writes.",
    )
    hs = p.add_subparsers(dest="heap_cmd", required=True, parser_class=parser_class)
    s = hs.add_parser(
        "show",
        help="a heap's objects as a table, or a 1:1 top view to rebuild it on a table",
        description="Without --out: a table of the objects (name, x, y, yaw, height). With --out: a "
        "PNG top view at the given scale (1:1 by default: printed at 100 %, 1 cm on paper "
        "is 1 cm on the table), with each object's outline, name and number, a 5 cm grid, "
        "a 10 cm scale bar, the camera's position and the bin walls if any.",
    )
    s.add_argument("manifest", help="a heap manifest (.json)")
    s.add_argument("--out", metavar="PNG", help="write the top view here")
    s.add_argument("--scale", default="1:1", help="paper:table, e.g. 1:1 (default) or 1:2")
    s.add_argument("--dpi", type=float, default=100.0, help="dots per inch of the PNG (default 100)")
    s.set_defaults(func=cmd_heap_show)
