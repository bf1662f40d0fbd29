"""Robust epsilon: the Monte-Carlo mean of epsilon over pose and friction uncertainty.

Each sample perturbs the object's pose (about its centre of mass), the gripper's pose (about the
grasp centre) and the friction coefficient (a Gaussian around the mean), recomputes the jaw
contacts on the perturbed configuration and takes epsilon; the robust value is the mean. All
samples of all grasps are ray cast in one batch.

Defaults are the Dex-Net 2.1 supplement's "parameters of Dex-Net 2.0" (gripper 1 mm / 0.001 rad,
object 5 mm / 0.01 rad, friction variance 0.1); the dex-net example config's larger translations
(gripper 5 mm, object 10 mm) are one --set away. The friction: the supplement's "variance 0.1" is
what dex-net's code draws too. Its config says ``sigma_friction_coef: 0.1``, but
``ParamsGaussianRV`` passes that number to ``scipy.stats.multivariate_normal`` as the covariance
(the pose sigmas it squares first), and keeps ``max(sample, 0)``: so sigma = sqrt(0.1) = 0.316,
clipped at zero with no upper bound (``friction_draw: clip``). Protocol version 1 reads
the config's 0.1 as sigma and resamples draws outside [0, 1] (``friction_sigma: 0.1``,
``friction_draw: truncate``), as the shipped models' dataset protocols do.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .contacts import ContactConfig, Contacts, jaw_contacts
from .raycast import Raycaster
from .resistance import ResistanceConfig
from .wrench import MetricConfig, epsilon


FRICTION_SIGMA = float(np.sqrt(0.1))  # the supplement's variance 0.1


class UncertaintyConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    samples: int = Field(25, ge=1)
    gripper_translation_sigma_m: float = Field(0.001, ge=0)
    gripper_rotation_sigma_rad: float = Field(0.001, ge=0)
    object_translation_sigma_m: float = Field(0.005, ge=0)
    object_rotation_sigma_rad: float = Field(0.01, ge=0)
    friction_sigma: float = Field(
        FRICTION_SIGMA,
        ge=0,
        description="sigma of the friction draws: sqrt of the supplement's variance 0.1 (0.1 in protocol version 1)",
    )
    friction_draw: Literal["clip", "truncate"] = Field(
        "clip", description="clip: max(draw, 0), dex-net's; truncate: redraw outside [0, 1] (protocol version 1)"
    )
    seed: int = Field(0, description="judging draws the same perturbations for every grasp (common random numbers)")


class QualityConfig(BaseModel):
    """Everything the grasp-quality model needs: contacts, wrench metric, uncertainty."""

    model_config = ConfigDict(extra="forbid")
    contacts: ContactConfig = Field(default_factory=ContactConfig)
    metric: MetricConfig = Field(default_factory=MetricConfig)
    uncertainty: UncertaintyConfig = Field(default_factory=UncertaintyConfig)
    resistance: ResistanceConfig | None = Field(
        None,
        description="judge by whether the grasp holds the object's load (resistance.py) instead of robust "
        "epsilon > delta; unset: the paper's model",
    )


@dataclass
class Quality:
    epsilon: np.ndarray  # (g,) unperturbed
    robust_epsilon: np.ndarray  # (g,)
    contacts: Contacts  # unperturbed contacts
    holds: np.ndarray | None = None  # (g,) fraction of the samples that hold the load (``holds`` given)


def rotations(omega: np.ndarray) -> np.ndarray:
    """Rotation matrices exp([omega]x) for (n, 3) rotation vectors (Rodrigues)."""
    theta = np.linalg.norm(omega, axis=1)
    k = omega / np.where(theta > 0, theta, 1.0)[:, None]
    K = np.zeros((len(omega), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
    return np.eye(3)[None] + s * K + (1 - c) * (K @ K)


def sample_friction(rng: np.random.Generator, mean: float, sigma: float, n: int, draw: str) -> np.ndarray:
    """``n`` friction coefficients about ``mean``: ``clip`` takes max(N(mean, sigma), 0) (dex-net's
    ParamsGaussianRV); ``truncate`` redraws values outside [0, 1] (protocol version 1)."""
    if draw == "clip":
        if sigma <= 0:
            return np.full(n, max(float(mean), 0.0))
        return np.maximum(rng.normal(mean, sigma, n), 0.0)
    if sigma <= 0:
        return np.full(n, float(np.clip(mean, 0.0, 1.0)))
    out = rng.normal(mean, sigma, n)
    bad = (out < 0) | (out > 1)
    for _ in range(100):
        if not bad.any():
            break
        out[bad] = rng.normal(mean, sigma, int(bad.sum()))
        bad = (out < 0) | (out > 1)
    return np.clip(out, 0.0, 1.0)


def perturbed_grasps(centers, axes, approach, cfg: UncertaintyConfig, rng: np.random.Generator):
    """(g*s, 3) centres, axes and approaches in the perturbed object's frame, sample-major per grasp."""
    g, s = len(centers), cfg.samples
    n = g * s
    c = np.repeat(centers, s, axis=0)
    a = np.repeat(axes, s, axis=0)
    z = np.repeat(approach, s, axis=0) if approach is not None else None
    Rg = rotations(rng.normal(0, cfg.gripper_rotation_sigma_rad, (n, 3)))
    c = c + rng.normal(0, cfg.gripper_translation_sigma_m, (n, 3))
    a = np.einsum("nij,nj->ni", Rg, a)
    if z is not None:
        z = np.einsum("nij,nj->ni", Rg, z)
    Ro = rotations(rng.normal(0, cfg.object_rotation_sigma_rad, (n, 3)))
    to = rng.normal(0, cfg.object_translation_sigma_m, (n, 3))
    # the grasp as seen from the perturbed object frame: R_o^T (x - t_o)
    c = np.einsum("nji,nj->ni", Ro, c - to)
    a = np.einsum("nji,nj->ni", Ro, a)
    if z is not None:
        z = np.einsum("nji,nj->ni", Ro, z)
    return c, a, z


