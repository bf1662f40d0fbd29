"""The attempt loop the cost benches share: a policy's attempts on seeded heaps, executed by the caller.

``bench_sim.py``, ``bench_sapien.py`` and ``bench_fidelity.py cost|profile`` time ``execute()`` on the
same kind of sequence: heaps seeded ``seed0 + h`` of the protocol's first condition, up to ``per_heap``
attempts each, the policy planning on the current observation (with full state where it needs it).
"""

from __future__ import annotations

import time

from benchbin.backends import make_backend
from benchbin.objects import open_object_set
from benchbin.policy import PolicyContext, make_policy
from benchbin.sim.heap import sample_heap


def heap_attempts(
    p,
    heaps: int,
    policy: str = "force-closure",
    params: dict | None = None,
    per_heap: int = 3,
    seed0: int = 2000,
    observe_s: list[float] | None = None,
):
    """Yield (backend, grasp) before each attempt; the caller executes the grasp, then the loop observes
    the heap again (its wall time appended to ``observe_s`` when given). The backend is closed at the end."""
    objs = open_object_set(p.objects)
    names = objs.valid_names()
    be = make_backend(p)
    pol = make_policy(policy, params or {}, PolicyContext.from_protocol(p))
    try:
        for h in range(heaps):
            heap = sample_heap(p, p.conditions[0], names, seed0 + h)
            obs = be.reset(heap, [objs.asset(n) for n in heap.objects])
            pol.reset(h)
            for _ in range(per_heap):
                if be.num_objects() == 0:
                    break
                if pol.needs_state:
                    obs.state = be.state()
                plan = pol.plan(obs)
                if plan is None:
                    break
                yield be, plan.grasp.to_3d(obs.intrinsics, obs.camera_pose)
                t0 = time.perf_counter()
                obs = be.observe()
                if observe_s is not None:
                    observe_s.append(time.perf_counter() - t0)
    finally:
        be.close()
