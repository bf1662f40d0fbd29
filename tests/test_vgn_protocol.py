"""The VGN/GIGA clutter-removal protocol: the round rules (clear, no grasp found, 2 consecutive
failures), GSR and DR as GIGA computes them (mean and std over seeds), GIGA's table beside ours,
and the shipped protocols."""

from pathlib import Path

import numpy as np
import pytest

from benchbin.protocol.schema import Protocol, StopSpec
from benchbin.run.jobs import TrialJob
from benchbin.run.trial import TrialContext, run_trial
from benchbin.sim.stop import StopRule
from benchbin.types import CameraIntrinsics, Grasp2D, GraspPlan, Observation, Outcome

ROOT = Path(__file__).resolve().parent.parent


# -- the round rules -----------------------------------------------------------------------------

def test_stop_rule_no_grasp_end():
    rule = StopRule.from_spec(StopSpec(consecutive_failures=2, no_grasp="end"))
    assert rule.check(3, 1, 1, "no_grasp") == "no_grasp"
    assert rule.check(0, 1, 1, "no_grasp") == "cleared"  # a clear workspace wins
    assert rule.check(3, 1, 1, "missed") is None
    assert rule.check(3, 2, 2, "missed") == "consecutive_failures"
    today = StopRule.from_spec(StopSpec(consecutive_failures=2))  # unset: a failure like any other
    assert today.check(3, 1, 1, "no_grasp") is None
    assert today == StopRule.from_spec(StopSpec(consecutive_failures=2, no_grasp="attempt"))


def test_no_grasp_field_stays_out_of_the_dump_while_unset():
    assert "no_grasp" not in StopSpec().model_dump()
    assert StopSpec(no_grasp="end").model_dump()["no_grasp"] == "end"
    with pytest.raises(ValueError):
        StopSpec(no_grasp="stop")


class ScriptedBackend:
    """A heap of n objects; ``execute`` plays the scripted outcomes (True = one object removed)."""

    stats: dict = {}

    def __init__(self, outcomes):
        self.outcomes = list(outcomes)
        self.n = 0
        self.executed = 0

    def begin_trial(self, job, uid, run_dir):
        return None

    def _obs(self):
        return Observation(np.full((48, 64), 0.7), CameraIntrinsics(50.0, 50.0, 32.0, 24.0, 64, 48), np.eye(4))

    def reset(self, heap, assets):
        self.n = len(assets)
        return self._obs()

    def observe(self):
        return self._obs()

    def num_objects(self):
        return self.n

    def execute(self, grasp):
        ok = self.outcomes[self.executed]
        self.executed += 1
        self.n -= int(ok)
        return Outcome(ok, "success" if ok else "missed", n_lifted=int(ok))

    def close(self):
        pass


class ScriptedPolicy:
    """Plans a grasp, or None where the script says "none"."""

    needs_state = False

    def __init__(self, script):
        self.script = list(script)
        self.calls = 0
        self.last_failure = None

    def reset(self, seed):
        pass

    def plan(self, obs):
        step = self.script[self.calls] if self.calls < len(self.script) else "grasp"
        self.calls += 1
        if step == "none":
            self.last_failure = "nothing to grasp"
            return None
        return GraspPlan(Grasp2D((32.0, 24.0), 0.0, 0.7, 0.05), 0.5)


def _trial(outcomes, script, **stop):
    protocol = Protocol.model_validate({
        "benchbin": 1, "name": "rules", "objects": {"set": "primitives"},
        "conditions": [{"name": "c", "heap": {"count": 5}, "trials": 1}], "policies": ["random"],
        "stop": stop})
    ctx = TrialContext(protocol, ROOT)
    ctx._backend = ScriptedBackend(outcomes)
    ctx._policies["random"] = ScriptedPolicy(script)
    trial, attempts = run_trial(ctx, TrialJob("c", 0, "random", 11))
    return trial, attempts, ctx


def test_round_ends_after_two_consecutive_failures():
    # S F S F F: the two failures in a row end it, with 2 objects left (VGN's MAX_CONSECUTIVE_FAILURES)
    trial, attempts, _ = _trial([True, False, True, False, False, True], [], consecutive_failures=2, no_grasp="end")
    assert [a.success for a in attempts] == [True, False, True, False, False]
    assert trial.stop_reason == "consecutive_failures" and trial.n_objects_remaining == 3


def test_round_ends_when_no_grasp_is_found():
    trial, attempts, ctx = _trial([True, False, True], ["grasp", "grasp", "none"], consecutive_failures=2,
                                  no_grasp="end")
    assert [a.reason for a in attempts] == ["success", "missed", "no_grasp"]
    assert trial.stop_reason == "no_grasp" and trial.n_objects_remaining == 4
    assert ctx._backend.executed == 2  # the no-grasp call moved no robot


def test_round_ends_when_the_workspace_is_clear():
    trial, attempts, _ = _trial([True, True, False, True, True, True], [], consecutive_failures=2, no_grasp="end")
    assert trial.stop_reason == "cleared" and trial.n_objects_remaining == 0 and len(attempts) == 6


def test_unset_no_grasp_keeps_todays_rule():
    # unset: a no-grasp call is a failure toward consecutive_failures and the trial goes on
    trial, attempts, _ = _trial([True, True, True, True, True], ["none", "grasp", "grasp"], consecutive_failures=2)
    assert attempts[0].reason == "no_grasp" and trial.stop_reason == "cleared"
    trial, attempts, _ = _trial([True], ["none", "none"], consecutive_failures=2)
    assert trial.stop_reason == "consecutive_failures" and len(attempts) == 2
