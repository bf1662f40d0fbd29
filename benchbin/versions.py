"""benchbin's version, the protocol versions it reads, and the one new protocols are written in.

A protocol's ``benchbin:`` key names the set of defaults it is read with: each version is one set,
and every change of a default is a new version (its overlay under ``benchbin/protocol/versions/``,
an entry in CHANGELOG.md). Kept apart from the schema so that the results readers, lower in the
house, can check a run's version without loading it.
"""

from __future__ import annotations

__version__ = "0.1.0"  # benchbin's own (pyproject.toml says the same; benchbin.__version__ is this)

PROTOCOL_VERSIONS: tuple[int, ...] = (1, 2, 3, 4, 5)
CURRENT_PROTOCOL: int = PROTOCOL_VERSIONS[-1]
