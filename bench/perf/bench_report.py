"""Time of ``benchbin report`` on a synthetic run of about 10,000 attempts (target <= 20 s,
bootstraps included).

    .venv/bin/python bench/bench_report.py                        # 10k attempts, 3 policies x 2 conditions
    .venv/bin/python bench/bench_report.py --attempts 50000 --profile

The run is written through the real result store (benchbin/testing/synthetic_run.py: heaps of 5 and 10, one
heap difficulty shared by the policies, informative q, 2 % no-grasp calls) into a temporary folder;
the figure is the wall time of building the report (reading the folder, summary rows, cluster-
bootstrap intervals of every metric, paired bootstrap + permutation tests of every comparison,
five figures) and writing report.md, report.html and the PNGs, with 2,000 resamples (the CLI's
default). Also printed: the parts, and the time of ``report --json`` alone (no figures).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from bench.figures import Figures, add_json_argument
from benchbin.report.build import ReportOptions, build_report, write_report
from benchbin.testing.synthetic_run import make_run


def _count(path: Path) -> int:
    return sum(1 for _ in (path / "attempts.jsonl").open())


def synthetic(out: Path, attempts: int) -> Path:
    rates = {"a": 0.45, "b": 0.6, "c": 0.7}
    probe = make_run(out / "probe", rates, conditions=(("heap5", 5, 10), ("heap10", 10, 10)), gen_seed=1)
    per_round = _count(probe) / 10  # attempts per trial index over all policies and conditions
    trials = max(2, round(attempts / per_round))
    return make_run(out / "run", rates, conditions=(("heap5", 5, trials), ("heap10", 10, trials)), gen_seed=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--attempts", type=int, default=10_000)
    ap.add_argument("--bootstrap", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=2, help="timed repetitions (the best is the figure)")
    ap.add_argument("--profile", action="store_true", help="print the top of a cProfile (CPU time) of one report")
    ap.add_argument("--run", type=Path, help="keep the synthetic run in this folder (reused when it exists)")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        measure(args, fig)


def measure(args, fig) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        if args.run is not None and (args.run / "run" / "run.json").exists():
            run = args.run / "run"
        else:
            run = synthetic(args.run or tmp, args.attempts)
        n = _count(run)
        print(
            f"synthetic run: {n} attempt records in {sum(1 for _ in (run / 'trials.jsonl').open())} trials "
            f"(written in {time.perf_counter() - t0:.1f} s); load average {os.getloadavg()[0]:.2f}"
        )
        opts = ReportOptions(bootstrap=args.bootstrap, permutations=args.bootstrap)
        best = None
        for i in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            report = build_report([run], opts)
            t1 = time.perf_counter()
            write_report(report, tmp / f"rep{i}")
            t2, c2 = time.perf_counter(), time.process_time()
            print(
                f"  report {i + 1}: {t2 - t0:.2f} s wall, {c2 - c0:.2f} s CPU (build {t1 - t0:.2f} s incl. figures, "
                f"write {t2 - t1:.2f} s); {len(report.rows)} rows, {len(report.comparisons)} comparisons"
            )
            best = t2 - t0 if best is None else min(best, t2 - t0)
            fig.append("reports", {"wall_s": t2 - t0, "cpu_s": c2 - c0, "build_s": t1 - t0, "write_s": t2 - t1})
        t0, c0 = time.perf_counter(), time.process_time()
        build_report(
            [run], ReportOptions(bootstrap=args.bootstrap, permutations=args.bootstrap, figures=False)
        ).payload()
        stats_only, stats_cpu = time.perf_counter() - t0, time.process_time() - c0
        print(
            f"report of {n} attempts: {best:.2f} s (best of {args.repeat}; target <= 20 s); without figures "
            f"(report --json) {stats_only:.2f} s wall, {stats_cpu:.2f} s CPU; load average now {os.getloadavg()[0]:.2f}"
        )
        fig.figures.update(attempts=n, best_wall_s=best, json_only_wall_s=stats_only, json_only_cpu_s=stats_cpu)
        if args.profile:
            import cProfile
            import pstats

            prof = cProfile.Profile(time.process_time)
            prof.enable()
            write_report(build_report([run], opts), tmp / "prof")
            prof.disable()
            pstats.Stats(prof).sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
