"""The names a report shows for runs and their policies, made unique across the runs it reads."""

from __future__ import annotations

from collections import Counter
from pathlib import Path


def unique_run_names(names: list[str], paths: list[Path]) -> list[str]:
    """Run names made unique: a repeated name becomes its folder's name, then gets ``#k``."""
    count = Counter(names)
    out = [n if count[n] == 1 else p.name for n, p in zip(names, paths)]
    count = Counter(out)
    return [n if count[n] == 1 else f"{n} #{i + 1}" for i, n in enumerate(out)]


def policy_labels(runs, names: list[str]) -> dict[tuple[int, str], str]:
    """(run index, policy label) -> the label a report shows: the policy's own, suffixed with its
    run's name when several runs have a policy of that label."""
    count = Counter(p for r in runs for p in r.policy_labels())
    return {(i, p): p if count[p] == 1 else f"{p} ({names[i]})" for i, r in enumerate(runs) for p in r.policy_labels()}
