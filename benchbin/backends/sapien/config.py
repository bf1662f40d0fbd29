"""SAPIEN backend settings (``backend.params``): the shared heap settings (the same defaults as
pybullet's) and PhysX's own."""

from __future__ import annotations

from pydantic import Field, model_validator

from ..heap import HeapSimConfig


class SapienConfig(HeapSimConfig):
    solver_velocity_iterations: int = Field(1, gt=0, description="PhysX TGS velocity iterations")
    contact_offset_m: float = Field(0.004, gt=0, description="shapes make contacts within this distance")
    rest_offset_m: float = Field(
        0.0,
        ge=0,
        description="every shape's PhysX rest offset: two shapes come to rest this much apart each (0: at "
        "contact; 0.0005 gives pybullet's 1 mm skin, which its collision margin pads mesh shapes with, between "
        "an object and the table or a finger)",
    )
    max_depenetration_m_s: float = Field(
        1.0,
        gt=0,
        description="how fast PhysX may push overlapping objects apart "
        "(unlimited, a light object that tunnels into the heap is shot away)",
    )
    sleep_threshold: float = Field(0.005, ge=0, description="PhysX's own sleep threshold (mass-normalised energy)")
    enhanced_determinism: bool = Field(True, description="PhysX's order-independent solver (same heap, same result)")
    touch_distance_m: float = Field(
        0.0005, gt=0, description="a finger touches an object when a contact point is closer than this"
    )
    arm_stiffness_n_m: float = Field(
        1e5, gt=0, description="the drive that moves the palm (its force is limited to approach_force_n)"
    )
    arm_damping_n_s_m: float = Field(2e3, ge=0)

    @model_validator(mode="after")
    def _rest_inside_contact(self):
        if self.rest_offset_m >= self.contact_offset_m:
            raise ValueError(
                f"rest_offset_m ({self.rest_offset_m}) must be less than contact_offset_m ({self.contact_offset_m})"
            )
        return self
