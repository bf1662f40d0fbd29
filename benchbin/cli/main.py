"""``benchbin``: the only place that prints and exits. Exit codes: 0 ok, 2 bad input, 1 internal."""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

from ..errors import BenchbinError, InputError

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors are bad input: exit 2 (as it does)
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"benchbin: error: {message}\n")


def _load(args):
    from ..protocol import load_protocol

    return load_protocol(args.protocol, args.set or [])


# -- commands --------------------------------------------------------------------------------------
def cmd_list(args) -> int:
    from .. import registry

    reg = {"policies": registry.policies, "backends": registry.backends, "objectsets": registry.objectsets}[args.what]
    for name, e in sorted(reg.entries().items()):
        dist = f"{e.distribution} {e.version}" if e.distribution else "registered at run time"
        print(f"{name:20s} {e.target:50s} [{dist}]")
    return EXIT_OK


def cmd_validate(args) -> int:
    from ..protocol.check import check_protocol

    protocol = _load(args)
    summary = check_protocol(protocol, args.protocol)
    print(f"{args.protocol}: ok")
    if protocol.dataset is not None:
        d = protocol.dataset
        jobs = f"{d.rollouts} rollouts at eps {d.eps}" if d.kind == "dexnet-2.1" else "one job per object"
        print(f"  name: {summary['name']}, makes a {d.kind} dataset ({jobs}; max datapoints "
              f"{d.max_datapoints or 'all'}), seed {protocol.seed}")
        print(f"  valid objects: {', '.join(str(v) for v in summary['objects'].values())}")
        return EXIT_OK
    if protocol.classification is not None:
        c = protocol.classification
        print(f"  name: {summary['name']}, scores {', '.join(e.label for e in c.classifiers)} on the dataset "
              f"{c.dataset.path} ({c.split}-wise {1 - c.val_fraction:.0%}/{c.val_fraction:.0%} split), seed {protocol.seed}")
        return EXIT_OK
    if protocol.train is not None:
        t = protocol.train
        print(f"  name: {summary['name']}, trains model {t.model_name!r} (into {t.out_dir}) on the dataset "
              f"{t.dataset.path}{' from ' + t.init if t.init else ' from scratch'}, seed {protocol.seed}")
        return EXIT_OK
    print(f"  name: {summary['name']}, backend: {summary['backend']}, seed {protocol.seed}")
    print(f"  policies: {', '.join(summary['policies'])}")
    print(f"  conditions: {', '.join(f'{n} x {t} trials' for n, t in summary['conditions'])}")
    print(f"  valid objects: {', '.join(str(v) for v in summary['objects'].values())}")
    print(f"  trials to run: {summary['trials']}")
    return EXIT_OK


def cmd_run(args) -> int:
    from ..backends import make_backend
    from ..protocol.check import check_protocol
    from ..run.runner import run_protocol

    protocol = _load(args)
    check_protocol(protocol, args.protocol)
    out = Path(args.out) if args.out else Path("results") / f"{protocol.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if args.resume and not args.out:
        raise InputError("--resume needs --out DIR (the run directory to finish)")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    t0 = time.perf_counter()
    if protocol.dataset is not None:
        return _run_dataset(args, protocol, out, workers, t0)
    if protocol.classification is not None:
        from ..learn.classification import run_classification

        run_classification(protocol, args.protocol, out, workers=workers, progress=not args.no_progress,
                           executor=args.executor)
        print(f"classification run written to {out} in {time.perf_counter() - t0:.1f} s")
        return _report(out, None, args.json)
    if protocol.train is not None:
        from ..learn.train_protocol import run_training

        card = run_training(protocol, args.protocol, out, workers=workers, resume=args.resume,
                            progress=not args.no_progress, executor=args.executor)
        summary = json.loads((out / "train.json").read_text())
        final = summary["curve"][-1]
        if args.json:
            print(json.dumps({"model_card": str(card), "run_dir": str(out), **final}))
        else:
            print(f"model written to {card} in {time.perf_counter() - t0:.1f} s (run {out}): validation accuracy "
                  f"{final['val_accuracy']:.4f}, AP {final['val_ap']}")
        return EXIT_OK
    backend = make_backend(protocol)
    info = backend.info().to_dict()
    backend.close()
    run_dir = run_protocol(protocol, args.protocol, out, workers=workers, resume=args.resume,
                           overrides=args.set or [], progress=not args.no_progress, backend_info=info,
                           executor=args.executor)
    print(f"run written to {run_dir} in {time.perf_counter() - t0:.1f} s")
    return _report(run_dir, None, args.json)


