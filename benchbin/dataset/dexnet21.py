"""The Dex-Net 2.1 dataset: rollouts of the noise-injected supervisor in the heap POMDP.

One job per rollout: a trial of the ``supervisor`` policy with ``noise_eps`` = ``dataset.eps`` (or
of ``dataset.rollout_policy``, any registered policy: on-policy data, the learner's own actions
labelled by their reward, as DAgger collects it) on a heap of Poisson(``heap_poisson``) objects,
under the protocol's execution model (quasi-static: the paper's transitions) and stop rule
(horizon ``stop.max_attempts``, T = 50, and ``stop.consecutive_failures``). ``eps`` is the
probability of a random action, so "eps = 0.9" is Table 1's 90 % noise (the paper's Section 4.2
states the complement; Table 1 and the supplement use this reading). Every executed action becomes a datapoint: the
crop of the noisy observation the
action was planned on, at the action (``benchbin.vision.crop.grasp_crops``, the policies'
function), its depth, the reward as the label, and the quasi-static robust epsilon of the grasp
(0 where the model did not compute one: a collision, or jaws closing on nothing; the ``reason``
column says which). With ``dataset.image_grasps: K`` each state also gives K of the image
policies' own candidates labelled by the model, unexecuted (``image_grasps.py``; column
``image_grasp`` true), sharing the state's ``image_id``.
"""

from __future__ import annotations

import math

import numpy as np

from ..protocol.schema import Condition, HeapSize, PolicyEntry
from ..run.jobs import TrialJob, trial_seed
from ..run.trial import run_trial
from ..vision.crop import grasp_crops
from .image_grasps import image_grasp_datapoints

CONDITION = "rollouts"
POLICY = "supervisor"
MAX_STEPS_PER_ROLLOUT = 1000
COLUMNS = ("object", "image_id", "rollout", "step", "random_action", "friction", "reason")
IMAGE_COLUMN = "image_grasp"  # only in datasets made with dataset.image_grasps


def rollout_policy(spec) -> PolicyEntry:
    """Who acts in the rollouts: ``dataset.rollout_policy`` (on-policy data), else the supervisor
    with noise injection ``eps``."""
    if spec.rollout_policy is not None:
        return spec.rollout_policy
    return PolicyEntry(name=POLICY, params={"noise_eps": spec.eps})


def rollout_protocol(protocol):
    """The trial protocol whose trials are the rollouts."""
    spec = protocol.dataset
    cond = Condition(name=CONDITION, heap=HeapSize(poisson=spec.heap_poisson), trials=spec.rollouts)
    return protocol.model_copy(update={"conditions": [cond], "policies": [rollout_policy(spec)]})


def rollout_jobs(protocol) -> list[TrialJob]:
    key = rollout_policy(protocol.dataset).key
    return [
        TrialJob(CONDITION, r, key, trial_seed(protocol.seed, CONDITION, r)) for r in range(protocol.dataset.rollouts)
    ]


def rollout_task(ctx, job: TrialJob) -> tuple[str, dict, dict, str | None]:
    """All datapoints of one rollout: (job key, arrays, index columns, problem)."""
    crops, depth, eps, labels = [], [], [], []
    k_image = ctx.protocol.dataset.image_grasps or 0
    cols = {k: [] for k in COLUMNS + ((IMAGE_COLUMN,) if k_image else ())}

    def observe(step, obs, backend):
        rng = np.random.default_rng([job.seed, step, 21])
        pts = image_grasp_datapoints(obs, backend, ctx.protocol, k_image, rng)
        if pts is None:
            return
        n = len(pts["label"])
        crops.extend(pts["crops"]), depth.extend(pts["depth_m"]), eps.extend(pts["robust_epsilon"])
        labels.extend(pts["label"])
        cols["object"].extend(pts["object"])
        cols["image_id"].extend([job.trial * MAX_STEPS_PER_ROLLOUT + step] * n)
        cols["rollout"].extend([job.trial] * n)
        cols["step"].extend([step] * n)
        cols["random_action"].extend([False] * n)
        cols["reason"].extend(pts["reason"])
        cols[IMAGE_COLUMN].extend([True] * n)

    def record(obs, plan, outcome, rec):
        if plan is None:
            return
        g = plan.grasp
        crops.append(grasp_crops(obs.depth, np.array([g.center_px]), np.array([g.angle_rad]))[0])
        depth.append(g.depth_m)
        r = outcome.info.get("robust_epsilon")
        eps.append(0.0 if r is None else float(r))
        labels.append(1 if outcome.success else 0)
        cols["object"].append(str(outcome.info.get("object") or plan.info.get("object") or ""))
        cols["image_id"].append(job.trial * MAX_STEPS_PER_ROLLOUT + rec.attempt)
        cols["rollout"].append(job.trial)
        cols["step"].append(rec.attempt)
        cols["random_action"].append(bool(plan.info.get("random", False)))
        cols["reason"].append(outcome.reason)
        if k_image:
            cols[IMAGE_COLUMN].append(False)

    trial, _ = run_trial(ctx, job, on_attempt=record, on_observe=observe if k_image else None)
    if trial.stop_reason == "error":
        raise RuntimeError(f"rollout {job.trial}: {trial.error.splitlines()[0] if trial.error else 'error'}")
    problem = None if labels else f"{job.policy} executed no action (no executable grasp in the initial heap)"
    cols["friction"] = [float(trial.info.get("friction", math.nan))] * len(labels)
    arrays = {
        "crops": np.asarray(crops, dtype=np.float32).reshape(-1, 32, 32),
        "depth_m": np.asarray(depth, dtype=np.float32),
        "robust_epsilon": np.asarray(eps, dtype=np.float32),
        "label": np.asarray(labels, dtype=np.uint8),
    }
    return job.key, arrays, cols, problem
