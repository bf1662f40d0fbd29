"""Open a replay in the rerun viewer when there is a display to show it on."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from ..errors import ReplayError


def has_display() -> bool:
    """A graphical session: always on macOS and Windows; on other systems DISPLAY or WAYLAND_DISPLAY."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_command(path: Path) -> list[str]:
    """The rerun viewer's command line for ``path`` (the ``rerun`` script rerun-sdk installs)."""
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        raise ReplayError("the rerun viewer is not installed (no 'rerun' command): pip install 'benchbin[record]'")
    return [exe, str(path)]


def open_in_viewer(path: Path) -> subprocess.Popen:
    """Start the viewer on ``path`` in the background and return its process."""
    return subprocess.Popen(viewer_command(path), stdin=subprocess.DEVNULL, start_new_session=True)
