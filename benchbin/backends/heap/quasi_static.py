"""``execution: quasi_static``: the paper's wrench-space next-state model on a simulated heap.

The grasp is judged by benchbin.grasping.judge on the objects' current poses with the episode's
friction. On success the grasped object is lifted out (removed) and the rest of the heap settles in
the backend's engine; objects beyond W are re-dropped. Otherwise the state is unchanged.
"""

from __future__ import annotations

from ...grasping.judge import judge_grasp
from ...types import Grasp3D, Outcome


def execute_quasi_static(backend, grasp: Grasp3D) -> Outcome:
    p = backend.protocol
    state = backend.state()
    j = judge_grasp(grasp, state.objects, state.friction, p.gripper, p.quality, state.table_z, state.obstacles)
    info = {
        k: v
        for k, v in {
            "object": j.object_name,
            "epsilon": j.epsilon,
            "robust_epsilon": j.robust_epsilon,
            **j.info,
        }.items()
        if v is not None
    }
    if not j.success:
        return Outcome(False, j.reason, info=info)
    backend.world.remove(j.object_key)
    backend.after_attempt()
    return Outcome(True, "success", n_lifted=1, lifted=[j.object_name], info=info)
