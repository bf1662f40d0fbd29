"""Rows of a reference table from pydantic models: one per field, nested models walked.

A row's path is dotted as a protocol's ``--set`` names it: ``<i>`` stands for a list index
(``conditions.<i>.trials`` is ``--set conditions.0.trials=...``) and ``<key>`` for a mapping key.
A model reached a second time is not expanded again: its row points at the first place it was.
"""

from __future__ import annotations

import enum
import json
import re
import types
import typing
from dataclasses import dataclass
from pathlib import PurePath

import annotated_types as at
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from .markdown import code, inline, qualname, summary

_ADDRESS = re.compile(r" at 0x[0-9A-Fa-f]+")
_CONTAINER_FACTORIES = (dict, list, tuple, set, frozenset)


@dataclass(frozen=True)
class Row:
    top: str  # the first part of the path (a protocol section), for grouping
    path: str
    type: str  # Markdown, like the cells below
    default: str
    allowed: str
    description: str

    def cells(self) -> list[str]:
        return [code(self.path), self.type, self.default, self.allowed, self.description]


HEADERS = ["Field", "Type", "Default", "Allowed", "Description"]


# -- types -----------------------------------------------------------------------------------------
def _strip(t):
    while typing.get_origin(t) is typing.Annotated:
        t = typing.get_args(t)[0]
    return t


def _is_union(t) -> bool:
    return typing.get_origin(t) in (typing.Union, types.UnionType)


def _branches(t) -> list:
    """The alternatives of a (possibly optional, possibly annotated) union, flattened."""
    t = _strip(t)
    if _is_union(t):
        return [b for arg in typing.get_args(t) for b in _branches(arg)]
    return [t]


def is_model(t) -> bool:
    return isinstance(t, type) and issubclass(t, BaseModel)


def _name(t) -> str:
    """One type, spelled for the reader (None is YAML's ``null``; unions inside generics use 'or')."""
    t = _strip(t)
    if t is type(None) or t is None:
        return "null"
    if t is typing.Any:
        return "any"
    if _is_union(t):
        return " or ".join(dict.fromkeys(_name(b) for b in _branches(t)))
    origin, args = typing.get_origin(t), typing.get_args(t)
    if origin is typing.Literal:
        return " or ".join(dict.fromkeys("null" if a is None else type(a).__name__ for a in args))
    if origin is not None:
        base = getattr(origin, "__name__", str(origin))
        if args:
            inner = ", ".join("..." if a is Ellipsis else _name(a) for a in args)
            return f"{base}[{inner}]"
        return base
    if isinstance(t, type):
        if issubclass(t, PurePath):
            return "path"
        return t.__name__
    return str(t).replace("typing.", "")


def type_md(annotation) -> str:
    names = dict.fromkeys(_name(b) for b in _branches(annotation))
    ordered = [n for n in names if n != "null"] + (["null"] if "null" in names else [])
    return " or ".join(code(n) for n in ordered)


def _choices(annotation) -> list:
    """Literal and Enum values of the field's own alternatives and of a list's elements."""
    out: list = []
    for b in _branches(annotation):
        origin = typing.get_origin(b)
        if origin is typing.Literal:
            out += [a for a in typing.get_args(b) if a is not None]
        elif isinstance(b, type) and issubclass(b, enum.Enum):
            out += [m.value for m in b]
        elif origin in (list, tuple, set, frozenset):
            out += [c for a in typing.get_args(b) if a is not Ellipsis for c in _choices(a)]
    return list(dict.fromkeys(out))


def _bounds(info: FieldInfo) -> list[str]:
    out, lengths = [], {}
    for m in info.metadata:
        for cls, attr, sign in ((at.Gt, "gt", ">"), (at.Ge, "ge", ">="), (at.Lt, "lt", "<"), (at.Le, "le", "<=")):
            if isinstance(m, cls):
                out.append(f"{sign} {value_text(getattr(m, attr))}")
        if isinstance(m, at.MultipleOf):
            out.append(f"multiple of {value_text(m.multiple_of)}")
        if isinstance(m, at.MinLen):
            lengths["min"] = m.min_length
        if isinstance(m, at.MaxLen):
            lengths["max"] = m.max_length
        pattern = getattr(m, "pattern", None)
        if isinstance(pattern, str):
            out.append(f"matches {pattern}")
    if lengths.get("min") is not None and lengths.get("min") == lengths.get("max"):
        out.append(f"length {lengths['min']}")
    else:
        out += [f"length {sign} {lengths[k]}" for k, sign in (("min", ">="), ("max", "<=")) if k in lengths]
    return out


