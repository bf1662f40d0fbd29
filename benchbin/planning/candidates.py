"""Candidate grasps on a depth image, as features for the cross-entropy method (``cem``).

``candidate_space(obs, gripper, cfg, rng)`` does steps 1-3 of a GQ-CNN policy's plan (see
``docs/policies/gqcnn.md``):
fill the image's holes, find the grasp region (the segmask, or the pixels above the table plane),
sample antipodal pairs in it, turn the distinct ones into features [p1_u, p1_v, p2_u, p2_v, depth_m],
each with a random depth below its centre pixel, and build the ``accept`` test the CEM's samples
must pass (centre on a region pixel, positive depth, room for the jaws). The Dex-Net 2.1 dataset's
``image_grasps`` option draws its extra datapoints from the same space, so the network is trained on
the grasps it will rank. Numpy only (dataset workers run it after a fork, where torch would hang).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np
from pydantic import Field

from benchbin.errors import DepthImageError, InputError
from benchbin.grasping.image_antipodal import AntipodalConfig, Candidates, sample_antipodal
from benchbin.types import Observation
from benchbin.vision.depth import check_depth, fill_holes
from benchbin.vision.jaw_room import jaws_free
from benchbin.vision.table import heap_mask


class CandidateConfig(AntipodalConfig):
    """The sampler's params (the shared sampler's, with fewer anchors) and the jaw-room test's."""

    # 300 random edge anchors still give thousands of candidate pairs on a heap (7,000 to 9,000 on
    # 640 x 480 heaps of 5), far more than the 250 seeds, in a third of the time of 1500
    max_anchors: int = Field(300, gt=0, description="edge pixels used as first contacts")
    jaw_room: bool = Field(
        True,
        description="keep only grasps whose jaws have room in the depth image "
        "(benchbin.vision.jaw_room: the paper's collision constraint on the candidate set)",
    )
    jaw_margin_m: float | None = Field(
        None,
        description="clearance asked under the jaws' tips (negative: "
        "tolerance for noise); default the clearance the protocol's judge asks "
        "(benchbin.policy.judge_table_clearance): the gripper's table_offset_m "
        "(5 mm) under quasi_static, 0 under a simulator's dynamic execution",
    )
    jaw_inner_margin_m: float = Field(
        0.003,
        ge=0,
        description="each jaw's footprint widened this much toward "
        "the centre (clearance between a jaw and the grasped object's side)",
    )
    jaw_max_obstructed: float = Field(
        0.1,
        ge=0,
        le=1,
        description="fraction of a jaw's footprint that may be "
        "obstructed (scattered noisy pixels; a neighbour's edge covers more)",
    )
    cem_endpoints: Literal["gripper_width", "contacts"] = Field(
        "gripper_width",
        description="where a candidate's endpoint features [p1, p2] lie on its axis: gripper_width, "
        "the open jaws, the gripper's width apart in pixels at the candidate's depth (gqcnn's grasp "
        "feature vector); contacts, at the two contact pixels (before protocol version 4)",
    )


def candidate_features(
    c: Candidates,
    depth: np.ndarray,
    offset_m: tuple[float, float],
    rng: np.random.Generator,
    endpoints: str = "contacts",
    width_m: float | None = None,
    fx: float | None = None,
) -> np.ndarray:
    """(n, 5) [p1_u, p1_v, p2_u, p2_v, depth_m] of the distinct sampler candidates (the sampler finds
    a pair from either contact) on the hole-free ``depth``, each with its own random depth. The
    endpoints are the contacts, or with ``endpoints="gripper_width"`` the jaws opened ``width_m``
    apart, ``fx * width_m / depth`` pixels (gqcnn's ``Grasp2D.feature_vec``); centre, angle and
    depth are the same either way."""
    h, w = depth.shape
    # the same pair of contact pixels, found from either end, is one candidate: keep its first
    a = np.round(c.p1[:, 1]).astype(np.int64) * w + np.round(c.p1[:, 0]).astype(np.int64)
    b = np.round(c.p2[:, 1]).astype(np.int64) * w + np.round(c.p2[:, 0]).astype(np.int64)
    _, first = np.unique(np.minimum(a, b) * (h * w) + np.maximum(a, b), return_index=True)
    keep = np.sort(first)
    c = c.take(keep)
    axis = np.stack([np.cos(c.angle), np.sin(c.angle)], axis=1)
    center = c.center
    cu = np.clip(np.round(center[:, 0]).astype(int), 0, w - 1)
    cv = np.clip(np.round(center[:, 1]).astype(int), 0, h - 1)
    z = depth[cv, cu].astype(np.float64) + rng.uniform(offset_m[0], offset_m[1], size=len(keep))
    if endpoints == "gripper_width":
        if width_m is None or fx is None:
            raise InputError("candidate_features: endpoints gripper_width needs width_m and fx")
        half = (0.5 * fx * width_m / z)[:, None]
    elif endpoints == "contacts":
        half = 0.5 * np.hypot(*(c.p2 - c.p1).T)[:, None]
    else:
        raise InputError(f"candidate_features: endpoints must be gripper_width or contacts (got {endpoints!r})")
    ends = np.concatenate([center - half * axis, center + half * axis], axis=1)
    return np.concatenate([ends, z[:, None]], axis=1)


