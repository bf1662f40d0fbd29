"""``benchbin report``, and the report ``benchbin run`` writes after a run: Markdown, HTML and the
results table of trial runs; Table 1 of classification runs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import InputError
from .exits import EXIT_OK


def report_runs(run_dir: Path, out_dir, as_json: bool, args=None) -> int:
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
    from ..results.classification import classification_table, read_classification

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
    return report_runs(None, args.out, args.json, args)
