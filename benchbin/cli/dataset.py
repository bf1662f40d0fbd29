"""``benchbin dataset info|show``: what a training dataset holds, and a contact sheet of its crops."""

from __future__ import annotations

import json
from pathlib import Path

from ..dataset.info import dataset_info


def cmd_info(args) -> int:
    from ..dataset.reader import Dataset

    info = dataset_info(Dataset.open(args.dir))
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    rate = "n/a" if info["positive_rate"] is None else f"{100 * info['positive_rate']:.1f}%"
    state = "complete" if info["complete"] else "unfinished (finish it with --resume)"
    print(f"{info['path']}: {info['kind']} dataset, format {info['format']}, {state}")
    print(
        f"  {info['datapoints']:,} datapoints, {info['positives']:,} positive ({rate}), {info['shards']} shards, "
        f"{info['jobs']:,} jobs"
    )
    print(f"  {info['objects']:,} objects, {info['images']:,} images; columns: {', '.join(info['columns'])}")
    print(f"  protocol hash {info['protocol_hash']}, seed {info['seed']}")
    for by, s in info["splits"].items():
        print(f"  {by}-wise split (80/20, seed 0): {s['train']:,} train / {s['val']:,} val")
    return 0


def cmd_show(args) -> int:
    from ..dataset.reader import Dataset
    from ..dataset.sheet import contact_sheet

    label = 1 if args.positives_only else 0 if args.negatives_only else None
    ds = Dataset.open(args.dir)
    k = contact_sheet(ds, Path(args.out), n=args.n, seed=args.seed, label=label)
    note = f" (only {k} match)" if k < args.n else ""
    print(f"{k} crops of {args.dir} written to {args.out}{note}")
    return 0


def add_parser(sub, parser_class) -> None:
    d = sub.add_parser(
        "dataset",
        help="inspect training datasets",
        description="Inspect a training dataset folder (Dex-Net 2.0 singulated grasps or Dex-Net "
        "2.1 heap rollouts): counts, splits, and a contact sheet of its crops.",
    )
    ds = d.add_subparsers(dest="dataset_cmd", required=True, parser_class=parser_class)
    i = ds.add_parser(
        "info",
        help="counts, positive rate, shards and split sizes",
        description="Counts, positive rate, shards, protocol hash and the image-wise and "
        "object-wise 80/20 split sizes (seed 0) of a dataset folder.",
    )
    i.add_argument("dir", help="dataset folder")
    i.add_argument("--json", action="store_true", help="print a JSON object")
    i.set_defaults(func=cmd_info)
    s = ds.add_parser(
        "show",
        help="a contact sheet (PNG) of random crops",
        description="Draw random crops, each titled with its label, robust epsilon and object, "
        "in grey scaled per crop: what the network sees.",
    )
    s.add_argument("dir", help="dataset folder")
    s.add_argument("--out", required=True, help="PNG file to write")
    s.add_argument("--n", type=int, default=64, help="number of crops (default 64)")
    s.add_argument("--seed", type=int, default=0)
    which = s.add_mutually_exclusive_group()
    which.add_argument("--positives-only", action="store_true", help="only label-1 crops")
    which.add_argument("--negatives-only", action="store_true", help="only label-0 crops")
    s.set_defaults(func=cmd_show)
