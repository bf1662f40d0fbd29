"""Attempt journals: what a rig trial writes as it goes, read back by a resumed trial."""

import json

import pytest

from benchbin.errors import ResultsError
from benchbin.results.journal import AttemptJournal, journal_path
from benchbin.run.jobs import TrialJob
from benchbin.sim.stop import StopRule
from benchbin.types import AttemptRecord, Grasp2D, GraspPlan, Outcome

JOB = TrialJob("heap5", 3, "fc/0.5", 99)


def _record(j, k, success, n_before, executed=True):
    info = {"rig": {"execute_id": f"e{k}", "driver_s": 0.1, "repeated": False}} if executed else {}
    return AttemptRecord(
        JOB.key,
        j.uid,
        JOB.condition,
        JOB.trial,
        JOB.policy,
        k,
        None,
        None,
        0.01,
        success,
        "success" if success else "missed",
        int(success),
        n_before,
        n_before - int(success),
        0.2,
        None,
        info,
    )


def _plan():
    return GraspPlan(Grasp2D((10.0, 20.0), 0.5, 0.7, 0.05), q=0.8, plan_time_s=0.03)


def test_journal_reads_back_what_a_trial_wrote(tmp_path):
    j = AttemptJournal.open(tmp_path, JOB, "uid0001")
    assert j.path == tmp_path / "journal" / "heap5~3~fc%2F0.5.jsonl" == journal_path(tmp_path, JOB.key)
    j.started(5)
    j.record(_record(j, 0, False, 5, executed=False))  # e.g. no grasp: nothing was sent
    j.intend(1, _plan(), 0.03, 5)
    j.sent("e1", {"id": "e1"})
    j.record(_record(j, 1, True, 5))
    j.intend(2, _plan(), 0.02, 4)
    j.sent("e2", {"id": "e2"})  # ... and the process died here
    j.close()
    back = AttemptJournal.open(tmp_path, JOB, "another-uid")
    assert back.resumed and back.uid == "uid0001" and back.n0 == 5
    assert [a.attempt for a in back.attempts] == [0, 1] and back.executed_ids() == ["e1"]
    assert back.pending["execute_id"] == "e2" and back.pending["objects_before"] == 4
    rule = StopRule(5, 50, same_object=True)
    assert rule.failures(back.attempts) == 0  # what the resumed trial counts toward its stop rule
    rec = back.complete_pending(Outcome(False, "slipped", info={"gap_m": 0.01}), 4, 0.5)
    assert (rec.attempt, rec.reason, rec.q, rec.plan["center_px"], rec.objects_before, rec.objects_after) == (
        2,
        "slipped",
        0.8,
        [10.0, 20.0],
        4,
        4,
    )
    assert back.pending is None and rule.failures(back.attempts) == 1
    back.close()
    again = AttemptJournal.open(tmp_path, JOB, "x")
    assert [a.reason for a in again.attempts] == ["missed", "success", "slipped"] and again.pending is None
    again.close()


def test_an_abandoned_intent_is_not_an_attempt(tmp_path):
    j = AttemptJournal.open(tmp_path, JOB, "uid0001")
    j.started(2)
    j.intend(0, _plan(), 0.03, 2)
    j.sent("e0", {})
    j.abandon("the rig never received it")
    j.close()
    back = AttemptJournal.open(tmp_path, JOB, "x")
    assert back.attempts == [] and back.pending is None
    back.close()


def test_torn_line_is_dropped_and_damage_is_an_error(tmp_path):
    j = AttemptJournal.open(tmp_path, JOB, "uid0001")
    j.started(3)
    j.close()
    with open(j.path, "ab") as f:
        f.write(b'{"kind": "intent", "atte')  # died mid-write
    back = AttemptJournal.open(tmp_path, JOB, "x")
    assert back.n0 == 3 and back.pending is None and j.path.read_bytes().endswith(b"\n")
    back.close()
    with open(j.path, "ab") as f:
        f.write(json.dumps({"kind": "done", "record": {"attempt": 5}}).encode() + b"\n")
    with pytest.raises(ResultsError, match=r"line 3 is not a journal record .*cannot be resumed safely"):
        AttemptJournal.open(tmp_path, JOB, "x")
    other = TrialJob("heap5", 4, "fc/0.5", 99)
    journal_path(tmp_path, other.key).write_text(j.path.read_text().splitlines()[0] + "\n")
    with pytest.raises(ResultsError, match="belongs to trial heap5/3/fc/0.5"):
        AttemptJournal.open(tmp_path, other, "x")


def test_attempts_must_come_in_order(tmp_path):
    j = AttemptJournal.open(tmp_path, JOB, "uid0001")
    j.started(3)
    with pytest.raises(ResultsError, match="attempt 1 recorded after 0 attempts"):
        j.record(_record(j, 1, True, 3))
    with pytest.raises(ResultsError, match="an execute without an intended attempt"):
        j.sent("e0", {})
    j.close()