def grasp_quality(
    caster: Raycaster,
    centers,
    axes,
    width: float,
    friction: float,
    cfg: QualityConfig,
    rng: np.random.Generator,
    approach=None,
    holds: Callable[..., np.ndarray] | None = None,
) -> Quality:
    """Epsilon and robust epsilon of grasps given in the mesh frame (metres). ``holds`` ((patch
    points, patch normals, in-patch, mu, closing axes) -> bool per grasp, the patches taken with
    ``resistance.patch_tol_m``): also the fraction of the same Monte-Carlo samples for which it is
    true (``Quality.holds``); it draws nothing, so epsilon does not change."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    axes = np.asarray(axes, dtype=float).reshape(-1, 3)
    approach = None if approach is None else np.asarray(approach, dtype=float).reshape(-1, 3)
    g = len(centers)
    base = jaw_contacts(caster, centers, axes, width, cfg.contacts, approach)
    eps = np.zeros(g)
    if base.found.any():
        eps[base.found] = epsilon(
            base.points[base.found], base.normals[base.found], np.full(int(base.found.sum()), friction), cfg.metric
        )
    u = cfg.uncertainty
    c, a, z = perturbed_grasps(centers, axes, approach, u, rng)
    mu = sample_friction(rng, friction, u.friction_sigma, len(c), u.friction_draw)
    pc = jaw_contacts(caster, c, a, width, cfg.contacts, z, patches=holds is not None)
    se = np.zeros(len(c))
    if pc.found.any():
        se[pc.found] = epsilon(pc.points[pc.found], pc.normals[pc.found], mu[pc.found], cfg.metric)
    robust = se.reshape(g, u.samples).mean(axis=1)
    held = None
    if holds is not None:  # the same ray casts, the patches taken with the load test's tolerance
        h = np.zeros(len(c))
        tol = cfg.contacts.patch_tol_m if cfg.resistance is None else cfg.resistance.patch_tol_m
        f = pc.found
        if f.any():
            h[f] = holds(pc.ray_points[f], pc.ray_normals[f], pc.patch(tol)[f], mu[f], a[f])
        held = h.reshape(g, u.samples).mean(axis=1)
    return Quality(eps, robust, base, held)
