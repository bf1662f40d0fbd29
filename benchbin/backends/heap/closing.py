"""Closing the jaws: step until the fingers have stopped, or ``close_max_s`` passes.

When have the fingers stopped? ``close_stop`` (a backend param):

- ``gap`` (default): the jaw gap has closed less than ``close_stall_m`` over the last
  ``close_stall_steps`` steps, i.e. the fingers stall on what they hold, as a real gripper reports
  its grip done. An object squeezed further later (it rotates or gives way) is squeezed on during the
  lift, where the fingers keep their force.
- ``joint_velocity`` (protocol version 1's default): every finger joint slower than 1 mm/s. In contact the
  engines report a joint velocity that carries the contact's penetration correction (tens of mm/s
  while the finger stands still), so this rule seldom fired on an object and most closes ran the
  whole ``close_max_s``: on a 30 mm box 96 steps against the stall rule's 33 in both engines
  (tests/integration/test_closing.py), the same grasp with 0.26 s more squeezing.

Checked every 4 steps after the first 12, as before.
"""

from __future__ import annotations

import math

import numpy as np


def close_jaws(world, grip, cfg) -> int:
    """Close ``grip`` in ``world`` (the caller has set the solver iterations); returns the steps taken."""
    grip.close_fingers()
    n_close = int(math.ceil(cfg.close_max_s / cfg.time_step_s))
    window = cfg.close_stall_steps
    gaps: list[float] = []
    for k in range(n_close):
        world.step()
        if cfg.close_stop == "gap":
            gaps.append(grip.gap())
            if k >= 12 and k % 4 == 0 and k >= window and _stalled(gaps, window, cfg.close_stall_m):
                return k + 1
        elif k >= 12 and k % 4 == 0 and np.abs(grip.finger_state()[1]).max() < 1e-3:
            return k + 1
    return n_close


def _stalled(gaps: list[float], window: int, tol: float) -> bool:
    """The gap has not fallen more than ``tol`` below its smallest value before the last ``window`` steps."""
    before = min(gaps[:-window])
    return min(gaps[-window:]) > before - tol
