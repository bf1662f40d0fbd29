"""Where a record came from: the git commit of the benchbin that made it and the versions of the
packages results depend on. Run folders, dataset manifests, classification runs and model cards
record both."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

from .versions import __version__

_PACKAGES = ("numpy", "scipy", "pybullet", "trimesh", "embreex", "vhacdx", "pydantic", "torch")


def git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        if out.returncode == 0:
            dirty = subprocess.run(
                ["git", "-C", str(here), "status", "--porcelain"], capture_output=True, text=True, timeout=5
            ).stdout.strip()
            return out.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return None


def versions() -> dict:
    out = {"python": platform.python_version(), "benchbin": __version__}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out
