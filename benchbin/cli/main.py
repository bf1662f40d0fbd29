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

    if args.what == "protocols":  # the shipped ones: package data, run them by path
        from ..shipped import protocols_dir

        for path in sorted(protocols_dir().glob("*.yaml")):
            print(f"{path.stem:32s} {path}")
        return EXIT_OK
    from ..errors import PluginLoadError

    reg = {"policies": registry.policies, "backends": registry.backends, "objectsets": registry.objectsets}[args.what]
    broken = 0
    for name, e in sorted(reg.entries().items()):
        dist = f"{e.distribution} {e.version}" if e.distribution else "registered at run time"
        try:
            reg.load(name)
            state = ""
        except PluginLoadError as exc:  # listed, and marked: `validate`/`run` would refuse it
            broken += 1
            cause = exc.__cause__
            state = f"  BROKEN: {type(cause).__name__}: {cause}" if cause is not None else f"  BROKEN: {exc}"
        print(f"{name:20s} {e.target:50s} [{dist}]{state}")
    if broken:
        print(f"benchbin list: {broken} of the {args.what} above fail to load", file=sys.stderr)
    return EXIT_OK


def cmd_validate(args) -> int:
    from ..protocol.check import check_protocol

    protocol = _load(args)
    summary = check_protocol(protocol, args.protocol)
    print(f"{args.protocol}: ok")
    if protocol.dataset is not None:
        d = protocol.dataset
        who = f"of {d.rollout_policy.key}" if d.rollout_policy is not None else f"at eps {d.eps}"
        jobs = f"{d.rollouts} rollouts {who}" if d.kind == "dexnet-2.1" else "one job per object"
        print(
            f"  name: {summary['name']}, makes a {d.kind} dataset ({jobs}; max datapoints "
            f"{d.max_datapoints or 'all'}), seed {protocol.seed}"
        )
        print(f"  valid objects: {', '.join(str(v) for v in summary['objects'].values())}")
        return EXIT_OK
    if protocol.classification is not None:
        c = protocol.classification
        print(
            f"  name: {summary['name']}, scores {', '.join(e.label for e in c.classifiers)} on the dataset "
            f"{c.dataset.path} ({c.split}-wise {1 - c.val_fraction:.0%}/{c.val_fraction:.0%} split), seed "
            f"{protocol.seed}"
        )
        return EXIT_OK
    if protocol.train is not None:
        t = protocol.train
        if t.kind is not None:
            print(
                f"  name: {summary['name']}, fits the {t.kind} baseline {t.model_name!r} (into {t.out_dir}) on the "
                f"fc4 features of {t.init} for the dataset {t.dataset.path}, seed {protocol.seed}"
            )
            return EXIT_OK
        print(
            f"  name: {summary['name']}, trains model {t.model_name!r} (into {t.out_dir}) on the dataset "
            f"{t.dataset.path}{' from ' + t.init if t.init else ' from scratch'}, seed {protocol.seed}"
        )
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
    from .heap import heap_selection

    heaps = heap_selection(args, protocol)  # --heaps: recorded heaps instead of sampled ones
    out = Path(args.out) if args.out else Path("results") / f"{protocol.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if args.resume and not args.out:
        raise InputError("--resume needs --out DIR (the run directory to finish)")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    t0 = time.perf_counter()
    if protocol.dataset is not None:
        return _run_dataset(args, protocol, out, workers, t0)
    if protocol.classification is not None:
        from ..learn.classification import run_classification

        run_classification(
            protocol, args.protocol, out, workers=workers, progress=not args.no_progress, executor=args.executor
        )
        print(f"classification run written to {out} in {time.perf_counter() - t0:.1f} s")
        return _report(out, None, args.json)
    if protocol.train is not None:
        from ..learn.train_protocol import run_training

        card = run_training(
            protocol,
            args.protocol,
            out,
            workers=workers,
            resume=args.resume,
            progress=not args.no_progress,
            executor=args.executor,
        )
        summary = json.loads((out / "train.json").read_text())
        best = summary.get("best_epoch")  # keep_best: the epoch whose weights the card holds
        final = (
            summary["validation"] if "validation" in summary else summary["curve"][(best or len(summary["curve"])) - 1]
        )
        if args.json:
            print(json.dumps({"model_card": str(card), "run_dir": str(out), **final}))
        else:
            which = f"epoch {best} of {len(summary['curve'])} (keep_best), " if best else ""
            print(
                f"model written to {card} in {time.perf_counter() - t0:.1f} s (run {out}): {which}validation "
                f"accuracy {final['val_accuracy']:.4f}, AP {final['val_ap']}"
            )
        return EXIT_OK
    backend = make_backend(protocol)
    info = backend.info().to_dict()
    backend.close()
    run_dir = run_protocol(
        protocol,
        args.protocol,
        out,
        workers=workers,
        resume=args.resume,
        overrides=args.set or [],
        progress=not args.no_progress,
        backend_info=info,
        executor=args.executor,
        record=args.record,
        heaps=heaps,
    )
    print(f"run written to {run_dir} in {time.perf_counter() - t0:.1f} s")
    from .heap import warn_heaps

    warn_heaps(run_dir)  # heaps a nondeterministic backend built twice differently; placed heaps that moved
    _warn_failing_policies(run_dir)
    _print_sequential(run_dir, as_json=args.json)
    return _report(run_dir, None, args.json)


