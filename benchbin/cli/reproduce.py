"""``benchbin reproduce [--scale smoke|reduced|paper] [--only STAGE ...] [--workers N] [--executor
local|ray] [--out DIR] [--dry-run] [--no-progress] [--publish DIR]``: the chain from nothing to the paper's Tables 1-3
(``benchbin.reproduce``), each stage cached in OUT and resumable; progress lines on stderr, what
each stage did on stdout at the end."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .exits import EXIT_OK

DEFAULT_OUT = "results/reproduce/{scale}"


def cmd_reproduce(args) -> int:
    from ..reproduce import Chain, reproduce, scale_named, shipped_stages
    from ..reproduce.estimate import duration

    scale = scale_named(args.scale)
    out = Path(args.out or DEFAULT_OUT.format(scale=scale.name))
    chain = Chain(
        out=out,
        scale=scale,
        stages=shipped_stages(),
        workers=args.workers if args.workers is not None else (os.cpu_count() or 1),
        executor=args.executor,
        progress=not args.no_progress,
        device=args.device,
    )

    def say(line: str) -> None:
        print(f"reproduce {line}", file=sys.stderr, flush=True)

    if args.publish is not None:
        from ..reproduce.publish import publish

        files = publish(chain, Path(args.publish), ["benchbin", *sys.argv[1:]])
        print(f"published {len(files)} files to {args.publish} (the chain's folder: {chain.out})")
        return EXIT_OK
    outcomes = reproduce(chain, only=args.only, dry_run=args.dry_run, say=say)
    width = max(len(o.stage) for o in outcomes)
    for o in outcomes:
        if o.status in ("ran", "resumed"):
            what = f"{o.status} in {duration(o.elapsed_s)}"
        elif o.status == "would run":
            what = "would run, " + ("no estimate" if o.estimate_s is None else f"~{duration(o.estimate_s)}")
        else:
            what = o.status
        print(f"{o.stage:<{width}}  {what}")
    if args.dry_run:
        known = [o.estimate_s for o in outcomes if o.status == "would run" and o.estimate_s is not None]
        missing = sum(1 for o in outcomes if o.status == "would run" and o.estimate_s is None)
        print(
            f"chain: ~{duration(sum(known))} for the stages with an estimate"
            + (f", {missing} without one" if missing else "")
        )
    else:
        print(f"chain folder: {chain.out}")
    return EXIT_OK


def add_parser(sub, parser_class) -> None:
    from ..reproduce.scales import SCALES
    from .grasps import positive_int

    p = sub.add_parser(
        "reproduce",
        help="run the chain from nothing to the paper's Tables 1-3 (datasets, GQ-CNNs, baselines, tables)",
        description="Build the Dex-Net 2.0 dataset, train GQ-CNN 2.0, build the Dex-Net 2.1 datasets at "
        "eps 0.1, 0.5 and 0.9, fine-tune the 2.1 GQ-CNNs and train the scratch one, fit the SVM and RF "
        "baselines, then run Tables 1, 2 and 3, each stage a shipped protocol with the scale's overrides. "
        "Every stage is cached in OUT by the hash of its resolved protocol and its inputs: a second run "
        "skips what is up to date, a killed stage resumes, a changed input runs its stage and everything "
        "after it again. Models go to OUT/models, never to the shipped models/.",
    )
    p.add_argument(
        "--scale",
        choices=list(SCALES),
        default="smoke",
        help="smoke (minutes), reduced (the shipped protocols' sizes) or paper (the paper's); default smoke",
    )
    p.add_argument(
        "--only",
        nargs="+",
        metavar="STAGE",
        help="run just these stages (what they consume must be built already)",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes, at least 1 (default: the machine's CPU count)",
    )
    p.add_argument("--executor", choices=["local", "ray"], default="local", help="local process pool, or Ray actors")
    p.add_argument(
        "--device",
        choices=["cpu", "cuda"],
        default="cpu",
        help="where the GQ-CNNs train and plan (cuda: a GPU torch sees; refused without one); default cpu",
    )
    p.add_argument("--out", help="the chain's folder (default results/reproduce/<scale>)")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="say what would run or be skipped, with estimates, and run nothing",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars inside the stages")
    p.add_argument(
        "--publish",
        metavar="DIR",
        help="run nothing: write the finished chain's tables, verdicts and compressed trial records to DIR "
        "(e.g. reports/paper), each file under 5 MiB",
    )
    p.set_defaults(func=cmd_reproduce)
