"""The progress bar of long jobs (trial runs, dataset generation, classification runs)."""

from __future__ import annotations

import sys


def progress_bar(enabled: bool, total: int, done: int, unit: str, desc: str):
    """A tqdm bar on stderr (None when disabled), shared by trial runs and dataset generation."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit=unit, file=sys.stderr, desc=desc, dynamic_ncols=True)