def _warn_failing_policies(run_dir: Path) -> None:
    """A warning naming each policy whose every plan call raised (its row would read 0.0 silently)."""
    from ..results.store import load_run

    calls: dict[str, list] = {}
    for a in load_run(run_dir).attempts:
        calls.setdefault(a["policy"], []).append(a)
    for policy, rows in sorted(calls.items()):
        if rows and all(r.get("error") for r in rows):
            first = str(rows[0]["error"]).splitlines()[0][:300]
            print(
                f"benchbin: warning: policy {policy!r} raised on every one of its {len(rows)} plan calls, so its "
                f"results measure nothing; the first error: {first}",
                file=sys.stderr,
            )


def _print_sequential(run_dir: Path, as_json: bool) -> None:
    """A sequential run's outcome (stderr when stdout is JSON)."""
    from ..report.sequential_section import sequential_markdown
    from ..results.store import read_meta

    text = sequential_markdown(read_meta(run_dir))
    if text:
        print(text, file=sys.stderr if as_json else sys.stdout)


def cmd_view(args) -> int:
    from ..replay.files import find_replay, recorded_keys
    from ..replay.view import has_display, open_in_viewer

    if args.trial is None:
        from ..results.store import read_meta

        read_meta(args.run_dir)  # a clear error for a folder that is not a run
        keys = recorded_keys(args.run_dir)
        if not keys:
            raise InputError(f"{args.run_dir}: no replays recorded in this run (run it with --record)")
        print("\n".join(keys))
        return EXIT_OK
    path = find_replay(args.run_dir, args.trial)
    if args.print or not has_display():
        print(path)
        if not args.print:
            print(f"no display to open the viewer on; open the replay with: rerun {path}", file=sys.stderr)
        return EXIT_OK
    open_in_viewer(path)
    print(f"opened {path} in the rerun viewer")
    return EXIT_OK


def _run_dataset(args, protocol, out: Path, workers: int, t0: float) -> int:
    from ..cli.dataset import dataset_info
    from ..dataset.generate import generate_dataset
    from ..dataset.reader import Dataset

    path = generate_dataset(
        protocol,
        args.protocol,
        out,
        workers=workers,
        resume=args.resume,
        overrides=args.set or [],
        progress=not args.no_progress,
        executor=args.executor,
    )
    info = dataset_info(Dataset.open(path))
    if args.json:
        print(json.dumps(info))
    else:
        rate = info["positive_rate"]
        print(
            f"dataset written to {path} in {time.perf_counter() - t0:.1f} s: {info['datapoints']} datapoints "
            f"({info['kind']}), positive rate {'n/a' if rate is None else f'{100 * rate:.1f} %'}, "
            f"{info['shards']} shards"
        )
    return EXIT_OK


def _report(run_dir: Path, out_dir, as_json: bool, args=None) -> int:
    """Report one run (after ``run``) or the runs of ``benchbin report`` (``args``)."""
    from ..report.build import ReportOptions, build_report, write_report

    dirs = [Path(d) for d in (args.run_dirs if args is not None else [run_dir])]
    if (
        len(dirs) == 1
        and (dirs[0] / "classification.json").exists()
        and (args is None or not (args.csv or args.parquet))
    ):
        return _report_classification(dirs[0], out_dir, as_json)
    opts = (
        ReportOptions(figures=not as_json)
        if args is None
        else ReportOptions(
            reference=args.reference,
            bootstrap=args.bootstrap,
            permutations=args.bootstrap,
            seed=args.seed,
            figures=not as_json,
        )
    )
    report = build_report(dirs, opts)
    if args is not None and (args.csv or args.parquet):
        if not report.trial_runs:
            raise InputError(
                "--csv/--parquet: no trial run among the folders given (classification runs have no "
                "attempt or trial tables)"
            )
        from ..report.export import export_tables

        names = [r["name"] for r in report.runs]
        for fmt, where in (("csv", args.csv), ("parquet", args.parquet)):
            if where:
                for path in export_tables(report.trial_runs, names, Path(where), fmt):
                    print(f"wrote {path}", file=sys.stderr)
    if as_json:
        print(json.dumps(report.payload(), indent=2))
        return EXIT_OK
    name = "+".join(d.resolve().name for d in dirs)
    out = Path(out_dir) if out_dir else Path("reports") / name
    replaced = _existing_report(out)
    write_report(report, out)
    for run in report.runs:
        for problem in run["problems"]:
            print(f"benchbin: warning: {run['name']}: {problem}", file=sys.stderr)
    if report.rows:
        from ..report.tables import results_table, to_markdown

        print(to_markdown(results_table(report.rows)))
    if report.clutter_markdown:  # a clutter-removal protocol: GSR/DR as GIGA prints them
        print("\n" + report.clutter_markdown.rstrip())
    print(
        f"\nreport written to {out.resolve() / 'report.md'} and {out.resolve() / 'report.html'}"
        + (f" (replacing the report that was there: {replaced})" if replaced else "")
    )
    return EXIT_OK


