"""Re-stamp model cards with the resolved hash of their training protocol (a one-way migration).

Cards record ``training.protocol_hash``. Until protocol versions (benchbin 0.1, December 2026) that
was the hash of the protocol as written; since, it is the hash of the resolved protocol (every
default filled in, benchbin/protocol/resolve.py), so a card made before holds a hash no protocol
gives any more. This rewrites it with what the card's training protocol resolves to now; run it
only where that protocol builds what the card's model was built from (for the shipped models,
tests/integration/test_protocol_versions.py shows that their protocols, now of version 1, resolve as their
pinned forms did). Prints each card's old and new hash.

    python tools/restamp_cards.py models/*.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from benchbin.protocol import load_protocol
from benchbin.protocol.resolve import protocol_hash

ROOT = Path(__file__).resolve().parents[1]


def restamp(card_path: Path) -> tuple[str | None, str]:
    card = json.loads(card_path.read_text())
    training = card.get("training") or {}
    if not training.get("protocol"):
        raise SystemExit(f"{card_path}: training.protocol: the card names no training protocol")
    protocol = Path(training["protocol"])
    protocol = protocol if protocol.is_absolute() else ROOT / protocol
    old, new = training.get("protocol_hash"), protocol_hash(load_protocol(protocol))
    training["protocol_hash"] = new
    card_path.write_text(json.dumps(card, indent=2) + "\n")
    return old, new


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    for name in argv:
        old, new = restamp(Path(name))
        print(f"{name}: training.protocol_hash {old} -> {new}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
