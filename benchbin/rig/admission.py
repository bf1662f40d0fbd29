"""Who may use the cell: the refusals (409) of a call whose trial, lease or reset does not fit
the trial on the cell. Each function runs under the service's lock and reads its state only.
"""

from __future__ import annotations

from .cell_trial import CellTrial
from .lease import lease_matches
from ..cell.messages import PREFIX, ExecuteRequest, Refused, ResetRequest


def owned_trial(t: CellTrial | None, trial_uid: str, lease: str | None) -> CellTrial:
    """The current trial, when it is ``trial_uid``, not ended, and ``lease`` is its lease."""
    if t is None:
        raise Refused(409, "no_trial", f"this rig has no trial under way: POST {PREFIX}/reset first")
    if t.start.uid != trial_uid:
        raise Refused(
            409,
            "wrong_trial",
            f"this rig is on trial {t.start.key} ({t.start.uid}), not "
            f"{trial_uid}: one trial at a time (run rig protocols with --workers 1)",
        )
    if t.ended is not None:
        raise Refused(409, "trial_ended", t.ended_text())
    if not lease_matches(lease, t.lease):
        raise Refused(
            409,
            "cell_held",
            ("no Benchbin-Lease header: " if lease is None else "wrong lease: ") + t.held_text(),
        )
    return t


def admit_reset(
    t: CellTrial | None,
    req: ResetRequest,
    lease: str | None,
    resetting: str | None,
    running: dict[str, ExecuteRequest],
    waited: bool = False,
) -> dict | None:
    """The stored answer of a retried reset, None when this reset may build a heap, or Refused (the
    cell is held by another trial, or this trial is under way). ``resetting`` is the request id of
    a reset waiting for the operator, ``running`` the executes admitted and not yet answered."""
    if t is not None and t.start.uid == req.trial_uid:
        if t.request_id != req.request_id:
            raise Refused(
                409,
                "trial_under_way",
                f"trial {t.start.key} ({t.start.uid}) was started by another reset request: one reset per trial",
            )
        if t.ended is not None:
            raise Refused(409, "trial_ended", t.ended_text())
        if t.executed or any(r.trial_uid == t.start.uid for r in running.values()):
            raise Refused(
                409,
                "trial_under_way",
                f"trial {t.start.key} ({t.start.uid}) has "
                f"{len(t.executed)} executes on this rig: resume it, do not reset it",
            )
        return t.answer
    if resetting is not None and resetting != req.request_id and not waited:
        raise Refused(
            409,
            "cell_held",
            "another reset is waiting for the operator to build its heap; one trial "
            "at a time (run rig protocols with --workers 1)",
        )
    if t is not None and t.holds() and not lease_matches(lease, t.lease):
        raise Refused(409, "cell_held", t.held_text())
    return None
