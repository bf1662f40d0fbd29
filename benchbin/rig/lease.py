"""Trial leases: one run owns a trial on the cell.

A reset answers with a fresh random lease. Every later call of that trial (observe, execute, end,
and a reset that moves the owner on to its next trial) must carry it in the ``Benchbin-Lease``
header. A lease stops holding the cell when:

- its client ends the trial (``POST /v2/end``);
- the operator releases it (``benchbin rig release`` on the cell's machine, logged);
- the owner's next reset moves it on; or
- it sits idle longer than the server's ``--lease-idle-s``.

Idle time counts only between calls. It does not count while a call of the trial runs, for
example while the console waits on the operator. An expired lease still continues its own trial
until another run's reset takes the cell, so a ``--resume`` after a long pause finds its trial
where it left it.
"""

from __future__ import annotations

import hmac
import secrets
import time

DEFAULT_IDLE_S = 600.0


def new_lease() -> str:
    return secrets.token_urlsafe(24)


def lease_matches(given: str | None, lease: str) -> bool:
    return given is not None and hmac.compare_digest(given.encode("utf-8", "surrogateescape"), lease.encode())


class LeaseClock:
    """When a trial's lease was last used, and how many of its calls are running now."""

    def __init__(self, idle_s: float):
        self.idle_s = float(idle_s)
        self.last_used = time.monotonic()
        self.busy = 0

    def enter(self) -> None:
        self.busy += 1
        self.last_used = time.monotonic()

    def leave(self) -> None:
        self.busy -= 1
        self.last_used = time.monotonic()

    def idle_for(self, now: float | None = None) -> float:
        return 0.0 if self.busy else (time.monotonic() if now is None else now) - self.last_used

    def expired(self, now: float | None = None) -> bool:
        return self.busy == 0 and self.idle_for(now) > self.idle_s
