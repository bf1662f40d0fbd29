"""pybullet backend settings (``backend.params`` in a protocol): the shared heap settings and
Bullet's own. Defaults are the settings shared/reference/CALIBRATION.md found fastest without
interpenetration over 1 mm."""

from __future__ import annotations

from pydantic import Field

from ..heap import HeapSimConfig


class PybulletConfig(HeapSimConfig):
    maximal_coordinates: bool = True
    contact_erp: float = Field(0.4, gt=0, le=1, description="contact error reduction: keeps rest penetration < 1 mm")
    rolling_friction: float = Field(0.003, ge=0)
    spinning_friction: float = Field(0.003, ge=0)
