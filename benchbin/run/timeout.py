"""``timing.plan_timeout_s``: a limit on every ``policy.plan`` call.

Python cannot stop a function from the outside, so the harness does what it honestly can:

- A policy that enforces the limit itself (``enforces_plan_timeout = True`` and a
  ``set_plan_timeout(seconds)`` method; the ``subprocess`` policy, which kills its child) is told the
  limit and called directly; it raises ``PlanTimeoutError`` when the limit passes.
- Any other policy plans on a fresh daemon thread while the trial's thread waits at most the limit.
  A plan that has not returned by then is abandoned: the attempt is a ``policy_error`` whose error
  says it timed out, whatever the thread returns later is never used, and the trial goes on with a
  newly built policy object (``replace_policy``), reset with a seed derived from the trial's policy
  seed and the attempt index. The abandoned thread cannot be killed: it runs until ``plan`` returns,
  using CPU meanwhile, and it still shares whatever module-level state the policy's code keeps.

No limit (None, the default) calls ``plan`` directly on the trial's thread, exactly as before.
"""

from __future__ import annotations

import threading

from ..errors import PlanTimeoutError
from .jobs import derive_seed, policy_seed


def plan_within(policy, obs, timeout_s: float | None):
    """``policy.plan(obs)``, raising ``PlanTimeoutError`` if it takes longer than ``timeout_s``."""
    if timeout_s is None:
        return policy.plan(obs)
    if getattr(policy, "enforces_plan_timeout", False):
        policy.set_plan_timeout(timeout_s)
        return policy.plan(obs)
    box: dict = {}
    done = threading.Event()

    def target():
        try:
            box["plan"] = policy.plan(obs)
        except BaseException as exc:  # handed to the waiting thread, which raises it as plan() would
            box["exc"] = exc
        finally:
            done.set()

    threading.Thread(target=target, name="benchbin-plan", daemon=True).start()
    if not done.wait(timeout_s):
        raise PlanTimeoutError(
            f"plan timed out after {timeout_s:g} s (timing.plan_timeout_s); the call was abandoned and the "
            "policy is rebuilt for the next attempt",
            abandoned=True,
        )
    if "exc" in box:
        raise box["exc"]
    return box["plan"]


def replace_policy(ctx, job, attempt: int):
    """A new policy object for ``job`` after attempt ``attempt`` was abandoned, reset with a seed of
    its own (the same for every run of that trial and attempt)."""
    ctx.forget_policy(job.policy)
    policy = ctx.policy(job.policy)
    policy.reset(derive_seed(policy_seed(job.seed, job.policy), "after-timeout", attempt))
    return policy
