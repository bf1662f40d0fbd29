"""The report tests' synthetic runs: benchbin/testing/synthetic_run.py (shared with
bench/perf/bench_report.py), under the name the tests import."""

from benchbin.testing.synthetic_run import make_run, protocol_dict

__all__ = ["make_run", "protocol_dict"]
