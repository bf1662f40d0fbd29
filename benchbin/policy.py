"""The policy contract.

A policy is a class registered under the ``benchbin.policies`` entry-point group::

    class MyPolicy(Policy):
        name = "mine"
        class Config(PolicyConfig):      # typed params from the protocol's `params:`
            width: float = 0.05
        def plan(self, obs: Observation) -> GraspPlan | None: ...

``plan`` returns a GraspPlan (4-DOF image grasp + confidence q in [0, 1]) or None when it finds no
grasp; it may set ``self.last_failure`` to say why. A policy has ``self.config`` (its validated
params), ``self.rng`` (a numpy Generator, reseeded by ``reset``), ``self.gripper`` (the protocol's
gripper geometry) and ``self.context`` (gripper, grasp-quality model and grasp-database sampler).
``reset(seed)`` is called before every trial with a seed that is the same for every run of that
trial, and ``feedback(plan, success)`` after every attempt (a no-op unless the policy overrides it).
Policies never see simulator state unless they set ``needs_state = True`` (only simulator
backends grant it; the state arrives as ``obs.state``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from .types import GraspPlan, Observation


class PolicyConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")


def judge_table_clearance(protocol) -> float:
    """The clearance above the table that the protocol's judge asks of the fingertips: none under a
    simulator's ``dynamic`` execution (the simulated table stops the fingers, which then close:
    touching it is no failure), else the gripper's ``table_offset_m`` (``quasi_static``: the paper's
    collision check; a real robot's backend: its safety margin)."""
    from . import registry

    simulated = registry.backends.load(protocol.backend.name).grants_state
    return 0.0 if protocol.backend.execution == "dynamic" and simulated else protocol.gripper.table_offset_m


@dataclass(frozen=True)
class PolicyContext:
    """What the harness tells every policy about the protocol's hardware and grasp model: the
    gripper geometry, the wrench-space quality model, the grasp-database sampler, and the fingertip
    clearance above the table the protocol's judge asks (``judge_table_clearance``; None: the
    gripper's ``table_offset_m``), and the variables that hold the rig's token (``token_env``)."""

    gripper: object
    quality: object
    sampler: object
    table_clearance_m: float | None = None
    token_env: tuple[str, ...] = ()  # variables holding a rig token: never given to a policy's child process

    @classmethod
    def from_protocol(cls, protocol) -> "PolicyContext":
        params = protocol.backend.params if protocol.backend.name == "rig" else {}
        token_env = tuple(str(params[k]) for k in ("token_env",) if isinstance(params.get(k), str))
        return cls(
            protocol.gripper, protocol.quality, protocol.grasp_sampler, judge_table_clearance(protocol), token_env
        )

    @classmethod
    def default(cls) -> "PolicyContext":
        from .grasping.mesh_sampler import SamplerConfig
        from .grasping.robust import QualityConfig
        from .protocol.schema import GripperSpec

        return cls(GripperSpec(), QualityConfig(), SamplerConfig())


class Policy:
    name: ClassVar[str] = "policy"
    Config: ClassVar[type[PolicyConfig]] = PolicyConfig
    needs_state: ClassVar[bool] = False

    def __init__(self, config: PolicyConfig | None = None, context: PolicyContext | None = None):
        self.config = config if config is not None else self.Config()
        self.context = context if context is not None else PolicyContext.default()
        self.gripper = self.context.gripper
        self.rng = np.random.default_rng(0)
        self.last_failure: str | None = None

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def random_state(self) -> dict | None:
        """The state of the policy's random draws (JSON), recorded with each attempt of a journaled
        (rig) trial, so that a resumed trial plans as an uninterrupted one would. A policy with
        draws of its own beyond ``self.rng`` overrides this and ``set_random_state``."""
        return self.rng.bit_generator.state

    def set_random_state(self, state: dict) -> None:
        """Continue the draws from ``state`` (what ``random_state`` returned)."""
        self.rng.bit_generator.state = state

    def plan(self, obs: Observation) -> GraspPlan | None:
        raise NotImplementedError

    def feedback(self, plan: GraspPlan | None, success: bool) -> None:
        """Called by the trial loop after every attempt with the plan it made (None: no grasp, or a
        policy error) and whether the attempt lifted an object. The paper's policies are memoryless and
        ignore it (this default); a policy that learns from its outcomes overrides it."""


def make_policy(name: str, params: dict | None = None, context: PolicyContext | None = None) -> Policy:
    """Load a registered policy by name and build it with validated params."""
    from pydantic import ValidationError

    from . import registry
    from .errors import InputError, PluginLoadError, ProtocolError

    cls = registry.policies.load(name)
    if not (isinstance(cls, type) and issubclass(cls, Policy)):
        raise PluginLoadError(f"policy {name!r} is not a benchbin.policy.Policy subclass: {cls!r}")
    try:
        config = cls.Config.model_validate(params or {})
    except ValidationError as exc:
        e = exc.errors()[0]
        field = ".".join(str(p) for p in e["loc"])
        raise ProtocolError(None, f"policy {name!r} params.{field}", e["msg"], e.get("input", ...)) from None
    try:
        return cls(config, context)
    except InputError:
        raise  # the user's to fix (a missing or mismatched model file): exit 2, message unchanged
    except Exception as exc:
        raise PluginLoadError(f"policy {name!r} failed to construct: {type(exc).__name__}: {exc}") from exc
