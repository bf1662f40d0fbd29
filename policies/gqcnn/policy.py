"""GQ-CNN grasping policies: Dex-Net 2.0's cross-entropy method over antipodal candidates.

``gqcnn`` scores with a user's trained GQ-CNN (``params: {model: path/to/card.json}``, a card
written by ``benchbin.learn.card.save_model``; a relative path is read from the current
directory). ``dexnet-2.0`` and ``dexnet-2.1`` are the same policy with the model taken from the
shipped registry (``models.py``; 2.1 has ``eps`` in 0.1, 0.5, 0.9, default 0.9).

A plan, on the observation's depth image (metres; 0 and NaN are holes; steps 1-3 are
``benchbin.planning.candidates.candidate_space``, which the Dex-Net 2.1 dataset's ``image_grasps`` draws from too):

1. holes are filled with the nearest valid pixel (``fill_holes``); everything below sees the
   filled image, the crops included;
2. the grasp region is the observation's segmask, or, without one, the pixels above the dominant
   plane of the point cloud (``benchbin.vision.table``, RANSAC, so tilted views work);
3. antipodal candidates from the shared depth-image sampler (``image_antipodal``; its parameters
   are this policy's too: friction 0.8, border 45 px, ..., but 300 anchors instead of 1500: that
   still gives thousands of pairs), the distinct ones as features [p1_u, p1_v, p2_u, p2_v, depth_m]
   with p1 = c - h a, p2 = c + h a for centre c, axis a at the angle in [0, pi) and half the
   contact distance h (the contacts, ordered so that a grasp is one point of the feature space),
   each with a depth uniform in [centre depth + 0.005, + 0.04] m, kept when the jaws have room in
   the depth image at that depth (``benchbin.vision.jaw_room``; ``jaw_room: false`` turns it off);
4. the cross-entropy method (``benchbin.planning.cem``: 250 seeds as in the paper's text, the supplement's 100
   being ``seed_samples: 100``; 3 rounds of 50, elite 25 %, a Gaussian mixture of
   ceil(0.4 x elite) components, reg_covar 0.01 on standardised features), keeping mixture samples
   whose rounded centre is an image pixel of the region, whose depth is positive and whose jaws
   have room; a round's
   crops (``benchbin.vision.crop.grasp_crops``, the datasets' crop) go to the network in one
   ``Scorer.predict`` call;
5. the best of the final round (``select: all``: of every round), q = its predicted probability;
   the jaws open to the gripper's width. With ``symmetries: 2`` or ``4`` every score is the mean
   probability over the grasp's crop and its 180-degree rotation (and its two mirror images):
   ``symmetries.py``.

No candidate, an empty region, or a round with no accepted mixture sample: ``None``, with
``last_failure`` saying which. ``dtype``: ``auto`` (the default: ``benchbin.learn.auto_dtype``'s
rule, resolved when the params are validated), ``bf16`` (probabilities move by about 1e-3),
``int8`` (``benchbin.learn.int8``, from the model's calibration; a few hundredths) or ``fp32``.
The model is loaded when the policy is made; its card is checked when the params are validated, so
``benchbin validate`` reports a missing model.
"""

from __future__ import annotations

import numpy as np

from benchbin.planning.candidates import candidate_space, feature_grasps
from benchbin.planning.cem import CEMError, cross_entropy_method
from benchbin.policy import Policy, PolicyContext
from benchbin.types import Grasp2D, GraspPlan, Observation
from benchbin.vision.crop import grasp_crops

from .config import DexNet20Config, DexNet21Config, GQCNNConfig, RFConfig, SVMConfig
from .memory import FailedGraspMemory
from .symmetries import symmetric_q

# Scorer settings: eager, the 250 seeds in one pass of 256 rows, a round of 50 in one of 64 (bf16 runs
# large batches several times faster per crop than 64-row micro-batches; bench/perf/bench_cem.py
# --scorer-grid). Compiled (one fixed shape), passes of 50 rows: a round is one pass and the seeds
# five, with no padded rows (64-row passes scored 448 rows for 400; 122 vs 129 ms of network a plan)
CHANNELS_LAST = True
MICRO_BATCH = 256
MICRO_BATCH_COMPILED = 50


