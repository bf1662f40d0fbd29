"""Where the protocols of several runs differ: their run.json protocol dicts flattened to dotted
paths (list items by index), each path whose values are not all equal, in first-seen order.

A setting added with a new default keeps the behaviour of before out of the dump
(``OmitUnset._OMIT_WHEN_LEGACY``), so a run made before the setting existed, or one that pins the
old behaviour, has no value there: ``legacy_value`` finds what that absence means in the schema.
"""

from __future__ import annotations

import types
import typing

from pydantic import BaseModel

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


def _model_of(annotation) -> type[BaseModel] | None:
    """The pydantic model an annotation holds (``X``, ``X | None``), or None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        models = [m for m in map(_model_of, typing.get_args(annotation)) if m is not None]
        return models[0] if len(models) == 1 else None
    return None


def legacy_value(path: str):
    """What a protocol without ``path`` (dotted, as ``flatten`` makes it) had there: the value of
    before for a setting its section leaves out of the dump while it holds that value, else
    ``MISSING``."""
    from ..protocol.schema import Protocol

    model: type[BaseModel] | None = Protocol
    *sections, leaf = path.split(".")
    for name in sections:
        field = model.model_fields.get(name)
        model = _model_of(field.annotation) if field is not None else None
        if model is None:
            return MISSING
    return getattr(model, "_OMIT_WHEN_LEGACY", {}).get(leaf, MISSING)
