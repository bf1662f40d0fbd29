"""Expansion of a protocol into trial jobs: conditions x trials x policies.

The heap seed depends only on (protocol seed, condition name, trial index), so every policy meets
the same heaps (paired design) and adding a policy or a condition changes no other trial's heap.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrialJob:
    condition: str
    trial: int
    policy: str  # the policy's label in this protocol
    seed: int  # heap seed
    heap_source: object = None  # a recorded heap to place instead of sampling (benchbin.run.heap_jobs.HeapSource)

    @property
    def key(self) -> str:
        return f"{self.condition}/{self.trial}/{self.policy}"


def derive_seed(*parts: int | str) -> int:
    ints = [p if isinstance(p, int) else zlib.crc32(p.encode()) for p in parts]
    return int(np.random.SeedSequence([abs(i) for i in ints]).generate_state(1, dtype=np.uint32)[0])


def trial_seed(protocol_seed: int, condition: str, trial: int) -> int:
    return derive_seed(protocol_seed, condition, trial)


def policy_seed(heap_seed: int, policy_label: str) -> int:
    return derive_seed(heap_seed, policy_label)


def expand(protocol) -> list[TrialJob]:
    jobs = []
    for cond in protocol.conditions:
        for t in range(cond.trials):
            seed = trial_seed(protocol.seed, cond.name, t)
            for pol in protocol.policy_entries():
                jobs.append(TrialJob(cond.name, t, pol.key, seed))
    return jobs