def feature_grasps(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (n, 2) as (u, v), angles (n,) in [0, pi) and depths (n,) of (n, 5) features."""
    center = 0.5 * (x[:, 0:2] + x[:, 2:4])
    d = x[:, 2:4] - x[:, 0:2]
    angle = np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi)
    return center, angle, x[:, 4]


@dataclass
class CandidateSpace:
    depth: np.ndarray  # the hole-free image every crop is taken from
    mask: np.ndarray  # the grasp region
    seeds: np.ndarray  # (n, 5) features of the distinct antipodal candidates (not yet accept-tested)
    accept: Callable[[np.ndarray], np.ndarray]  # (n, 5) -> (n,) bool


def candidate_space(
    obs: Observation, gripper, cfg: CandidateConfig, rng: np.random.Generator, table_clearance_m: float | None = None
) -> tuple[CandidateSpace | None, str | None]:
    """The candidates of ``obs`` and the accept test, or (None, why there are none). The jaw-room
    test asks ``cfg.jaw_margin_m`` under the fingertips, unset ``table_clearance_m`` (the judge's,
    ``PolicyContext.table_clearance_m``), unset too the gripper's ``table_offset_m``."""
    depth = check_depth(obs.depth, obs.intrinsics, "observation depth")
    if obs.segmask is not None and np.shape(obs.segmask) != depth.shape:
        raise DepthImageError(
            f"observation segmask: shape {np.shape(obs.segmask)} does not match the depth image's {depth.shape}"
        )
    depth = fill_holes(depth)
    mask = heap_mask(depth, obs.intrinsics, obs.segmask, rng)
    if not mask.any():
        return None, (
            "the segmentation mask is empty" if obs.segmask is not None else "no pixel stands above the table plane"
        )
    cands = sample_antipodal(depth, mask, obs.intrinsics, gripper.max_width_m, cfg, rng)
    if len(cands) == 0:
        return None, "no antipodal candidate grasp in the grasp region"
    h, w = depth.shape
    margin = cfg.jaw_margin_m
    if margin is None:
        margin = gripper.table_offset_m if table_clearance_m is None else table_clearance_m

    def accept(x: np.ndarray) -> np.ndarray:
        center, angle, z = feature_grasps(x)
        u, v = np.round(center[:, 0]), np.round(center[:, 1])
        ok = (u >= 0) & (u < w) & (v >= 0) & (v < h) & np.isfinite(z) & (z > 0)
        ok[ok] = mask[v[ok].astype(int), u[ok].astype(int)]
        if cfg.jaw_room and ok.any():
            ok[ok] = jaws_free(
                depth,
                center[ok],
                angle[ok],
                z[ok],
                gripper.max_width_m,
                obs.intrinsics,
                gripper,
                margin,
                cfg.jaw_max_obstructed,
                cfg.jaw_inner_margin_m,
            )
        return ok

    seeds = candidate_features(
        cands, depth, tuple(cfg.depth_offset_m), rng, cfg.cem_endpoints, gripper.max_width_m, obs.intrinsics.fx
    )
    return CandidateSpace(depth, mask, seeds, accept), None
