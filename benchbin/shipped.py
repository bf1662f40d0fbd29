"""Where the files benchbin ships are found.

- **Protocols and model cards** are the package data of ``benchbin_protocols`` and
  ``benchbin_models``. In an editable install these are the checkout's ``protocols/`` and
  ``models/`` folders; in a wheel's install they are in site-packages. A checkout used without
  installing it (or installed before these packages existed) falls back to its own folders.
- **A model's weights** are next to its card in a checkout. In a wheel's install they come from a
  companion wheel (``tools/build_wheels.py``) that registers the file under the
  ``benchbin.weights`` entry point group, its name being the file's name.
"""

from __future__ import annotations

import importlib.util
from importlib.metadata import entry_points
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]
WEIGHTS_GROUP = "benchbin.weights"


def _package_dir(name: str) -> Path | None:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations)))


def _shipped(package: str, folder: str) -> Path:
    found = _package_dir(package)
    return found if found is not None else CHECKOUT / folder


def models_dir() -> Path:
    """The folder of the shipped model cards."""
    return _shipped("benchbin_models", "models")


def protocols_dir() -> Path:
    """The folder of the shipped protocols."""
    return _shipped("benchbin_protocols", "protocols")


def companion_file(name: str) -> Path | None:
    """The file ``name`` from the companion wheel that registers it, or None."""
    for ep in entry_points(group=WEIGHTS_GROUP, name=name):
        folder = _package_dir(ep.value)
        if folder is not None and (folder / name).is_file():
            return folder / name
    return None


def weights_file(card_path: Path, name: str) -> Path:
    """The weights file ``name`` of the card at ``card_path``: next to the card when it is there,
    else from a companion wheel; when neither has it, the path next to the card (the caller's
    error names it)."""
    local = Path(card_path).parent / name
    if local.is_file():
        return local
    return companion_file(name) or local
