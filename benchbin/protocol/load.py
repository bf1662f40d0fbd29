"""Load a protocol: YAML safe-load, ``include:`` of base files, ``--set`` overrides, validation.

Errors name the file that set the offending field (the including file, a base file, or the
``--set`` override), the dotted field path and the value.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from ..errors import ProtocolError
from .schema import Protocol

Origins = dict[tuple, str]


def _read_yaml(path: Path) -> dict:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ProtocolError(str(path), None, "file not found") from None
    except OSError as exc:
        raise ProtocolError(str(path), None, f"cannot read: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ProtocolError(str(path), None, f"{where}malformed YAML: {problem}") from None
    if data is None:
        raise ProtocolError(str(path), None, "file is empty")
    if not isinstance(data, dict):
        raise ProtocolError(str(path), None, f"top level must be a mapping, not a {type(data).__name__}")
    return data


def _record(data: Any, file: str, prefix: tuple, origins: Origins) -> None:
    origins[prefix] = file
    if isinstance(data, dict):
        for k, v in data.items():
            _record(v, file, prefix + (k,), origins)
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _record(v, file, prefix + (i,), origins)


def _merge(base: dict, child: dict, origins: Origins, child_origins: Origins, prefix: tuple = ()) -> dict:
    out = dict(base)
    for k, v in child.items():
        path = prefix + (k,)
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v, origins, child_origins, path)
        else:
            for p in [p for p in origins if p[: len(path)] == path]:
                del origins[p]
            out[k] = v
            origins.update({p: f for p, f in child_origins.items() if p[: len(path)] == path})
    origins[prefix] = child_origins.get(prefix, origins.get(prefix))
    return out


def _load_tree(path: Path, stack: tuple[Path, ...]) -> tuple[dict, Origins]:
    path = path.resolve()
    if path in stack:
        chain = " -> ".join(str(p) for p in stack + (path,))
        raise ProtocolError(str(path), "include", f"include cycle: {chain}")
    data = _read_yaml(path)
    origins: Origins = {}
    _record(data, str(path), (), origins)
    inc = data.pop("include", None)
    if inc is None:
        return data, origins
    includes = inc if isinstance(inc, list) else [inc]
    merged: dict = {}
    merged_origins: Origins = {}
    for item in includes:
        if not isinstance(item, str):
            raise ProtocolError(str(path), "include", "must be a file path or a list of paths", item)
        base_path = (path.parent / item) if not Path(item).is_absolute() else Path(item)
        if not base_path.exists():
            raise ProtocolError(str(path), "include", f"included file not found: {base_path}", item)
        base, base_origins = _load_tree(base_path, stack + (path,))
        merged_origins.update(base_origins)
        merged = _merge(merged, base, merged_origins, base_origins)
    merged = _merge(merged, data, merged_origins, origins)
    return merged, merged_origins


def parse_override(text: str) -> tuple[list, Any]:
    """``conditions.0.trials=2`` -> (['conditions', 0, 'trials'], 2). The value is read as YAML."""
    if "=" not in text:
        raise ProtocolError("--set", None, "expected KEY=VALUE", text)
    key, _, raw = text.partition("=")
    if not key.strip():
        raise ProtocolError("--set", None, "empty key", text)
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        raise ProtocolError("--set", key, "value is not valid YAML", raw) from None
    parts: list = [int(p) if p.lstrip("-").isdigit() else p for p in key.strip().split(".")]
    return parts, value


def params_from_overrides(texts) -> dict:
    """``--param`` style ``KEY.SUB=VALUE`` texts (values read as YAML) as a nested dict."""
    params: dict = {}
    for text in texts or []:
        parts, value = parse_override(text)
        node = params
        for p in parts[:-1]:
            node = node.setdefault(str(p), {})
        node[str(parts[-1])] = value
    return params


def apply_override(data: dict, parts: list, value: Any, text: str) -> None:
    node: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(str(p) for p in parts[: i + 1])
        if isinstance(node, list):
            if not isinstance(part, int) or not -len(node) <= part < len(node):
                raise ProtocolError(f"--set {text}", where, f"no list item {part} (list has {len(node)})")
        elif isinstance(node, dict):
            if isinstance(part, int):
                part = str(part)
            if not last and part not in node:
                node[part] = {}
        else:
            raise ProtocolError(f"--set {text}", where, "cannot set a field inside a scalar value", node)
        if last:
            node[part] = value
        else:
            node = node[part]


def _models_in(annotation) -> list[type]:
    """The pydantic models an annotation holds (through Optional, list, dict, unions, Annotated)."""
    import typing

    from pydantic import BaseModel

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in _models_in(a)]


def _did_you_mean(loc: tuple) -> str:
    """`` (did you mean 'conditions'?)`` for an unknown key at ``loc``, from the schema's fields there."""
    import difflib

    from .schema import Protocol

    models = [Protocol]
    for part in loc[:-1]:
        if isinstance(part, int) or (isinstance(part, str) and part.isdigit()):
            continue  # a list item: the same models
        nxt = []
        for m in models:
            f = m.model_fields.get(part)
            if f is not None:
                nxt += _models_in(f.annotation)
        models = nxt
        if not models:
            return ""
    keys = sorted({k for m in models for k in m.model_fields})
    close = difflib.get_close_matches(str(loc[-1]), keys, n=1, cutoff=0.6) if loc else []
    return f" (did you mean {close[0]!r}?)" if close else ""


