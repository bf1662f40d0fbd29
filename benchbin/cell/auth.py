"""Tokens and binds: what the rig server needs before it opens a socket.

The server refuses to start without a bearer token (``BENCHBIN_RIG_TOKEN``, or ``--token-file``
readable by its owner only) of at least 16 characters, compares tokens in constant time, and
refuses a bind beyond the loopback interface unless it serves TLS or is told the network is
trusted (``--allow-insecure-remote``).
"""

from __future__ import annotations

import hmac
import ipaddress
import os
import secrets
import stat
from pathlib import Path

from ..errors import InputError

TOKEN_ENV = "BENCHBIN_RIG_TOKEN"
MIN_TOKEN_CHARS = 16


def new_token() -> str:
    """A fresh random token (43 URL-safe characters, 256 bits)."""
    return secrets.token_urlsafe(32)


def read_token_file(path: str | Path, owner_only: bool = True) -> str:
    path = Path(path)
    try:
        st = path.stat()
        text = path.read_text().strip()
    except OSError as exc:
        raise InputError(f"token file {path}: cannot read it ({exc.strerror or exc})") from None
    if owner_only and os.name == "posix" and st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise InputError(f"token file {path}: readable by others (mode {stat.filemode(st.st_mode)}); chmod 600 {path}")
    if not text:
        raise InputError(f"token file {path}: empty")
    return text


def server_token(token_file: str | Path | None = None, env: str = TOKEN_ENV) -> str:
    """The token the server requires: from ``token_file`` when given, else from ``$env``."""
    if token_file is not None:
        token = read_token_file(token_file)
        where = f"token file {token_file}"
    else:
        token = os.environ.get(env, "").strip()
        where = f"${env}"
        if not token:
            raise InputError(
                f"the rig server needs a bearer token: set {env} (e.g. to the output of "
                "`benchbin rig token`) or pass --token-file"
            )
    if len(token) < MIN_TOKEN_CHARS:
        raise InputError(
            f"{where}: the token has {len(token)} characters; use at least {MIN_TOKEN_CHARS} "
            "(`benchbin rig token` makes one)"
        )
    return token


def bearer_matches(header: str | None, token: str) -> bool:
    """Whether an ``Authorization`` header carries ``Bearer <token>`` (constant-time comparison)."""
    if not header:
        return False
    scheme, _, given = header.partition(" ")
    ok_scheme = hmac.compare_digest(scheme.lower().encode(), b"bearer")
    return hmac.compare_digest(given.strip().encode("utf-8", "surrogateescape"), token.encode()) and ok_scheme


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything


def check_bind(host: str, tls: bool, allow_insecure_remote: bool) -> None:
    """InputError for a non-loopback bind without TLS, unless explicitly allowed."""
    if not is_loopback(host) and not tls and not allow_insecure_remote:
        raise InputError(
            f"--host {host}: serving beyond the loopback interface needs TLS (--cert and --key); "
            "pass --allow-insecure-remote only on a network you trust (the token would travel in clear)"
        )
