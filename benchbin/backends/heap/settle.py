"""Settling a heap to rest, the same loop in every engine."""

from __future__ import annotations


def settle(world, config, min_steps: int | None = None) -> tuple[int, bool]:
    """Step ``world`` until every body is at rest (``world.at_rest(keys)``, checked every
    ``settle_check_every`` steps after ``settle_min_steps``) or ``settle_max_s`` passes; a heap at
    rest is put to sleep when ``sleep_at_rest``. Returns (steps, reached rest)."""
    min_steps = config.settle_min_steps if min_steps is None else min_steps
    max_steps = int(round(config.settle_max_s / config.time_step_s))
    k = config.settle_check_every
    steps = 0
    while steps < max_steps:
        world.step(k)
        steps += k
        if steps >= min_steps and world.at_rest(list(world.bodies)):
            if config.sleep_at_rest:
                world.set_sleeping(True)
            return steps, True
    return steps, False
