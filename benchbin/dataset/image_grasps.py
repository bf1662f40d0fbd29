"""Extra Dex-Net 2.1 datapoints: the image policies' own candidates, labelled by the model.

With ``dataset.image_grasps: K`` (unset by default: the paper's dataset holds only the executed
actions), every state of a rollout also gives K datapoints drawn from the candidates a GQ-CNN
policy would rank on that observation: the antipodal pairs of the shared depth-image sampler with
a random grasp depth, kept when their centre is on the heap and their jaws have room
(``benchbin.planning.candidates``, the very function the policies plan with), K of them
uniformly at random. Each is labelled by what ``execution: quasi_static`` would return for it on the
heap as it is before the supervisor acts (``HeapBackend.executable``: the gripper's validity test
and the table clip when the protocol turns it on, as ``execute`` does; then ``benchbin.grasping.judge``
on one snapshot of the state), without executing it. The paper's actions
come from the supervisor's grasp database, which an image policy never proposes: its network ranks
image candidates, most of which the model rejects for reasons (jaws on a neighbour, fingertips in
the table) the database's grasps never show.
"""

from __future__ import annotations

import numpy as np

from ..grasping.judge import judge_grasp
from ..planning.candidates import CandidateConfig, candidate_space, feature_grasps
from ..planning.cem import accepted_in_random_order
from ..types import Grasp2D
from ..vision.crop import grasp_crops


def image_grasp_datapoints(obs, backend, protocol, k: int, rng: np.random.Generator) -> dict | None:
    """Up to ``k`` labelled image candidates of ``obs``: crops (n, 32, 32), depth_m, robust_epsilon,
    label, reason, object and the grasps (Grasp3D, as planned); None when the observation has none."""
    from ..policy import judge_table_clearance

    gripper = protocol.gripper  # the policies' candidates under this protocol's judge (quasi_static: 5 mm)
    space, _ = candidate_space(obs, gripper, CandidateConfig(), rng, judge_table_clearance(protocol))
    if space is None:
        return None
    chosen = accepted_in_random_order(space.seeds, space.accept, k, rng)  # as the CEM draws its seeds
    if len(chosen) == 0:
        return None
    center, angle, z = feature_grasps(space.seeds[chosen])
    state = backend.state()
    eps, labels, reasons, objects, grasps = [], [], [], [], []
    for c, a, d in zip(center, angle, z):
        g = Grasp2D((float(c[0]), float(c[1])), float(a), float(d), gripper.max_width_m).to_3d(
            obs.intrinsics, obs.camera_pose
        )
        grasps.append(g)
        g, _, problem = backend.executable(g)
        if problem:
            eps.append(0.0), labels.append(0), reasons.append("invalid_grasp"), objects.append("")
            continue
        j = judge_grasp(g, state.objects, state.friction, gripper, protocol.quality, state.table_z, state.obstacles)
        eps.append(0.0 if j.robust_epsilon is None else float(j.robust_epsilon))
        labels.append(int(j.success))
        reasons.append("success" if j.success else j.reason)
        objects.append(j.object_name or "")
    return {
        "crops": grasp_crops(space.depth, center, angle),
        "depth_m": z.astype(np.float32),
        "robust_epsilon": np.asarray(eps, np.float32),
        "label": np.asarray(labels, np.uint8),
        "reason": reasons,
        "object": objects,
        "grasps": grasps,
    }
