"""One set of defaults per protocol version. A protocol's ``benchbin:`` names its version. The
overlay ``versions/vN.yaml`` holds what version N had where version N + 1 differs; a protocol of
version N is read with the overlays of N, N + 1, ... up to the current version laid under what it
sets (the older one winning), so it reads as it did when it was written. An overlay's
``backend_params`` go under ``backend.params`` of the backend they name. Overlays are frozen.

Every later change of a default is a new version: the schema gets the new default, the version
before it gets an overlay holding the old value, CHANGELOG.md says what changed and whether the
shipped models must be retrained (tests/integration/test_protocol_versions.py holds the current defaults and
fails when one changes without a new version).
"""

from __future__ import annotations

import copy
import functools
from pathlib import Path

import yaml

from ..versions import CURRENT_PROTOCOL, PROTOCOL_VERSIONS

OVERLAYS = Path(__file__).resolve().parent / "versions"


@functools.cache
def overlay(version: int) -> dict:
    """What ``version`` had where the next version differs ({} for the current one). Raises
    KeyError for an unknown version."""
    if version not in PROTOCOL_VERSIONS:
        raise KeyError(version)
    if version == CURRENT_PROTOCOL:
        return {}
    path = OVERLAYS / f"v{version}.yaml"
    return yaml.safe_load(path.read_text()) or {}


def overlay_file(version: int) -> Path | None:
    return None if version == CURRENT_PROTOCOL else OVERLAYS / f"v{version}.yaml"


def _under(base: dict, top: dict) -> dict:
    """``top`` with ``base`` filled in where ``top`` has no value (mappings merged key by key)."""
    out = copy.deepcopy(base)
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _under(out[k], v)
        else:
            out[k] = v
    return out


def with_version_defaults(data: dict, default_backend: str) -> dict:
    """The protocol mapping with its version's overlay laid under it (unchanged for the current
    version, an unknown one, or a mapping that is not a protocol: validation reports those);
    ``default_backend`` is the backend a protocol without ``backend.name`` runs on."""
    version = data.get("benchbin")
    if not isinstance(version, int) or isinstance(version, bool) or version not in PROTOCOL_VERSIONS:
        return data
    extra: dict = {}
    for v in range(CURRENT_PROTOCOL - 1, version - 1, -1):  # the newest first, so the older one wins
        extra = _under(extra, overlay(v))
    if not extra:
        return data
    sections = {k: v for k, v in extra.items() if k != "backend_params"}
    out = _under(sections, data)
    by_backend = extra.get("backend_params", {})
    backend = out.get("backend")
    if isinstance(backend, dict) or backend is None:
        backend = dict(backend or {})
        name = backend.get("name", default_backend)
        params = backend.get("params", {})
        if isinstance(name, str) and name in by_backend and isinstance(params, dict):
            backend["params"] = _under(by_backend[name], params)
            out["backend"] = backend
    return out
