"""The arm's motion profile along a straight line, engine-independent: every engine's gripper
moves its palm target through these points, one per physics step.

With an acceleration limit the speed ramps up and down (trapezoidal; triangular when the line is
too short to reach ``speed``). Without one (``accel`` None) the target moves at ``speed`` from the
first step to the last, a velocity step no arm makes: the palm, pulled by a force-limited drive,
then jerks with a hundred m/s^2 or so, and a 200 g object held at mu = 0.1 slips out of 20 N jaws that
Coulomb friction says hold it (bench/experiments/bench_fidelity.py ``lowmu``).
"""

from __future__ import annotations

import math

import numpy as np


def path_fractions(distance: float, speed: float, accel: float | None, dt: float) -> np.ndarray:
    """Fractions of the line (0, 1] reached at the end of each step of ``dt``; the last is 1."""
    if distance <= 0:
        return np.ones(1)
    if accel is None:
        n = max(1, int(math.ceil(distance / speed / dt)))
        return np.arange(1, n + 1) / n
    t_ramp = speed / accel
    if accel * t_ramp * t_ramp >= distance:  # never reaches ``speed``: accelerate half way, then brake
        t_ramp = math.sqrt(distance / accel)
        v_top, total = accel * t_ramp, 2 * t_ramp
    else:
        v_top, total = speed, 2 * t_ramp + (distance - accel * t_ramp * t_ramp) / speed
    t = np.minimum(np.arange(1, max(1, int(math.ceil(total / dt))) + 1) * dt, total)
    s = np.where(
        t < t_ramp,
        0.5 * accel * t * t,
        np.where(
            t > total - t_ramp,
            distance - 0.5 * accel * (total - t) ** 2,
            0.5 * accel * t_ramp * t_ramp + v_top * (t - t_ramp),
        ),
    )
    return np.clip(s / distance, 0.0, 1.0)
