"""The environment a ``subprocess`` policy's child gets, and the secrets kept out of what it says.

A child gets benchbin's environment less every variable that looks like a credential: always
``BENCHBIN_RIG_TOKEN`` (the bearer token of a rig server, i.e. of a physical robot cell), and any
variable whose name contains one of ``DENY_PATTERNS`` in any case (``HF_TOKEN``, ``aws_secret_access_key``,
``DB_PASSWORD``, ``SSH_AUTH_SOCK``...). The policy's ``env`` is then set on top, and its ``env_pass``
names withheld variables to pass anyway (never ``BENCHBIN_RIG_TOKEN``).

The values withheld are the child's *secrets*: a child can still come by one (read a file, its
parent's ``/proc/<pid>/environ``), so ``Redactor`` replaces each in everything benchbin quotes from
the child (``[redacted NAME]``). A value the user passed on purpose (``env``, ``env_pass``) is not a
secret of the child's and may appear as the child echoes it, unless a withheld variable holds the
same value. Only values of ``MIN_SECRET_CHARS`` or more count (a two-letter value would redact every
word holding those letters), except the rig token's, which is redacted whatever its length, with
its value read anew at every redaction.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping

from ..errors import InputError

RIG_TOKEN_ENV = "BENCHBIN_RIG_TOKEN"  # the same name as benchbin.cell.auth.TOKEN_ENV

# A variable whose name holds one of these (compared in upper case) is withheld from children.
# Broad on purpose: a false match (GIT_AUTHOR_NAME, XAUTHORITY) costs one entry in env_pass, a missed
# credential costs the credential.
DENY_PATTERNS = (
    "TOKEN",
    "SECRET",
    "PASSWORD",
    "PASSWD",
    "CREDENTIAL",
    "API_KEY",
    "APIKEY",
    "ACCESS_KEY",
    "PRIVATE_KEY",
    "AUTH",
)

MIN_SECRET_CHARS = 8  # a withheld value shorter than this is withheld but not redacted
_MIN_FRAGMENT_CHARS = 4  # where quoted text was cut, a piece of a secret this long at the cut is redacted


def withheld(name: str) -> bool:
    """Whether a variable of this name is kept from children (unless ``env_pass`` names it)."""
    upper = name.upper()
    return upper == RIG_TOKEN_ENV or any(p in upper for p in DENY_PATTERNS)


def unpassable(name: str) -> bool:
    """Whether no setting may give this variable to a child: the rig token, in any case."""
    return name.upper() == RIG_TOKEN_ENV


def child_environment(
    environ: Mapping[str, str],
    env: Mapping[str, str] | None = None,
    env_pass: Iterable[str] = (),
    tokens: Iterable[str] = (),
) -> tuple[dict[str, str], dict[str, str]]:
    """(the child's environment, its secrets): ``environ`` less the withheld variables that
    ``env_pass`` does not name, with ``env`` on top; the secrets map each withheld variable's name to
    its value (only values of ``MIN_SECRET_CHARS`` or more; the rig token's at any length). A name in
    ``env_pass`` that ``environ`` lacks passes nothing. ``tokens`` names more variables treated as the
    rig token (the protocol's ``backend.params.token_env``): always withheld, never passable."""
    tokens = set(tokens)
    passed = set(env_pass)
    for where, names in (("env_pass", passed), ("env", env or {})):
        for name in names:
            if unpassable(name) or name in tokens:
                raise InputError(f"{where}: {name!r} cannot be passed to a child: it is the rig server's bearer token")
    child: dict[str, str] = {}
    secrets: dict[str, str] = {}
    for name, value in environ.items():
        if (withheld(name) and name not in passed) or name in tokens:
            if len(value) >= MIN_SECRET_CHARS or ((unpassable(name) or name in tokens) and value):
                secrets[name] = value
        else:
            child[name] = value
    child.update(env or {})
    return child, secrets


def _forms(value: str) -> set[str]:
    """The ways a value can be spelled in quoted text: as it is, JSON-escaped, repr-escaped."""
    return {value, json.dumps(value)[1:-1], json.dumps(value, ensure_ascii=False)[1:-1], repr(value)[1:-1]}


class Redactor:
    """Replaces the child's secrets (``{name: value}``) and the rig token's current value (from
    ``environ``) with ``[redacted NAME]`` in text quoted from the child."""

    def __init__(self, secrets: Mapping[str, str] | None = None, environ: Mapping[str, str] = os.environ):
        self._secrets = dict(secrets or {})
        self._environ = environ
        self._cached: tuple | None = None

    def _known(self) -> list[tuple[str, str]]:
        """(value, name), longest value first (a secret holding another is replaced whole)."""
        rig = self._environ.get(RIG_TOKEN_ENV, "")
        if self._cached is None or self._cached[0] != rig:
            known: dict[str, str] = {}
            for name, value in ([(RIG_TOKEN_ENV, rig)] if rig else []) + list(self._secrets.items()):
                known.setdefault(value, name)
            self._cached = (rig, sorted(known.items(), key=lambda kv: -len(kv[0])))
        return self._cached[1]

    def text(self, text: str, cut_start: bool = False, cut_end: bool = False) -> str:
        """``text`` with every secret replaced, in every spelling of ``_forms``; ``cut_start`` /
        ``cut_end``: the text was cut there, so a piece of a secret at that end is replaced too."""
        for value, name in self._known():
            mark = f"[redacted {name}]"
            for form in sorted(_forms(value), key=len, reverse=True):
                text = text.replace(form, mark)
            text = _cut_pieces(text, value, mark, cut_start, cut_end)
        return text

    def binary(self, data: bytes, cut_start: bool = False, cut_end: bool = False) -> bytes:
        """``data`` with every secret's UTF-8 bytes replaced (see ``text``)."""
        for value, name in self._known():
            raw, mark = value.encode("utf-8", "surrogateescape"), f"[redacted {name}]".encode()
            data = _cut_pieces(data.replace(raw, mark), raw, mark, cut_start, cut_end)
        return data

    def value(self, obj):
        """A JSON value (a reply's ``info``) with every string in it, keys too, redacted."""
        known = self._known()
        if not known:
            return obj
        dumped = json.dumps(obj, ensure_ascii=False, default=str)
        if not any(form in dumped for value, _ in known for form in _forms(value)):
            return obj  # the common case: a walk only where a secret is somewhere inside
        return self._walk(obj)

    def _walk(self, obj):
        if isinstance(obj, str):
            return self.text(obj)
        if isinstance(obj, dict):
            return {self._walk(k) if isinstance(k, str) else k: self._walk(v) for k, v in obj.items()}
        if isinstance(obj, (list, tuple)):
            return [self._walk(v) for v in obj]
        return obj


def _cut_pieces(text, value, mark, cut_start: bool, cut_end: bool):
    """Replace a secret's tail at the start of ``text`` (``cut_start``) and its head at the end
    (``cut_end``): what is left of a secret where the quoted text was cut."""
    longest = len(value) - 1
    if cut_start:
        for n in range(longest, _MIN_FRAGMENT_CHARS - 1, -1):
            if text.startswith(value[-n:]):
                text = mark + text[n:]
                break
    if cut_end:
        for n in range(longest, _MIN_FRAGMENT_CHARS - 1, -1):
            if text.endswith(value[:n]):
                text = text[: len(text) - n] + mark
                break
    return text
