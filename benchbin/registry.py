"""One generic registry for policies, backends, object sets and protocol kinds.

Entries come from ``importlib.metadata`` entry points (groups ``benchbin.policies``,
``benchbin.backends``, ``benchbin.objectsets``, ``benchbin.kinds``); built-ins are registered
through the same entry points in benchbin's own ``pyproject.toml`` as any third-party package.
Entries are ``"module:attr"`` strings, imported only when the plugin is loaded. Tests and scripts
may also ``register`` entries directly.
"""

from __future__ import annotations

import difflib
import importlib
from dataclasses import dataclass
from importlib import metadata

from .errors import PluginLoadError, UnknownPluginError


@dataclass(frozen=True)
class Entry:
    name: str
    target: str  # "module:attr"
    distribution: str | None  # the distribution that declared it (None = registered at run time)
    version: str | None


class Registry:
    """``kind`` names one entry in messages ("policy"), ``plural`` several ("policies")."""

    def __init__(self, kind: str, group: str, plural: str):
        self.kind = kind
        self.plural = plural
        self.group = group
        self._extra: dict[str, Entry] = {}
        self._loaded: dict[str, object] = {}

    # -- discovery -------------------------------------------------------------------------------
    def _from_entry_points(self) -> dict[str, list[Entry]]:
        found: dict[str, list[Entry]] = {}
        for ep in metadata.entry_points(group=self.group):
            dist = getattr(ep, "dist", None)
            entry = Entry(ep.name, ep.value, dist.name if dist else None, dist.version if dist else None)
            found.setdefault(ep.name, [])
            if entry not in found[ep.name]:
                found[ep.name].append(entry)
        return found

    def entries(self) -> dict[str, Entry]:
        out: dict[str, Entry] = {}
        for name, items in self._from_entry_points().items():
            targets = {e.target for e in items}
            if len(targets) > 1:
                who = ", ".join(f"{e.distribution or '?'} ({e.target})" for e in items)
                raise PluginLoadError(f"{self.kind} {name!r} is registered by more than one package: {who}")
            out[name] = items[0]
        out.update(self._extra)
        return out

    def names(self) -> list[str]:
        return sorted(self.entries())

    def register(self, name: str, target: str | object) -> None:
        """Register at run time. ``target`` is a ``"module:attr"`` string or the object itself."""
        if isinstance(target, str):
            self._extra[name] = Entry(name, target, None, None)
        else:
            key = f"<object {id(target)}>"
            self._extra[name] = Entry(name, key, None, None)
            self._loaded[key] = target

    def unregister(self, name: str) -> None:
        self._extra.pop(name, None)

    def runtime_entries(self) -> dict[str, object]:
        """What ``register`` added: name -> its ``"module:attr"`` string or the object itself."""
        return {
            n: self._loaded.get(e.target, e.target) if e.target.startswith("<object ") else e.target
            for n, e in self._extra.items()
        }

    # -- lookup ----------------------------------------------------------------------------------
    def entry(self, name: str) -> Entry:
        entries = self.entries()
        if name not in entries:
            known = sorted(entries)
            close = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
            raise UnknownPluginError(self.kind, name, known, close, self.plural)
        return entries[name]

    def load(self, name: str):
        """Import and return the registered object (a class, usually)."""
        entry = self.entry(name)
        if entry.target in self._loaded:
            return self._loaded[entry.target]
        module_name, _, attr = entry.target.partition(":")
        try:
            obj = importlib.import_module(module_name)
            for part in attr.split(".") if attr else []:
                obj = getattr(obj, part)
        except Exception as exc:  # any import-time failure of a plugin is reported with its name
            origin = f" from distribution {entry.distribution!r}" if entry.distribution else ""
            raise PluginLoadError(
                f"{self.kind} {name!r}{origin} failed to load ({entry.target}): {type(exc).__name__}: {exc}"
            ) from exc
        self._loaded[entry.target] = obj
        return obj


policies = Registry("policy", "benchbin.policies", plural="policies")
backends = Registry("backend", "benchbin.backends", plural="backends")
objectsets = Registry("object set", "benchbin.objectsets", plural="object sets")
kinds = Registry("protocol kind", "benchbin.kinds", plural="protocol kinds")  # what `benchbin run` does

_ALL = {"policies": policies, "backends": backends, "objectsets": objectsets}


def runtime_snapshot(portable: bool = False) -> dict[str, dict[str, object]]:
    """Every registry's run-time registrations, for worker processes that do not inherit them (a
    forkserver or spawn start, Ray): ``restore_runtime`` registers them there again. ``portable``:
    check that each can be pickled (sent to another process), else PluginLoadError naming it."""
    import pickle

    snap = {kind: reg.runtime_entries() for kind, reg in _ALL.items()}
    for kind, entries in snap.items() if portable else ():
        for name, target in entries.items():
            try:
                pickle.dumps(target)
            except Exception as exc:
                raise PluginLoadError(
                    f"{_ALL[kind].kind} {name!r} was registered at run time with an object worker processes "
                    f"cannot import ({type(exc).__name__}: {exc}); register it by entry point or as a "
                    "'module:attr' string, or run with --workers 1"
                ) from None
    return snap


def restore_runtime(snapshot: dict[str, dict[str, object]]) -> None:
    for kind, entries in snapshot.items():
        for name, target in entries.items():
            _ALL[kind].register(name, target)
