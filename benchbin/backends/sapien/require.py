"""Importing SAPIEN 3: an optional extra, checked before any SAPIEN backend is made."""

from __future__ import annotations

import importlib
import warnings

from ...errors import MissingDependencyError

INSTALL = "pip install 'benchbin[sapien]'"


def require_sapien():
    """The ``sapien`` module (3.x), imported quietly (it warns when it finds no system Vulkan, which
    physics-only scenes never use), or MissingDependencyError saying how to install it."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sapien = importlib.import_module("sapien")
    except ImportError as exc:
        raise MissingDependencyError(
            f"backend 'sapien' needs SAPIEN 3 (the 'sapien' package), which is not installed ({exc}): {INSTALL}"
        ) from None
    version = getattr(sapien, "__version__", "?")
    if not str(version).startswith("3."):
        raise MissingDependencyError(f"backend 'sapien' needs SAPIEN 3.x, found sapien {version}: {INSTALL}")
    sapien.set_log_level("off")  # its log lines repeat what its exceptions say, which benchbin reports
    return sapien
