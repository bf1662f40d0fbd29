"""The argument parser of ``benchbin``: one subcommand per command, each with its function."""

from __future__ import annotations

import argparse
import os
import sys

from .commands import cmd_list, cmd_plan, cmd_power, cmd_run, cmd_validate, cmd_view
from .exits import EXIT_INPUT
from .report import cmd_report


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors are bad input: exit 2 (as it does)
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"benchbin: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="benchbin", description="Benchmark robot bin-picking grasp policies (Dex-Net 2.1 rebuilt).")
    ap.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    p = sub.add_parser(
        "list",
        help="list registered policies, backends, object sets or protocol kinds, the shipped protocols, "
        "or an object set's objects",
        description="List the plugins registered through entry points, the protocols benchbin "
        "ships (with the path to run each by), or the objects of an object set with their categories, "
        "material, body kind, mass, source and licence (benchbin list objects typical).",
    )
    p.add_argument("what", choices=["policies", "backends", "objectsets", "kinds", "protocols", "objects"])
    p.add_argument("objectset", nargs="?", help="with 'objects': the object set (or a folder) whose objects to list")
    p.add_argument("--split", choices=["train", "test", "all"], default="all", help="with 'objects': one split")
    p.add_argument(
        "--admission", action="store_true", help="with 'objects': the Typical set's admission rules, object by object"
    )
    p.set_defaults(func=cmd_list)

    def protocol_args(p):
        p.add_argument("protocol", help="protocol YAML file")
        p.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a protocol value, e.g. conditions.0.trials=2 (repeatable)",
        )

    p = sub.add_parser(
        "validate",
        help="check a protocol without running it",
        description="Load and validate a protocol: schema, plugins and their params, object sets.",
    )
    protocol_args(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser(
        "run",
        help="run a protocol and store every attempt",
        description="Run every (condition, trial, policy) of a protocol; results go to a run "
        "directory as they happen. --resume finishes a killed run.",
    )
    protocol_args(p)
    p.add_argument("--out", help="run directory (default results/<name>-<time>)")
    from .grasps import positive_int

    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help=f"worker processes, at least 1 (default: the CPU count, {os.cpu_count() or 1} here)",
    )
    p.add_argument(
        "--executor",
        choices=["local", "ray"],
        default="local",
        help="local process pool, or Ray actors (a cluster if RAY_ADDRESS is set)",
    )
    p.add_argument("--resume", action="store_true", help="finish the missing trials of --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary rows as JSON at the end")
    p.add_argument(
        "--record",
        action="store_true",
        help="write a rerun replay of every trial to RUN_DIR/replays (needs benchbin[record])",
    )
    from .heap import add_run_args as add_heap_run_args

    add_heap_run_args(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "view",
        help="open a trial's replay in the rerun viewer",
        description="Open the rerun replay of one trial of a run recorded with --record; without "
        "a display (or with --print) print its path. Without --trial, list the "
        "recorded trials.",
    )
    p.add_argument("run_dir")
    p.add_argument("--trial", metavar="KEY", help="trial key condition/trial/policy, e.g. heap5/0/random")
    p.add_argument("--print", action="store_true", help="print the path instead of opening the viewer")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser(
        "report",
        help="turn runs into the paper's tables, with intervals and paired tests",
        description="Success rate, AP, percent cleared and PPH per condition and policy with 95 % "
        "cluster-bootstrap intervals, paired comparisons against a reference policy (Holm-"
        "corrected), figures; writes report.md, report.html and figures/*.png (or prints "
        "JSON with --json). Several runs line up by condition and policy.",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--out", help="report directory (default reports/<run name>[+<run name>...])")
    p.add_argument(
        "--json",
        action="store_true",
        help='print {"rows": [...], "comparisons": [...], "runs": [...]} instead of writing files',
    )
    p.add_argument(
        "--reference",
        metavar="NAME",
        help="policy the others are compared with (default: the protocol's report.reference, else its first policy)",
    )
    p.add_argument("--csv", metavar="DIR", help="also write attempts.csv and trials.csv to DIR")
    p.add_argument("--parquet", metavar="DIR", help="also write attempts.parquet and trials.parquet to DIR")
    p.add_argument(
        "--bootstrap",
        type=positive_int,
        default=2000,
        help="bootstrap resamples per interval and permutations per test (default 2000)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the resampling (default 0)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser(
        "power",
        help="trials needed to detect a difference in success rate",
        description="Paired trials per condition for a two-sided test to detect --delta in success rate "
        "between each policy and the reference, from a pilot run's per-trial variance or, "
        "without one, from a stated assumption.",
    )
    protocol_args(p)
    p.add_argument("--delta", type=float, required=True, help="difference in success rate, e.g. 0.05")
    p.add_argument("--pilot", metavar="RUN_DIR", help="a pilot run of this protocol (fewer trials)")
    p.add_argument("--reference", metavar="NAME", help="reference policy (default as for report)")
    p.add_argument("--alpha", type=float, default=0.05, help="test level (default 0.05)")
    p.add_argument("--power", type=float, default=0.8, help="power (default 0.8)")
    p.add_argument(
        "--rate",
        type=float,
        default=0.5,
        help="without --pilot: the assumed success rate of both policies (default 0.5)",
    )
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.set_defaults(func=cmd_power)

    p = sub.add_parser(
        "plan",
        help="run a policy on depth images",
        description="Plan a grasp on each depth image (.npy, metres, HxW or HxWx1; 0 or NaN = no "
        "return) with intrinsics JSON {fx, fy, cx, cy, width, height}. The policy is loaded once; "
        "every image is planned after resetting the policy with the same --seed, so an image's grasp "
        "is the one it gets planned alone. One line per image on stdout; after more than one image a "
        "summary on stderr (policy load, first plan, median of the rest; JSON with --json). An image "
        "whose files are bad gets an error line and the batch goes on, exiting 2 at the end; a policy "
        "that raises stops the batch (exit 1).",
    )
    p.add_argument("--policy", required=True)
    p.add_argument(
        "--depth",
        required=True,
        nargs="+",
        metavar="DEPTH",
        help=".npy depth images in metres: files, folders (every *.npy in them) or quoted glob patterns "
        "('imgs/**/depth_*.npy'), each in natural order (depth_2 before depth_10)",
    )
    intr = p.add_mutually_exclusive_group(required=True)
    intr.add_argument("--intrinsics", help="JSON with fx, fy, cx, cy, width, height, for every image")
    intr.add_argument(
        "--intrinsics-beside", action="store_true", help="each image's own intrinsics: X.json beside X.npy"
    )
    mask = p.add_mutually_exclusive_group()
    mask.add_argument("--segmask", help="PNG mask of the heap/bin region (nonzero = use), for every image")
    mask.add_argument(
        "--segmask-beside",
        action="store_true",
        help="each image's own mask: X.mask.png beside X.npy, or segmask<rest>.png beside depth<rest>.npy "
        "(an image without one is an error)",
    )
    p.add_argument("--param", action="append", metavar="KEY=VALUE", help="policy parameter (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="the policy's seed, the same for every image (default 0)")
    p.add_argument("--json", action="store_true", help="print each image's grasp as one JSON line")
    p.set_defaults(func=cmd_plan)

    from .grasps import add_parser as add_grasps

    add_grasps(sub, _Parser)

    from .dataset import add_parser as add_dataset

    add_dataset(sub, _Parser)

    from .rig import add_parser as add_rig

    add_rig(sub, _Parser)

    from .heap import add_parser as add_heap

    add_heap(sub, _Parser)

    from .agreement import add_parser as add_agreement

    add_agreement(sub, _Parser)
    from .estimate import add_parser as add_estimate

    add_estimate(sub, _Parser)

    from .audit import add_parser as add_audit

    add_audit(sub, _Parser)
    from .reproduce import add_parser as add_reproduce

    add_reproduce(sub, _Parser)
    from .verify import add_parser as add_verify

    add_verify(sub, _Parser)
    from .quantize import add_parser as add_quantize

    add_quantize(sub, _Parser)
    return ap
