"""pybullet backend settings (``backend.params`` in a protocol): the shared heap settings and
Bullet's own. Defaults are the settings shared/reference/CALIBRATION.md found fastest without
interpenetration over 1 mm."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ..heap import HeapSimConfig


class PybulletConfig(HeapSimConfig):
    collision: Literal["decomposition", "convex_hull", "exact"] = Field(
        "decomposition",
        description="concave objects as V-HACD parts; as (about 2x faster) their convex hull; or "
        "'exact': a mesh made of convex pieces (random_urdfs) as those pieces, any other as V-HACD parts",
    )
    maximal_coordinates: bool = Field(
        True, description="objects as rigid bodies (maximal coordinates), not multibodies: about 2x faster steps"
    )
    static_maximal_coordinates: bool = Field(
        True,
        description="the table and bin walls as static rigid bodies too; off: fixed-base multibodies (protocol "
        "version 1's default), whose every contact goes through Bullet's multibody solver (steps about 35 % slower; "
        'README, "What an attempt costs")',
    )
    contact_erp: float = Field(0.4, gt=0, le=1, description="contact error reduction: keeps rest penetration < 1 mm")
    rolling_friction: float = Field(0.003, ge=0)
    spinning_friction: float = Field(0.003, ge=0)
    finger_friction_anchor: bool = Field(
        True,
        description="finger contacts keep their anchor while they stick (static friction); off: Bullet's "
        "default velocity-level friction, under which 7 % more model-accepted grasps slip out "
        "(bench/experiments/bench_fidelity.py)",
    )