class GQCNNPolicy(Policy):
    """The GQ-CNN cross-entropy-method policy with the model of ``params.model``."""

    name = "gqcnn"
    Config = GQCNNConfig

    def __init__(self, config=None, context: PolicyContext | None = None):
        super().__init__(config, context)
        self.card_path = self.config.card()
        self.scorer, self.inference_dtype = self.make_scorer()
        self.memory = FailedGraspMemory(self.config.avoid_failed_px)

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self.memory.clear()

    def feedback(self, plan: GraspPlan | None, success: bool) -> None:
        self.memory.record(plan, success)

    def make_scorer(self):
        """(what scores crops: anything with ``predict(crops, depth_m)``, its dtype)."""
        from benchbin.learn.card import load_model
        from benchbin.learn.infer import Scorer
        from benchbin.learn.int8_calibration import read_calibration

        scorer = Scorer(
            load_model(self.card_path),
            dtype=self.config.dtype,
            channels_last=CHANNELS_LAST,
            micro_batch=MICRO_BATCH_COMPILED if self.config.compile else MICRO_BATCH,
            compile=self.config.compile,
            device=self.config.device,
            int8_maxima=read_calibration(self.card_path).maxima if self.config.dtype == "int8" else None,
        )
        return scorer, self.config.dtype

    def score(self, depth: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Predicted success probability of (n, 5) features on the hole-free ``depth``: one batch."""
        center, angle, z = feature_grasps(x)
        return symmetric_q(self.scorer, grasp_crops(depth, center, angle), z.astype(np.float32), self.config.symmetries)

    def plan(self, obs: Observation) -> GraspPlan | None:
        self.last_failure = None
        space, failure = candidate_space(obs, self.gripper, self.config, self.rng, self.context.table_clearance_m)
        if space is None:
            self.last_failure = failure
            return None
        depth, seeds, cfg = space.depth, space.seeds, self.config
        forgotten = 0
        while True:
            accept = self.memory.wrap(space.accept, lambda x: feature_grasps(x)[0])
            try:
                res = cross_entropy_method(seeds, lambda x: self.score(depth, x), accept, cfg, self.rng)
                break
            except CEMError as exc:
                if not self.memory.active:
                    self.last_failure = f"cross-entropy method: {exc}"
                    return None
                # every candidate (or every mixture sample) lies near a failed grasp: forget them, plan again
                forgotten = len(self.memory.centres)
                self.memory.clear()
        center, angle, z = feature_grasps(res.features[None])
        grasp = Grasp2D(
            (float(center[0, 0]), float(center[0, 1])), float(angle[0]), float(z[0]), float(self.gripper.max_width_m)
        )
        s_center, s_angle, s_depth = feature_grasps(res.seeds)
        info = {
            "n_candidates": len(seeds),
            "n_scored": res.evaluated,
            "dtype": self.inference_dtype,
            "compiled": bool(getattr(self.config, "compile", False)),
            "round_best_q": [r.best_q for r in res.rounds],
            **({"memory_forgotten": forgotten} if forgotten else {}),
            "candidates": {"center_px": s_center, "angle_rad": s_angle, "depth_m": s_depth, "q": res.seed_q},
        }  # for replays
        return GraspPlan(grasp, float(np.clip(res.q, 0.0, 1.0)), info=info)


class DexNet20Policy(GQCNNPolicy):
    """Dex-Net 2.0: the GQ-CNN trained on the Dex-Net 2.0 dataset (``models/dexnet-2.0.json``)."""

    name = "dexnet-2.0"
    Config = DexNet20Config


class DexNet21Policy(GQCNNPolicy):
    """Dex-Net 2.1: the 2.0 GQ-CNN fine-tuned on supervisor rollouts with noise ``eps``."""

    name = "dexnet-2.1"
    Config = DexNet21Config


class _BaselinePolicy(GQCNNPolicy):
    def make_scorer(self):
        from benchbin.learn.baseline_card import load_baseline

        scorer = load_baseline(self.card_path, dtype=self.config.dtype)
        return scorer, scorer.extractor.dtype


class SVMPolicy(_BaselinePolicy):
    """Dex-Net 2.0 fc4 features -> 100 principal components -> 50 bagged SVMs; CEM over candidates."""

    name = "svm"
    Config = SVMConfig


class RFPolicy(_BaselinePolicy):
    """Dex-Net 2.0 fc4 features -> 100 principal components -> a random forest; CEM over candidates."""

    name = "rf"
    Config = RFConfig
