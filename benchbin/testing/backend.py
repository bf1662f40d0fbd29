"""The backend conformance suite: what every benchbin backend must do, as plain checks.

``check_backend(name)`` runs them all on the registered backend ``name`` and raises AssertionError
naming the first check that fails and why; a third-party backend's own tests call it::

    from benchbin.testing import check_backend

    def test_my_backend_conforms():
        check_backend("mybackend", params={"port": 9000})

Each check builds its backend from a small protocol of ``primitives`` objects (160x120 depth images,
the protocol's other defaults) and closes it. A check that needs full state (``grants_state``) is
skipped, with the reason, for a backend that does not grant it. benchbin's own suite
(tests/integration/test_backend_conformance.py) runs every check on every registered backend, skipping backends
that set ``requires_external`` (a server or hardware it cannot start), whose params have no
defaults, or whose engine is not installed (``skip_reason``).
"""

from __future__ import annotations

from collections.abc import Callable

from .. import registry
from ..errors import MissingDependencyError
from .contract_checks import (
    check_box_grasp_succeeds,
    check_contract,
    check_empty_grasp_missed,
    check_same_seed_same_heap,
    check_workspace,
)
from .harness import BOX, Harness, Skip
from .leak_check import check_resets_do_not_leak
from .scene_checks import check_bin, check_depth_matches_state, check_views

__all__ = ["BACKEND_CHECKS", "BOX", "Harness", "Skip", "check_backend", "run_check", "skip_reason"]

BACKEND_CHECKS: dict[str, Callable[[Harness], None]] = {
    "contract": check_contract,
    "same_seed_same_heap": check_same_seed_same_heap,
    "workspace": check_workspace,
    "empty_grasp_missed": check_empty_grasp_missed,
    "box_grasp_succeeds": check_box_grasp_succeeds,
    "depth_matches_state": check_depth_matches_state,
    "resets_do_not_leak": check_resets_do_not_leak,
    "views": check_views,
    "bin": check_bin,
}


def skip_reason(name: str) -> str | None:
    """Why benchbin's own suite cannot run backend ``name`` here: it needs something outside this
    process (``requires_external``), params without defaults, or an engine that is not installed;
    None when it can."""
    cls = registry.backends.load(name)
    if getattr(cls, "requires_external", None):
        return f"backend {name!r} needs {cls.requires_external}"
    required = [f for f, info in cls.Config.model_fields.items() if info.is_required()]
    if required:
        return f"backend {name!r} needs backend.params {', '.join(required)}: call check_backend({name!r}, params=...)"
    try:
        cls.check_available()
    except MissingDependencyError as exc:
        return str(exc)
    return None


def run_check(name: str, check: str, params: dict | None = None) -> str | None:
    """Run one check on backend ``name``: None when it passed, the reason when it does not apply;
    AssertionError (``[name] check: why``) when it fails."""
    h = Harness(name, params)
    try:
        BACKEND_CHECKS[check](h)
    except Skip as exc:
        return str(exc)
    except AssertionError as exc:
        raise AssertionError(f"[{name}] {check}: {exc}") from None
    finally:
        h.close()
    return None


def check_backend(name: str, params: dict | None = None) -> dict[str, str]:
    """Run every conformance check on the registered backend ``name`` (with ``backend.params``
    ``params``). Returns {check: "ok" or "skipped: why"}; raises AssertionError on the first failure."""
    return {
        check: "ok" if (why := run_check(name, check, params)) is None else f"skipped: {why}"
        for check in BACKEND_CHECKS
    }
