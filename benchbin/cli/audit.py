"""``benchbin audit PROTOCOL``: run a sample of trials three times and compare every attempt.

Exit codes: 0 every attempt identical in the three runs, 3 some plugin's outputs differ under the
same seed (or nothing could be compared), 2 bad input, 1 internal failure.
"""

from __future__ import annotations

import json
import sys

EXIT_NOT_REPRODUCIBLE = 3


def cmd_audit(args) -> int:
    from ..protocol import load_protocol
    from ..kinds.check import check_protocol
    from ..run.audit import audit_protocol, audit_text

    protocol = load_protocol(args.protocol, args.set or [])
    check_protocol(protocol, args.protocol)

    def on_run(name, n_jobs, seconds):
        print(f"benchbin: audit: {name} run of {n_jobs} trials took {seconds:.1f} s", file=sys.stderr)

    result = audit_protocol(protocol, args.protocol, trials=args.trials, workers=args.workers, on_run=on_run)
    print(json.dumps(result.to_dict(), indent=2) if args.json else audit_text(result))
    return 0 if result.ok else EXIT_NOT_REPRODUCIBLE


def add_parser(sub, parser_class) -> None:
    from .grasps import positive_int

    p = sub.add_parser(
        "audit",
        help="check that a protocol's results are reproducible under its seed",
        description="Run a sample of the protocol's trials in this process, again in this process, "
        "and across worker processes; compare every attempt's observation, plan (grasp and "
        "q rounded to 1e-6) and outcome; name any plugin whose outputs differ under the "
        "same seed. Exit 0: reproducible; 3: not (or nothing to compare); 2: bad input.",
    )
    p.add_argument("protocol", help="protocol YAML file")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a protocol value, e.g. conditions.0.trials=2 (repeatable)",
    )
    p.add_argument(
        "--trials",
        type=positive_int,
        default=3,
        help="trials per condition, each run for every policy (default 3; fewer when a condition has fewer)",
    )
    p.add_argument(
        "--workers", type=positive_int, default=2, help="worker processes of the third run, at least 2 (default 2)"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_audit)