def _validation_error(exc: ValidationError, origins: Origins, default_file: str) -> ProtocolError:
    err = exc.errors()[0]
    loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p in ("PolicyEntry", "str")))
    # pydantic reports union members as extra loc parts ('str', 'PolicyEntry'); drop them
    file = default_file
    for n in range(len(loc), -1, -1):
        if loc[:n] in origins and origins[loc[:n]]:
            file = origins[loc[:n]]
            break
    field = ".".join(str(p) for p in loc) or None
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        msg = "unknown key" + _did_you_mean(loc)
    elif err["type"] == "missing":
        msg = "required field is missing"
    value = err.get("input", ...)
    if err["type"] in ("missing",) or isinstance(value, dict) and err["type"] != "extra_forbidden":
        value = ...
    n_more = len(exc.errors()) - 1
    pe = ProtocolError(file, field, msg, value)
    if n_more:
        pe.args = (pe.args[0] + f" [and {n_more} more problem{'s' if n_more > 1 else ''}]",)
    return pe


def load_protocol_dict(path: str | Path, overrides: list[str] = ()) -> tuple[dict, Origins]:
    """The merged, overridden, unvalidated protocol mapping and where each field came from."""
    data, origins = _load_tree(Path(path), ())
    for text in overrides:
        parts, value = parse_override(text)
        made = _missing_prefixes(data, parts)
        apply_override(data, parts, value, text)
        for prefix in made:  # the mappings the override made are its own: their errors name it
            origins[prefix] = f"--set {text}"
        _record(value, f"--set {text}", tuple(parts), origins)
    return data, origins


def _missing_prefixes(data: dict, parts: list) -> list[tuple]:
    """The prefixes of ``parts`` that do not exist in ``data`` yet (keys as the mapping holds them)."""
    out, node, key = [], data, ()
    for part in parts[:-1]:
        if isinstance(node, dict):
            part = str(part) if isinstance(part, int) else part
            key += (part,)
            if part not in node:
                out.append(key)
                node = {}
                continue
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and -len(node) <= part < len(node):
            key += (part,)
            node = node[part]
        else:
            break
    return out


def load_protocol(path: str | Path, overrides: list[str] = ()) -> Protocol:
    data, origins = load_protocol_dict(path, overrides)
    return validate_protocol(data, origins, str(Path(path).resolve()))


def validate_protocol(data: dict, origins: Origins | None = None, file: str = "<protocol>") -> Protocol:
    try:
        return Protocol.model_validate(copy.deepcopy(data))
    except ValidationError as exc:
        raise _validation_error(exc, origins or {}, file) from None
