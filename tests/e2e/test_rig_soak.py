"""A short soak of the rig server (bench/experiments/soak_rig.py): one lease-holding run, three
intruding clients, server and client kills; no pick duplicated or lost and no unsafe pose reaching the arm."""

import pytest


def _soak_module():
    # the bench package, importable from the repository root (python -m pytest runs there)
    from bench.experiments import soak_rig

    return soak_rig


@pytest.mark.slow
def test_a_short_soak_loses_and_doubles_no_pick(tmp_path):
    soak = _soak_module()
    report = soak.soak(12.0, seed=3, folder=tmp_path / "soak", trials=3, kill_every_s=(3.0, 6.0))
    assert soak.clean(report), report
    assert report["picks"] == report["executes_recorded"] > 0
    assert report["server_kills"] >= 1 and report["owner_kills"] + report["owner_restarts"] >= 1
    refusals = report["refusals_by_reason"]
    assert refusals.get("409 cell_held", 0) + refusals.get("409 trial_ended", 0) > 0
    assert not {
        k
        for k in report["intruder_answered_200"]
        if k.split()[0] in ("execute", "execute_unsafe", "end", "buggy_owner_unsafe")
    }
