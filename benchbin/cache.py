"""The on-disk cache (convex decompositions, grasp databases): content-addressed, atomic writes.

Location: ``$BENCHBIN_CACHE`` if set, else ``~/.cache/benchbin``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path


def cache_root() -> Path:
    root = Path(os.environ.get("BENCHBIN_CACHE") or Path.home() / ".cache" / "benchbin")
    root.mkdir(parents=True, exist_ok=True)
    return root


def content_key(*parts: bytes | str | dict) -> str:
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, dict):
            p = json.dumps(p, sort_keys=True)
        if isinstance(p, str):
            p = p.encode()
        h.update(len(p).to_bytes(8, "little"))
        h.update(p)
    return h.hexdigest()[:24]


def atomic_write(path: Path, fill) -> None:
    """Write ``path`` by calling ``fill(binary_file)`` on a temporary file beside it, fsync, rename:
    readers see the old file or the whole new one, never a part."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            fill(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda f: f.write(data))


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_dir(final: Path, fill) -> Path:
    """Create directory ``final`` by calling ``fill(tmpdir)`` and renaming; a racing writer's copy wins."""
    if final.exists():
        return final
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}."))
    try:
        fill(tmp)
        try:
            os.rename(tmp, final)
        except OSError:
            if not final.exists():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final