def _existing_report(out: Path) -> str:
    """What of an earlier report ``out`` holds (written over by the new one), in words; '' for none."""
    if not out.is_dir():
        return ""
    files = sorted(p.name for p in out.iterdir() if p.is_file())
    if not files:
        return ""
    shown = ", ".join(files[:4]) + (f" and {len(files) - 4} more" if len(files) > 4 else "")
    return f"{len(files)} file{'s' if len(files) != 1 else ''} ({shown})"


def _report_classification(run_dir: Path, out_dir, as_json: bool) -> int:
    from ..learn.classification import classification_table, read_classification

    res = read_classification(run_dir)
    if as_json:
        print(json.dumps(res["rows"], indent=2))
        return EXIT_OK
    from ..report.build import build_report, write_report

    out = Path(out_dir) if out_dir else Path("reports") / run_dir.resolve().name
    write_report(build_report([run_dir]), out)  # Table 1 with the paper's numbers: report.md, report.html
    print(classification_table(res["rows"]))
    print(f"\nreport written to {out / 'report.md'}")
    return EXIT_OK


def cmd_report(args) -> int:
    return _report(None, args.out, args.json, args)


def cmd_power(args) -> int:
    from ..report.power_plan import power_plan, power_text

    protocol = _load(args)
    if not protocol.conditions or not protocol.policies:
        raise InputError(f"{args.protocol}: power needs a trial protocol (conditions and policies)")
    pilot = None
    if args.pilot:
        from ..results.frames import load_run

        pilot = load_run(args.pilot)
    plan = power_plan(protocol, args.delta, pilot, args.reference, args.alpha, args.power, args.rate)
    print(json.dumps(plan, indent=2) if args.json else power_text(plan))
    return EXIT_OK


def cmd_plan(args) -> int:
    import numpy as np

    from ..policy import make_policy
    from ..protocol.load import params_from_overrides
    from ..types import Observation
    from ..vision.depth import load_depth, load_intrinsics, load_segmask

    intr = load_intrinsics(args.intrinsics)
    depth = load_depth(args.depth, intr)
    mask = load_segmask(args.segmask, depth.shape) if args.segmask else None
    policy = make_policy(args.policy, params_from_overrides(args.param))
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
        out = {**plan.to_dict(), "plan_time_s": dt}  # + "world" for a 6-DOF grasp
    out["holes_px"] = holes
    if args.json:
        print(json.dumps(out))
    elif plan is None:
        print(f"no grasp: {out['reason']} ({dt:.3f} s)")
    else:
        u, v = out["center_px"]
        print(
            f"grasp at pixel (u={u:.1f}, v={v:.1f}), angle {np.degrees(out['angle_rad']):.1f} deg, depth "
            f"{out['depth_m']:.4f} m, width {out['width_m']:.3f} m, q = {out['q']:.3f} ({dt:.3f} s)"
        )
    return EXIT_OK


# -- parser ----------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="benchbin", description="Benchmark robot bin-picking grasp policies (Dex-Net 2.1 rebuilt).")
    ap.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    p = sub.add_parser(
        "list",
        help="list registered policies, backends or object sets, or the shipped protocols",
        description="List the plugins registered through entry points, or the protocols benchbin "
        "ships (with the path to run each by).",
    )
    p.add_argument("what", choices=["policies", "backends", "objectsets", "protocols"])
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
        help="run a policy on one depth image",
        description="Plan one grasp on a depth image (.npy, metres, HxW or HxWx1; 0 or NaN = "
        "no return) with intrinsics JSON {fx, fy, cx, cy, width, height}.",
    )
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

    from .rig import add_parser as add_rig

    add_rig(sub, _Parser)

    from .heap import add_parser as add_heap

    add_heap(sub, _Parser)

    from .agreement import add_parser as add_agreement

    add_agreement(sub, _Parser)

    from .audit import add_parser as add_audit

    add_audit(sub, _Parser)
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
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="benchbin: %(levelname)s: %(message)s",
        stream=sys.stderr,
    )
    try:
        return args.func(args)
    except InputError as exc:
        print(f"benchbin: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("benchbin: interrupted; finished trials are saved (continue with --resume)", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (`benchbin ... | head`): stop quietly, as Unix tools do
        if _AS_SCRIPT:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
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
