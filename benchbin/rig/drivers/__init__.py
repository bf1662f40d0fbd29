"""Rig drivers, looked up by name through the ``benchbin.rig_drivers`` entry point group.

Shipped: ``sim`` (a simulator backend behind the wire) and ``replay`` (recorded depth images,
outcomes from the operator). A cell's own driver registers the same way.
"""

from __future__ import annotations

from ...registry import Registry

drivers = Registry("rig driver", "benchbin.rig_drivers", plural="rig drivers")


def make_driver(name: str, params: dict, console=None):
    """The driver registered as ``name``, its Config validated from ``params`` (InputError names the key)."""
    from pydantic import ValidationError

    from ...errors import InputError, first_validation_problem
    from ..driver import Driver

    cls = drivers.load(name)
    if not (isinstance(cls, type) and issubclass(cls, Driver)):
        raise InputError(f"rig driver {name!r} is not a benchbin.rig.driver.Driver class")
    try:
        config = cls.Config.model_validate(params)
    except ValidationError as exc:
        raise InputError(f"rig serve --driver {name}: {first_validation_problem(exc)}") from None
    return cls(config, console)
