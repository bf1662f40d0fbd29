"""The conformance check that resets do not leak: engine instances, threads, file descriptors or
resident memory left behind by ``LEAK_RESETS`` resets of one backend.
"""

from __future__ import annotations

import gc
import os

from .harness import BOX, Harness

LEAK_RESETS = 100
LEAK_WARMUP = 10
LEAK_RSS_MB = 25.0  # resident memory growth allowed over LEAK_RESETS resets after the warm-up (a kept PhysX
# scene of one object is about 1.4 MB; a clean SAPIEN or pybullet backend grows < 1 MB)


def _rss_mb() -> float | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _threads_and_fds() -> tuple[int, int] | None:
    try:
        return len(os.listdir("/proc/self/task")), len(os.listdir("/proc/self/fd"))
    except OSError:
        return None


def check_resets_do_not_leak(h: Harness) -> None:
    """``LEAK_RESETS`` resets of one backend leave no engine instances, threads, file descriptors
    or memory behind (resident memory grows less than ``LEAK_RSS_MB``)."""
    b = h.backend()
    heaps = [h.placed(b.protocol, [BOX], [(0.01 * (i % 5), 0.0)], seed=i) for i in range(LEAK_WARMUP + LEAK_RESETS)]
    for heap, assets in heaps[:LEAK_WARMUP]:
        b.reset(heap, assets)
    gc.collect()
    rss0, handles0, objects0 = _rss_mb(), _threads_and_fds(), len(gc.get_objects())
    for heap, assets in heaps[LEAK_WARMUP:]:
        b.reset(heap, assets)
    gc.collect()
    rss1, handles1, objects1 = _rss_mb(), _threads_and_fds(), len(gc.get_objects())
    if handles0 is not None:
        assert handles1 == handles0, (
            f"(threads, open files) went from {handles0} to {handles1} over {LEAK_RESETS} resets"
        )
    assert objects1 - objects0 < LEAK_RESETS, (
        f"{objects1 - objects0} more live Python objects after {LEAK_RESETS} resets"
    )
    if rss0 is not None:
        assert rss1 - rss0 < LEAK_RSS_MB, f"resident memory grew {rss1 - rss0:.1f} MB over {LEAK_RESETS} resets"
