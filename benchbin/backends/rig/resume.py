"""What the rig backend does with a trial that its journal says was begun: the resume checks (the
rig is on this trial, has executed what the journal holds, has not ended or stopped it), the open
intent settled by asking the rig for that execute id's answer, and a trial that the rig already
ended at the run's request ended at once.
"""

from __future__ import annotations

import numpy as np

from ...errors import BackendUnavailable
from ...results.journal import AttemptJournal
from ...types import Observation


class TrialResume:
    """The resume half of RigBackend (a mixin: it uses the backend's journal, client and state)."""

    def _resume(self, heap) -> Observation:
        j, key = self.journal, self._job.key
        if j.lease is None:
            raise BackendUnavailable(
                f"cannot resume trial {key}: its journal {j.path} holds no lease (it was written "
                "by a benchbin of wire protocol 1); move it away to start the trial over"
            )
        self._lease = j.lease
        st = self.status()
        t = st.get("trial")
        if t is None or t.get("uid") != j.uid:
            on = "no trial" if t is None else f"trial {t.get('key')} ({t.get('uid')})"
            raise BackendUnavailable(
                f"cannot resume trial {key}: the rig at {self.config.url} is on {on}, not this trial ({j.uid}); its "
                f"{len(j.attempts)} attempts so far are in {j.path} (to start the trial over, move that file away)"
            )
        if j.pending is not None:
            self._settle(j)
            st = self.status()
            t = st["trial"]
        mine = j.executed_ids()
        if list(t.get("executed", [])) != mine:
            raise BackendUnavailable(
                f"cannot resume trial {key}: the rig executed {t.get('executed')} but the run's "
                f"journal {j.path} holds {mine}"
            )
        if t.get("ended") and t["ended"].get("by") == "client" and (j.ending or not t.get("running")):
            # the trial's record was made and the rig told, but the run stopped before storing it: the
            # stop rule ends the resumed trial at once, with no call to the rig but the (repeated) end
            self._ended_on_rig = True
            self._n = int(t["n_objects"])
            self.stats = {"n_objects_confirmed": j.n0, "resumed_at_attempt": len(j.attempts), "ended_on_rig": True}
            cam = heap.camera
            return Observation(
                np.zeros((cam.intrinsics.height, cam.intrinsics.width), dtype=np.float32),
                cam.intrinsics,
                np.asarray(cam.pose, dtype=float),
                None,
                info={"ended_on_rig": True},
            )
        if t.get("ended"):
            e = t["ended"]
            raise BackendUnavailable(
                f"cannot resume trial {key}: the rig ended it ({e.get('by')}: {e.get('reason')}); its "
                f"{len(j.attempts)} attempts are in {j.path} (to start the trial over, move that file "
                "away)"
            )
        if st.get("stopped"):
            raise BackendUnavailable(
                f"cannot resume trial {key}: the rig at {self.config.url} is stopped (POST "
                "/v2/stop); restart `benchbin rig serve` once the cell is safe"
            )
        self._n = int(t["n_objects"])
        self._seq = -1 if t.get("last_seq") is None else int(t["last_seq"])
        self._attempt = len(j.attempts)
        self.stats = {"n_objects_confirmed": j.n0, "resumed_at_attempt": len(j.attempts)}
        return self.observe()

    def _settle(self, j: AttemptJournal) -> None:
        """The open intent of a resumed trial: did the rig get it, and what came of it?"""
        eid = j.pending["execute_id"]
        status, body = self._poll(eid, must_exist=False)
        if status == 404:
            j.abandon("the rig never received it")
            return
        outcome, n_after, dt = self._outcome(status, body)
        j.complete_pending(outcome, n_after, dt)
