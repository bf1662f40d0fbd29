"""One set of defaults per protocol version. A protocol's ``benchbin:`` names its version. The
overlay ``versions/vN.yaml`` holds what version N had where version N + 1 differs; a protocol of
version N is read with the overlays of N, N + 1, ... up to the current version laid under what it
sets (the older one winning), so it reads as it did when it was written. Overlays are frozen. Four
keys of an overlay are no protocol section but go where the settings they hold live:

- ``backend_params``, by backend name: under ``backend.params`` of the backend the protocol runs on;
- ``policy_params``, by policy name: under the ``params`` of each policy entry of that name (the
  policies list and a dataset's rollout policy);
- ``train_config``: under ``train.config`` of a GQ-CNN training protocol (``train`` without ``kind``);
- ``baseline_config``: under ``train.baseline`` of an SVM/RF training protocol and under
  ``classification.baseline``.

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


PLACED = frozenset({"backend_params", "policy_params", "train_config", "baseline_config"})


def _under_at(holder: dict, key: str, base: dict) -> None:
    """``holder[key]`` (a mapping, or missing) with ``base`` laid under it; anything else is left for
    validation to report."""
    value = holder.get(key)
    if value is None:
        holder[key] = copy.deepcopy(base)
    elif isinstance(value, dict):
        holder[key] = _under(base, value)


def _place_settings(out: dict, extra: dict) -> None:
    """Lay the overlay's policy, training and baseline settings where they live in ``out``."""
    by_policy = extra.get("policy_params") or {}
    entries = []
    if isinstance(out.get("policies"), list):  # a bare name is an entry without params
        named = [{"name": e} if isinstance(e, str) and e in by_policy else e for e in out["policies"]]
        out["policies"] = [dict(e) if isinstance(e, dict) else e for e in named]
        entries += [e for e in out["policies"] if isinstance(e, dict)]
    dataset = out.get("dataset")
    if isinstance(dataset, dict) and isinstance(dataset.get("rollout_policy"), dict):
        out["dataset"] = dataset = dict(dataset)
        dataset["rollout_policy"] = dict(dataset["rollout_policy"])
        entries.append(dataset["rollout_policy"])
    for entry in entries:
        name = entry.get("name")
        if isinstance(name, str) and name in by_policy:
            _under_at(entry, "params", by_policy[name])
    train = out.get("train")
    if isinstance(train, dict):
        out["train"] = train = dict(train)
        if train.get("kind") is None and extra.get("train_config"):
            _under_at(train, "config", extra["train_config"])
        elif train.get("kind") is not None and extra.get("baseline_config"):
            _under_at(train, "baseline", extra["baseline_config"])
    classification = out.get("classification")
    if isinstance(classification, dict) and extra.get("baseline_config"):
        out["classification"] = classification = dict(classification)
        _under_at(classification, "baseline", extra["baseline_config"])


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
    sections = {k: v for k, v in extra.items() if k not in PLACED}
    out = _under(sections, data)
    _place_settings(out, extra)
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
