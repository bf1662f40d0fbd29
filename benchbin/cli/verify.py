"""``benchbin verify RUN_OR_REPORT_DIR``: re-run a seeded sample of a recorded run's trials and
compare every attempt with the record (the rule: ``benchbin/run/verify.py``).

Exit codes: 0 the re-run matches the record, 3 it does not (an exact policy's first mismatch, or a
learned policy's share of matching outcomes below ``--threshold``), 2 bad input (no run there, a
record this benchbin reads differently, a changed model card or heap manifest), 1 internal failure.
"""

from __future__ import annotations

import argparse
import json
import sys

from .exits import EXIT_OK

EXIT_MISMATCH = 3  # as benchbin audit's "not reproducible"


def threshold(text: str) -> float:
    """argparse type: a share between 0 and 1."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number between 0 and 1, got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number between 0 and 1, got {text!r}")
    return value


def cmd_verify(args) -> int:
    from ..run.verify import locate, verify_run, verify_text

    located = locate(args.path)
    if args.json:  # the text's first line says it; the JSON object holds it as "found"
        print(f"benchbin: verify: found {located.found}", file=sys.stderr)

    def on_trial(check):
        state = "as recorded" if check.mismatch is None else f"differs: {check.mismatch.text()}"
        print(f"benchbin: verify: {check.trial}: {check.attempts_now} attempt(s), {state}", file=sys.stderr)

    results = [verify_run(run, args.trials, args.seed, args.threshold, on_trial=on_trial) for run in located.runs]
    ok = all(r.ok for r in results)
    if args.json:
        payload = {"ok": ok, "input": str(args.path), "found": located.found, "runs": [r.to_dict() for r in results]}
        print(json.dumps(payload, indent=2))
    else:
        print(f"found {located.found}\n")
        print("\n\n".join(verify_text(r) for r in results))
    return EXIT_OK if ok else EXIT_MISMATCH


def add_parser(sub, parser_class) -> None:
    from .grasps import positive_int

    p = sub.add_parser(
        "verify",
        help="re-run a sample of a recorded run's trials and compare them with the record",
        description="Re-run a seeded sample of a run's trials (a run folder, or a report folder that "
        "names its run) from the record: its resolved protocol, trial seeds, heaps and model cards, in a "
        "temporary folder. Policies without a network, and learned ones on the same CPU kind in the same "
        "dtype, must match every attempt (grasp, success, reason), the attempt count and the heap; learned "
        "ones elsewhere must match at least --threshold of their attempts' outcomes. Exit 0: verified; 3: "
        "the re-run differs (the first mismatch is named); 2: bad input.",
    )
    p.add_argument("path", metavar="RUN_OR_REPORT_DIR", help="a run folder (run.json), or a report folder")
    p.add_argument(
        "--trials",
        type=positive_int,
        default=2,
        help="heaps (condition, trial) to re-run, each with every policy (default 2; all when the run has fewer)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    p.add_argument(
        "--threshold",
        type=threshold,
        default=0.8,
        help="share of matching attempt outcomes a learned policy needs off its CPU kind or dtype (default 0.8)",
    )
    p.add_argument("--json", action="store_true", help="print the result as a JSON object")
    p.set_defaults(func=cmd_verify)
