"""Which trial protocols run every trial in a worker process of its own.

pybullet's deformable world keeps state that outlives its physics server: in one process the same
heap of several soft bodies settled in 1128, then 944, then 744 steps, even in a fresh pybullet
client each time, and in 1128 steps in every fresh process (docs/findings/object-sets.md). So a
trial whose heap may hold a soft body gets a fresh process, and with it the heap the same seed
gives anywhere else. Protocols whose simulated objects are all rigid or articulated keep one
process per worker for all their trials.
"""

from __future__ import annotations

from pathlib import Path

from .. import registry
from ..objects import open_object_set


def soft_heaps(protocol, base_dir: Path) -> bool:
    """True when a backend that simulates soft bodies (``deformable_bodies``: pybullet) runs this
    protocol dynamically and an object set of one of its conditions holds a deformable object (a
    heap may then hold one). A rig's objects are real: False."""
    backend_cls = registry.backends.load(protocol.backend.name)
    if getattr(backend_cls, "deformable_bodies", None) is not True or protocol.backend.execution != "dynamic":
        return False
    conditions = getattr(protocol, "conditions", None) or []
    specs = {s.model_dump_json(): s for s in (protocol.objects_for(c) for c in conditions) if s is not None}
    for spec in specs.values():
        objs = open_object_set(spec, base_dir)
        if any(objs.body_of(n) == "deformable" for n in objs.valid_names()):
            return True
    return False
