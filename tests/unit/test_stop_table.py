"""The stop rule at its boundaries, one row per case, each row's reason taken from the rule as
docs/protocols.md ("When a trial ends"), docs/reference/protocol.md and ``benchbin/sim/stop.py``
state it, not from running it:

- the heap empty ends the trial as ``cleared``, whatever else holds (it is listed first: nothing is
  left to grasp, and % cleared counts it);
- ``stop.no_grasp: end``: a call that finds no grasp "ends the trial with stop reason no_grasp";
  unset or ``attempt``, it is recorded and is a failure toward ``consecutive_failures``, with no
  target (attempts without a target count as one object of their own);
- ``consecutive_failures`` K: the trial ends once K failures since the last success are counted
  (all of them, ``failures_on: any``; those of the most-failed target, ``same_object``); K - 1
  goes on; a success anywhere resets every count;
- ``max_attempts`` T, the time horizon: the trial ends once T attempts are made; T - 1 goes on. It
  is the fallback: the attempt that reaches both K failures and T attempts ends on the failures
  (the K consecutive failures come before the horizon in the rule's statement), so the record says
  why the policy stopped rather than that the clock ran out.

Each row is checked the way the trial runner asks before every attempt:
``check(objects left, attempts made, failures(attempts), last attempt's reason)``."""

import pytest

from benchbin.protocol.schema import StopSpec
from benchbin.sim.stop import StopRule
from benchbin.types import AttemptRecord


def _attempts(spec: str):
    """Attempts from space-separated tokens: ``ok:a`` a success on target a, ``x:a`` a failure on
    a, ``x`` a failure with no target (bare table), ``none`` a call that found no grasp."""
    out = []
    for k, tok in enumerate(spec.split()):
        ok = tok.startswith("ok")
        target = tok.split(":", 1)[1] if ":" in tok else None
        reason = "success" if ok else ("no_grasp" if tok == "none" else "missed")
        info = {} if target is None else {"target": target}
        out.append(
            AttemptRecord(
                "c/0/p", "u", "c", 0, "p", k, None, None, 0.0, ok, reason, int(ok), 3, 3 - int(ok), 0.0, None, info
            )
        )
    return out


ANY = dict(same_object=False)
SAME = dict(same_object=True)
END = dict(no_grasp_ends=True)

