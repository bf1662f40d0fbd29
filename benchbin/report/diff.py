"""Where the protocols of several runs differ: their run.json protocol dicts flattened to dotted
paths (list items by index), each path whose values are not all equal, in first-seen order."""

from __future__ import annotations

MISSING = ...  # a path one protocol does not have


def flatten(node, prefix: str = "") -> dict:
    if isinstance(node, dict) and node:
        out = {}
        for k, v in node.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(node, list) and node:
        out = {}
        for i, v in enumerate(node):
            out.update(flatten(v, f"{prefix}.{i}"))
        return out
    return {prefix: node}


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
