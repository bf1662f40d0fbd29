"""An opt-in memory of failed grasps for the image policies: ``params: {avoid_failed_px: R}``.

The paper's policy is memoryless, pi(y): on a heap that a failed grasp left as it was (always so
under ``execution: quasi_static``), its next plan sees the same heap through fresh noise and often
picks the same grasp again. With ``avoid_failed_px`` set, the policy remembers the centres of its
grasps that failed since its last success (or the trial's start) and keeps only candidates, seeds
and mixture samples alike, whose centre lies at least R pixels from each of them. A success clears
the memory: the heap has changed. When the memory leaves the cross-entropy method nothing (every
candidate, or every sample of a round, lies near a failed grasp), the policy forgets its failures
and plans again without them; the plan's ``info["memory_forgotten"]`` says how many it forgot.
Unset (the default) the policy is the paper's.

The outcome reaches the policy through ``Policy.feedback(plan, success)``, which the trial loop
calls after every attempt; a policy behind the ``subprocess`` bridge does not get it.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydantic import BaseModel, Field

from benchbin.types import GraspPlan

AcceptFn = Callable[[np.ndarray], np.ndarray]


class FailedGraspMemoryConfig(BaseModel):
    avoid_failed_px: float | None = Field(
        None,
        gt=0,
        description="remember the centres of the grasps that failed since the last success and plan "
        "at least this many pixels away from each (unset: memoryless, as the paper's policy)",
    )


class FailedGraspMemory:
    """The failed grasps' centres (pixels) since the last success."""

    def __init__(self, radius_px: float | None):
        self.radius_px = radius_px
        self.centres: list[tuple[float, float]] = []

    @property
    def active(self) -> bool:
        return self.radius_px is not None and bool(self.centres)

    def clear(self) -> None:
        self.centres.clear()

    def record(self, plan: GraspPlan | None, success: bool) -> None:
        if self.radius_px is None:
            return
        if success:
            self.clear()
        elif plan is not None:
            self.centres.append(tuple(float(c) for c in plan.grasp.center_px))

    def far(self, centres_px: np.ndarray) -> np.ndarray:
        """(n,) bool: which of the (n, 2) centres lie at least the radius from every remembered one."""
        if not self.active:
            return np.ones(len(centres_px), dtype=bool)
        d2 = ((centres_px[:, None, :] - np.asarray(self.centres)[None]) ** 2).sum(-1)
        return (d2 >= self.radius_px**2).all(axis=1)

    def wrap(self, accept: AcceptFn, centres_of: Callable[[np.ndarray], np.ndarray]) -> AcceptFn:
        """``accept`` that also rejects features whose centre (``centres_of(x)``, (n, 2)) is too close to
        a failed grasp; ``accept`` itself as it is when there is nothing to avoid."""
        if not self.active:
            return accept

        def accept_far(x: np.ndarray) -> np.ndarray:
            ok = self.far(centres_of(x))
            if ok.any():
                ok[ok] = accept(x[ok])
            return ok

        return accept_far