def _run_dataset(args, protocol, out: Path, workers: int, t0: float) -> int:
    from ..cli.dataset import dataset_info
    from ..dataset.generate import generate_dataset
    from ..dataset.reader import Dataset

    path = generate_dataset(protocol, args.protocol, out, workers=workers, resume=args.resume,
                            overrides=args.set or [], progress=not args.no_progress, executor=args.executor)
    info = dataset_info(Dataset.open(path))
    if args.json:
        print(json.dumps(info))
    else:
        rate = info["positive_rate"]
        print(f"dataset written to {path} in {time.perf_counter() - t0:.1f} s: {info['datapoints']} datapoints "
              f"({info['kind']}), positive rate {'n/a' if rate is None else f'{100 * rate:.1f} %'}, "
              f"{info['shards']} shards")
    return EXIT_OK


def _report(run_dir: Path, out_dir, as_json: bool) -> int:
    from ..report.metrics import summarise
    from ..report.tables import paper_table, report_markdown
    from ..results import load_run

    if (Path(run_dir) / "classification.json").exists():
        return _report_classification(Path(run_dir), out_dir, as_json)
    run = load_run(run_dir)
    rows = summarise(run)
    if as_json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    out = Path(out_dir) if out_dir else Path("reports") / Path(run_dir).resolve().name
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(report_markdown(run, rows))
    (out / "summary.json").write_text(json.dumps(rows, indent=2))
    print(paper_table(rows))
    print(f"\nreport written to {out / 'report.md'}")
    return EXIT_OK


def _report_classification(run_dir: Path, out_dir, as_json: bool) -> int:
    from ..learn.classification import classification_markdown, classification_table, read_classification

    res = read_classification(run_dir)
    if as_json:
        print(json.dumps(res["rows"], indent=2))
        return EXIT_OK
    out = Path(out_dir) if out_dir else Path("reports") / run_dir.resolve().name
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(classification_markdown(res["meta"], res["rows"]))
    print(classification_table(res["rows"]))
    print(f"\nreport written to {out / 'report.md'}")
    return EXIT_OK


def cmd_report(args) -> int:
    return _report(Path(args.run_dir), args.out, args.json)


def cmd_plan(args) -> int:
    import numpy as np

    from ..policy import make_policy
    from ..protocol.load import parse_override
    from ..types import Observation
    from ..vision.depth import load_depth, load_intrinsics, load_segmask

    intr = load_intrinsics(args.intrinsics)
    depth = load_depth(args.depth, intr)
    mask = load_segmask(args.segmask, depth.shape) if args.segmask else None
    params: dict = {}
    for text in args.param or []:
        parts, value = parse_override(text)
        node = params
        for p in parts[:-1]:
            node = node.setdefault(str(p), {})
        node[str(parts[-1])] = value
    policy = make_policy(args.policy, params)
    if policy.needs_state:
        raise InputError(f"policy {args.policy!r} needs full simulator state; it cannot plan on an image")
    policy.reset(args.seed)
    obs = Observation(depth, intr, None, mask, info={"source": str(args.depth)})
    t0 = time.perf_counter()
    try:
        plan = policy.plan(obs)
    except BenchbinError:
        raise
    except Exception as exc:
        raise BenchbinError(f"policy {args.policy!r} raised {type(exc).__name__}: {exc}") from exc
    dt = time.perf_counter() - t0
    holes = int((depth <= 0).sum())
    if plan is None:
        out = {"grasp": None, "reason": policy.last_failure or "policy returned no grasp", "plan_time_s": dt}
    else:
        out = {**plan.grasp.to_dict(), "q": float(plan.q), "plan_time_s": dt}
    out["holes_px"] = holes
    if args.json:
        print(json.dumps(out))
    elif plan is None:
        print(f"no grasp: {out['reason']} ({dt:.3f} s)")
    else:
        u, v = out["center_px"]
        print(f"grasp at pixel (u={u:.1f}, v={v:.1f}), angle {np.degrees(out['angle_rad']):.1f} deg, depth "
              f"{out['depth_m']:.4f} m, width {out['width_m']:.3f} m, q = {out['q']:.3f} ({dt:.3f} s)")
    return EXIT_OK


