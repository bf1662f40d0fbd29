"""Robust epsilon is the mean of epsilon over all Monte-Carlo samples (``robust.py``: "takes
epsilon; the robust value is the mean"), a sample whose jaws find no contacts counting as 0 (the
grasp misses the perturbed object: it holds nothing), not the mean over the samples that touch."""

import numpy as np
import pytest
import trimesh

from benchbin.grasping import robust
from benchbin.grasping.contacts import ContactConfig
from benchbin.grasping.raycast import Raycaster
from benchbin.grasping.robust import QualityConfig, UncertaintyConfig, grasp_quality
from benchbin.grasping.wrench import MetricConfig, epsilon

ZERO = dict(
    gripper_translation_sigma_m=0,
    gripper_rotation_sigma_rad=0,
    object_translation_sigma_m=0,
    object_rotation_sigma_rad=0,
    friction_sigma=0,
)


def test_samples_that_miss_count_as_zero_in_the_mean(monkeypatch):
    """The sampler replaced by a fixed one: grasp 0's four samples are the grasp itself three times
    and once 20 cm aside (a miss); grasp 1's are itself once and three misses. Friction is not
    drawn (sigma 0), so robust epsilon is 3/4 and 1/4 of the unperturbed epsilon."""
    box = trimesh.creation.box(extents=[0.04, 0.03, 0.06])
    centers = np.array([[0.0, 0.0, 0.0], [0.0, 0.008, 0.02]])
    axes = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    away = np.array([0.2, 0.0, 0.0])
    samples = np.array(
        [
            centers[0],
            centers[0],
            centers[0],
            centers[0] + away,
            centers[1],
            centers[1] + away,
            centers[1] + away,
            centers[1] + away,
        ]
    )

    def fixed(c, a, approach, cfg, rng):
        assert cfg.samples == 4 and len(c) == 2
        return samples.copy(), np.repeat(axes, 4, axis=0), None

    monkeypatch.setattr(robust, "perturbed_grasps", fixed)
    cfg = QualityConfig(uncertainty=UncertaintyConfig(samples=4, **ZERO))
    q = grasp_quality(Raycaster(box), centers, axes, 0.05, 0.5, cfg, np.random.default_rng(0))
    assert q.contacts.found.all() and (q.epsilon > 0).all()
    assert q.robust_epsilon[0] == pytest.approx(0.75 * q.epsilon[0], rel=1e-12)
    assert q.robust_epsilon[1] == pytest.approx(0.25 * q.epsilon[1], rel=1e-12)


def test_a_grasp_at_a_faces_edge_averages_in_the_samples_that_slip_off():
    """A cube grasped through its x faces 1 mm inside the y = +20 mm edge, one ray per jaw, only
    the gripper's translation perturbed (sigma 2 mm): a sample touches iff its centre stays below
    the edge, P = Phi(0.5) = 0.69. Reference: an independent Monte Carlo of the same model, the
    contacts of a touching sample taken on the faces directly (x = -+20 mm, normals +-x)."""
    half, y0, sigma, mu = 0.02, 0.019, 0.002, 0.5
    cube = trimesh.creation.box(extents=[2 * half] * 3)
    metric = MetricConfig()
    u = UncertaintyConfig(
        samples=3000,
        gripper_translation_sigma_m=sigma,
        **{k: v for k, v in ZERO.items() if k != "gripper_translation_sigma_m"},
    )
    cfg = QualityConfig(contacts=ContactConfig(pad_grid=1), metric=metric, uncertainty=u)
    # jaws 80 mm apart: a perturbed jaw never starts inside the cube
    q = grasp_quality(Raycaster(cube), [[0.0, y0, 0.0]], [[1.0, 0.0, 0.0]], 0.08, mu, cfg, np.random.default_rng(3))

    rng = np.random.default_rng(2024)
    d = rng.normal(0, sigma, (6000, 3))
    y, z = y0 + d[:, 1], d[:, 2]
    touch = (np.abs(y) < half) & (np.abs(z) < half)
    assert touch.mean() == pytest.approx(0.69, abs=0.02)
    P = np.stack([np.stack([np.full_like(y, -half), y, z], 1), np.stack([np.full_like(y, half), y, z], 1)], 1)
    N = np.broadcast_to(np.array([[1.0, 0, 0], [-1.0, 0, 0]]), P.shape)
    eps = np.where(touch, epsilon(P, np.ascontiguousarray(N), np.full(len(y), mu), metric), 0.0)
    reference = eps.mean()
    over_touching = eps[touch].mean()
    assert over_touching > 1.3 * reference  # the two means are told apart
    assert q.robust_epsilon[0] == pytest.approx(reference, rel=0.05)