# (id, rule: K, T, flags; objects left; attempts; expected reason)
ROWS = [
    ("nothing yet", (3, 10, ANY), 3, "", None),
    ("empty heap before any attempt", (3, 10, ANY), 0, "", "cleared"),
    # consecutive failures, failures_on any
    ("any: K-1 failures go on", (3, 10, ANY), 3, "x:a x:b", None),
    ("any: exactly K failures stop", (3, 10, ANY), 3, "x:a x:b x:c", "consecutive_failures"),
    ("any: a success resets the count", (3, 10, ANY), 3, "x:a x:a ok:a x:a x:a", None),
    ("any: K after the success", (3, 10, ANY), 3, "x:a ok:a x:a x:a x:b", "consecutive_failures"),
    ("any: untargeted failures count", (3, 10, ANY), 3, "x x:a x", "consecutive_failures"),
    # consecutive failures, failures_on same_object
    ("same: K failures on different objects go on", (3, 10, SAME), 3, "x:a x:b x:c", None),
    ("same: K-1 on one object goes on", (3, 10, SAME), 3, "x:a x:b x:a x:b", None),
    ("same: exactly K on one object stops", (3, 10, SAME), 3, "x:a x:b x:a x:b x:a", "consecutive_failures"),
    ("same: a success on another object resets", (3, 10, SAME), 3, "x:a x:a ok:b x:a x:a", None),
    ("same: untargeted attempts are one object", (3, 10, SAME), 3, "x x:a x x", "consecutive_failures"),
    ("same: untargeted K-1 go on", (3, 10, SAME), 3, "x x:a x", None),
    # no grasp found
    ("no_grasp unset: a failure toward any's K", (3, 10, ANY), 3, "x:a x:a none", "consecutive_failures"),
    ("no_grasp unset: K-1 goes on", (3, 10, ANY), 3, "x:a none", None),
    ("no_grasp unset: untargeted for same_object", (3, 10, SAME), 3, "x:a x:a none", None),
    ("no_grasp unset: three untargeted", (3, 10, SAME), 3, "none x none", "consecutive_failures"),
    ("no_grasp end: ends on the first", (3, 10, {**ANY, **END}), 3, "x:a none", "no_grasp"),
    ("no_grasp end: a miss does not end it", (3, 10, {**ANY, **END}), 3, "ok:a x:a", None),
    ("no_grasp end: over the K-th failure", (3, 10, {**ANY, **END}), 3, "x:a x:a none", "no_grasp"),
    ("no_grasp end: over the horizon", (3, 3, {**ANY, **END}), 3, "ok:a x:a none", "no_grasp"),
    ("no_grasp end: K failures otherwise", (3, 10, {**SAME, **END}), 3, "x:a x:a x:a", "consecutive_failures"),
    # the horizon
    ("T-1 attempts go on", (3, 4, ANY), 3, "x:a ok:a x:a", None),
    ("exactly T attempts stop", (3, 4, ANY), 3, "x:a ok:a x:a ok:b", "max_attempts"),
    ("T attempts ending on a success", (3, 2, SAME), 2, "x:a ok:a", "max_attempts"),
    ("K failures on the T-th attempt: failures", (3, 3, ANY), 3, "x:a x:b x:c", "consecutive_failures"),
    ("same: K on one object on the T-th attempt", (3, 5, SAME), 3, "x:a x:b x:a x:b x:a", "consecutive_failures"),
    ("same: K spread over objects at T: horizon", (3, 3, SAME), 3, "x:a x:b x:c", "max_attempts"),
    ("K = 1: the first failure", (1, 50, SAME), 3, "x:a", "consecutive_failures"),
    ("T = 1: the first success", (5, 1, SAME), 2, "ok:a", "max_attempts"),
    # the heap cleared at the same time
    ("cleared on the K-th failure", (3, 10, ANY), 0, "x:a x:a x:a", "cleared"),
    ("cleared on the T-th attempt", (3, 3, ANY), 0, "ok:a ok:b ok:c", "cleared"),
    ("cleared with K and T both reached", (3, 3, SAME), 0, "x:a x:a x:a", "cleared"),
    ("cleared over no_grasp end", (3, 10, {**ANY, **END}), 0, "ok:a none", "cleared"),
    ("one object left after K-1", (3, 10, ANY), 1, "ok:a x:b x:b", None),
]


@pytest.mark.parametrize("rule,objects,spec,expected", [r[1:] for r in ROWS], ids=[r[0] for r in ROWS])
def test_stop_rule_table(rule, objects, spec, expected):
    k, t, flags = rule
    stop = StopRule(k, t, **flags)
    attempts = _attempts(spec)
    last = attempts[-1].reason if attempts else None
    assert stop.check(objects, len(attempts), stop.failures(attempts), last) == expected


@pytest.mark.parametrize(
    "failures,attempts,expected",
    [
        (4, 49, None),
        (5, 49, "consecutive_failures"),
        (4, 50, "max_attempts"),
        (5, 50, "consecutive_failures"),
        (6, 51, "consecutive_failures"),
        (0, 50, "max_attempts"),
        (0, 0, None),
    ],
)
def test_the_defaults_at_their_boundaries(failures, attempts, expected):
    """The protocol's defaults (K 5, T 50), the counts given directly."""
    stop = StopRule.from_spec(StopSpec())
    assert stop.check(3, attempts, failures) == expected
    assert stop.check(0, attempts, failures) == "cleared"


@pytest.mark.parametrize("no_grasp,ends", [(None, False), ("attempt", False), ("end", True)])
@pytest.mark.parametrize("failures_on,same", [("same_object", True), ("any", False)])
def test_the_rule_of_a_protocols_stop_section(no_grasp, ends, failures_on, same):
    spec = StopSpec(consecutive_failures=2, max_attempts=7, no_grasp=no_grasp, failures_on=failures_on)
    assert StopRule.from_spec(spec) == StopRule(2, 7, no_grasp_ends=ends, same_object=same)
    # unset or attempt: a no-grasp call ends nothing by itself
    assert StopRule.from_spec(spec).check(3, 1, 1, "no_grasp") == ("no_grasp" if ends else None)