# -- parser ----------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="benchbin", description="Benchmark robot bin-picking grasp policies (Dex-Net 2.1 rebuilt).")
    ap.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    p = sub.add_parser("list", help="list registered policies, backends or object sets",
                       description="List the plugins registered through entry points.")
    p.add_argument("what", choices=["policies", "backends", "objectsets"])
    p.set_defaults(func=cmd_list)

    def protocol_args(p):
        p.add_argument("protocol", help="protocol YAML file")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a protocol value, e.g. conditions.0.trials=2 (repeatable)")

    p = sub.add_parser("validate", help="check a protocol without running it",
                       description="Load and validate a protocol: schema, plugins and their params, object sets.")
    protocol_args(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("run", help="run a protocol and store every attempt",
                       description="Run every (condition, trial, policy) of a protocol; results go to a run "
                                   "directory as they happen. --resume finishes a killed run.")
    protocol_args(p)
    p.add_argument("--out", help="run directory (default results/<name>-<time>)")
    from .grasps import positive_int

    p.add_argument("--workers", type=positive_int, default=None,
                   help=f"worker processes, at least 1 (default: the CPU count, {os.cpu_count() or 1} here)")
    p.add_argument("--executor", choices=["local", "ray"], default="local",
                   help="local process pool, or Ray actors (a cluster if RAY_ADDRESS is set)")
    p.add_argument("--resume", action="store_true", help="finish the missing trials of --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary rows as JSON at the end")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("report", help="turn a run into the paper's tables",
                       description="Compute success rate, AP, percent cleared and PPH per condition and policy; "
                                   "write report.md (or print JSON rows with --json).")
    p.add_argument("run_dir")
    p.add_argument("--out", help="report directory (default reports/<run name>)")
    p.add_argument("--json", action="store_true", help="print rows as JSON instead of writing files")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("plan", help="run a policy on one depth image",
                       description="Plan one grasp on a depth image (.npy, metres, HxW or HxWx1; 0 or NaN = "
                                   "no return) with intrinsics JSON {fx, fy, cx, cy, width, height}.")
    p.add_argument("--policy", required=True)
    p.add_argument("--depth", required=True, help=".npy depth image in metres")
    p.add_argument("--intrinsics", required=True, help="JSON with fx, fy, cx, cy, width, height")
    p.add_argument("--segmask", help="PNG mask of the heap/bin region (nonzero = use)")
    p.add_argument("--param", action="append", metavar="KEY=VALUE", help="policy parameter (repeatable)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print the grasp as JSON")
    p.set_defaults(func=cmd_plan)

    from .grasps import add_parser as add_grasps

    add_grasps(sub, _Parser)

    from .dataset import add_parser as add_dataset

    add_dataset(sub, _Parser)
    return ap


_AS_SCRIPT = False  # set by the console script; main() called from Python leaves stdout alone


def _mute_pybullet_exit_banner() -> None:
    """pybullet writes its build banner to stdout when the interpreter exits; stdout is ours (JSON)."""
    if _AS_SCRIPT and "pybullet" in sys.modules:
        sys.stdout.flush()
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    finally:
        _mute_pybullet_exit_banner()


def _main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="benchbin: %(levelname)s: %(message)s", stream=sys.stderr)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"benchbin: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("benchbin: interrupted; finished trials are saved (continue with --resume)", file=sys.stderr)
        return 130
    except BenchbinError as exc:
        print(f"benchbin: error: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    except Exception as exc:  # the last line of defence: no bare tracebacks
        print(f"benchbin: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if args.verbose:
            import traceback

            traceback.print_exc()
        else:
            print("benchbin: run with -v for the traceback", file=sys.stderr)
        return EXIT_INTERNAL


def console_main() -> None:
    """The ``benchbin`` console script."""
    global _AS_SCRIPT
    _AS_SCRIPT = True
    sys.exit(main())


if __name__ == "__main__":
    console_main()