def allowed_md(info: FieldInfo) -> str:
    return ", ".join([code(value_text(c)) for c in _choices(info.annotation)] + [code(b) for b in _bounds(info)])


# -- defaults --------------------------------------------------------------------------------------
def _jsonable(v):
    if isinstance(v, BaseModel):
        return v.model_dump(mode="json")
    if isinstance(v, enum.Enum):
        return _jsonable(v.value)
    if isinstance(v, PurePath):
        return v.as_posix()
    if isinstance(v, (list, tuple, set, frozenset)):
        items = [_jsonable(x) for x in v]
        return sorted(items, key=repr) if isinstance(v, (set, frozenset)) else items
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return _ADDRESS.sub("", repr(v))


def value_text(v) -> str:
    """A value as a protocol's YAML/JSON would hold it, with no memory addresses."""
    return json.dumps(_jsonable(v), ensure_ascii=False)


def default_md(info: FieldInfo) -> str:
    if info.is_required():
        return "required"
    factory = info.default_factory
    if factory is not None:
        if is_model(factory):
            return "its fields' defaults"
        if factory in _CONTAINER_FACTORIES:
            return code(value_text(factory()))
        # not called: it may depend on the machine (e.g. the CPU's instruction set)
        return f"computed by {code(qualname(factory) + '()')}"
    return code(value_text(info.default))


# -- walking ---------------------------------------------------------------------------------------
def nested_models(annotation) -> list[tuple[str, type]]:
    """(path suffix, model) for each model a field holds: itself, a list's or a mapping's items."""
    out = []
    for b in _branches(annotation):
        origin, args = typing.get_origin(b), typing.get_args(b)
        if is_model(b):
            out.append(("", b))
        elif origin in (list, tuple, set, frozenset):
            out += [(".<i>" + s, m) for a in args if a is not Ellipsis for s, m in nested_models(a)]
        elif origin is dict and len(args) == 2:
            out += [(".<key>" + s, m) for s, m in nested_models(args[1])]
    return list(dict.fromkeys(out))


def _sentences(parts: list[str]) -> str:
    """Join description parts, ending each but the last with a full stop."""
    parts = [p for p in parts if p]
    return " ".join(p if i == len(parts) - 1 or p.endswith((".", "!", "?")) else p + "." for i, p in enumerate(parts))


def field_key(name: str, info: FieldInfo) -> str:
    alias = info.validation_alias if isinstance(info.validation_alias, str) else info.alias
    return alias or name


def model_rows(
    model: type[BaseModel], prefix: str = "", seen: dict | None = None, notes: dict[str, str] | None = None
) -> list[Row]:
    """Every field of ``model`` (definition order) and of the models inside it. ``seen`` maps a
    model already expanded to its path (shared across calls to expand each model once per page);
    ``notes`` adds a sentence to the description of the row at a path."""
    seen = {} if seen is None else seen
    notes = notes or {}
    seen.setdefault(model, prefix.rstrip(".") or None)
    rows: list[Row] = []
    for name, info in model.model_fields.items():
        path = prefix + field_key(name, info)
        nested = nested_models(info.annotation)
        desc = inline(info.description) if info.description else ""
        if not desc and nested:
            desc = inline(summary(nested[0][1]))
        expand, refs = [], []
        for suffix, sub in nested:
            if sub in seen:
                if seen[sub] is not None:
                    refs.append(f"Fields as under {code(seen[sub])}.")
            else:
                seen[sub] = path + suffix
                expand.append((suffix, sub))
        extra = [notes[path]] if path in notes else []
        desc = _sentences([desc, *refs, *extra])
        top = path.split(".", 1)[0]
        rows.append(Row(top, path, type_md(info.annotation), default_md(info), allowed_md(info), desc))
        for suffix, sub in expand:
            rows += model_rows(sub, f"{path}{suffix}.", seen, notes)
    return rows
