"""Backends: pybullet (default), SAPIEN and the physical rig, all behind one contract."""

from .base import Backend, BackendConfig, BackendInfo, ObjectState, SceneState

__all__ = ["Backend", "BackendConfig", "BackendInfo", "ObjectState", "SceneState"]


def make_backend(protocol):
    """The backend the protocol names, with its validated params."""
    from .. import registry

    cls = registry.backends.load(protocol.backend.name)
    cls.check_available()
    config = cls.Config.model_validate(protocol.backend.params)
    return cls(protocol, config)
