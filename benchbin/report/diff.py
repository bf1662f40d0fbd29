"""Where the protocols of several runs differ: their run.json protocol dicts flattened to dotted
paths (list items by index), each path whose values are not all equal, in first-seen order.

Runs made since protocol versions hold the resolved protocol, every setting present. A run made
before them left two settings out of its record while they held the value of before:
``legacy_value`` says what that absence meant.
"""

from __future__ import annotations

from ..dotted import MISSING, flatten

# Frozen: the settings pre-version records left out while they held these values.
_PRE_VERSION_ABSENT = {"stop.failures_on": "any", "quality.uncertainty.friction_draw": "truncate"}


def protocol_differences(protocols: list[dict]) -> list[tuple[str, list]]:
    """``[(path, [value per protocol])]`` for every path that differs (``MISSING`` where absent)."""
    flat = [flatten(p) for p in protocols]
    paths = list(dict.fromkeys(k for f in flat for k in f))
    out = []
    for path in paths:
        vals = [f.get(path, MISSING) for f in flat]
        if any(v != vals[0] for v in vals[1:]):
            out.append((path, vals))
    return out


def legacy_value(path: str):
    """What a run recorded without ``path`` (dotted, as ``flatten`` makes it) had there: the value
    of before for a setting pre-version records left out while it held it, else ``MISSING``."""
    return _PRE_VERSION_ABSENT.get(path, MISSING)
