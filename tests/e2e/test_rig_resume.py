"""Resuming a rig trial around a lost answer: a reset whose answer was lost is retried under its
journaled id, a trial the rig ended before its record was stored resumes to its end. Each test here
failed on the server of wire protocol 1."""

import numpy as np
import pytest

from rig_fakes import TOKEN, console_arm, journal, serve


def _rig_backend(server, monkeypatch, tiny_protocol, run_dir, uid="trialR"):
    from benchbin.backends.rig import RigBackend, RigConfig
    from benchbin.protocol import load_protocol
    from benchbin.run.jobs import TrialJob

    monkeypatch.setenv("BENCHBIN_RIG_TOKEN", TOKEN)
    rig = RigBackend(load_protocol(tiny_protocol), RigConfig(url=server.url, retries=0))
    rig.begin_trial(TrialJob("heap3", 0, "random", 7), uid, run_dir)
    return rig


def _heap(arm):
    return type(
        "Heap",
        (),
        {
            "seed": 7,
            "objects": ["a", "b", "c"],
            "drop_xy": [],
            "drop_quat": [],
            "friction": 0.5,
            "camera": type("Cam", (), {"pose": np.eye(4), "intrinsics": arm.intr})(),
        },
    )()


def test_a_reset_whose_answer_was_lost_is_retried_with_its_journaled_id(tmp_path, monkeypatch, tiny_protocol):
    from benchbin.errors import BackendUnavailable

    arm = console_arm(heaps=1)  # the operator builds one heap: a second ask would find no answer
    server = serve(arm, tmp_path / "state")
    try:
        rig = _rig_backend(server, monkeypatch, tiny_protocol, tmp_path / "run")
        real = rig.client.call

        def lost(method, path, *a, **kw):
            ans = real(method, path, *a, **kw)
            if path.endswith("/reset"):  # the rig built the heap; its answer never arrived
                raise BackendUnavailable("connection reset before the answer")
            return ans

        monkeypatch.setattr(rig.client, "call", lost)
        with pytest.raises(BackendUnavailable):
            rig.reset(_heap(arm), [])
        rig.close()
        monkeypatch.undo()
        again = _rig_backend(server, monkeypatch, tiny_protocol, tmp_path / "run")
        obs = again.reset(_heap(arm), [])  # the same request id: the stored answer, the same lease
        assert obs.depth.shape == (480, 640) and again.num_objects() == 3
        assert again.observe().depth.shape == (480, 640)  # the lease it got back is the trial's
        assert [r["op"] for r in journal(server)].count("reset") == 1
    finally:
        server.close()


def test_a_trial_ended_on_the_rig_before_its_record_was_stored_resumes_to_its_end(tmp_path, monkeypatch, tiny_protocol):
    from benchbin.errors import BackendUnavailable

    arm = console_arm()
    server = serve(arm, tmp_path / "state")
    try:
        rig = _rig_backend(server, monkeypatch, tiny_protocol, tmp_path / "run")
        rig.reset(_heap(arm), [])
        rig.end_trial()  # ... and the run died before the trial's record reached trials.jsonl
        rig.close()
        again = _rig_backend(server, monkeypatch, tiny_protocol, tmp_path / "run")
        obs = again.reset(_heap(arm), [])
        assert obs.info == {"ended_on_rig": True} and again.num_objects() == 3
        with pytest.raises(BackendUnavailable, match="the rig ended it at this run's request"):
            again.observe()
        again.end_trial()  # repeated: the same answer
        assert [r["by"] for r in journal(server) if r["op"] == "end_trial"] == ["client"]
    finally:
        server.close()
