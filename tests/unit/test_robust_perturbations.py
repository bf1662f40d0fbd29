"""Each of the four pose sigmas of ``UncertaintyConfig`` perturbs what its name says, and only that:
set one alone (the others 0) and ``perturbed_grasps``, the sampler robust epsilon casts its rays
from, moves the grasp centres without turning the axes (a translation), or turns the axes (a
rotation: about the grasp centre for the gripper, about the object's origin for the object), by
the sigma asked for. The defaults' gripper sigmas are both 0.001, so a translation drawn with the
rotation's sigma shows only here."""

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from benchbin.grasping.robust import UncertaintyConfig, perturbed_grasps, rotations, sample_friction

N = 4000
SIGMAS = (
    "gripper_translation_sigma_m",
    "gripper_rotation_sigma_rad",
    "object_translation_sigma_m",
    "object_rotation_sigma_rad",
)
CENTER = np.array([0.01, -0.02, 0.03])  # off the object's origin: an object rotation moves it
AXIS = np.array([1.0, 0.0, 0.0])
APPROACH = np.array([0.0, 0.0, -1.0])


def _only(name, value, seed=0):
    cfg = UncertaintyConfig(samples=N, friction_sigma=0, **{k: (value if k == name else 0.0) for k in SIGMAS})
    c, a, z = perturbed_grasps(CENTER[None], AXIS[None], APPROACH[None], cfg, np.random.default_rng(seed))
    assert c.shape == a.shape == z.shape == (N, 3)
    return c, a, z


def _angle(u, v):
    return np.arccos(np.clip(np.einsum("ij,ij->i", u, v), -1.0, 1.0))


@pytest.mark.parametrize("name", ["gripper_translation_sigma_m", "object_translation_sigma_m"])
def test_a_translation_sigma_alone_moves_the_centre_and_turns_no_axis(name):
    sigma = 0.004
    c, a, z = _only(name, sigma)
    assert np.array_equal(a, np.tile(AXIS, (N, 1))) and np.array_equal(z, np.tile(APPROACH, (N, 1)))
    d = c - CENTER
    # isotropic, zero-mean, of the sigma asked for (per axis), not the rotation's
    assert np.abs(d.mean(axis=0)).max() < 4 * sigma / np.sqrt(N)
    assert d.std(axis=0) == pytest.approx([sigma] * 3, rel=0.05)


@pytest.mark.parametrize("name", ["gripper_rotation_sigma_rad", "object_rotation_sigma_rad"])
def test_a_rotation_sigma_alone_turns_the_axes_by_that_sigma(name):
    """A rotation vector with i.i.d. N(0, sigma^2) components turns a unit vector by |omega x a|
    (to first order): a Rayleigh angle of scale sigma, RMS sqrt(2) sigma. Axis and approach turn
    together (one rigid rotation), so they stay perpendicular."""
    sigma = 0.02
    c, a, z = _only(name, sigma)
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0) and np.allclose(np.einsum("ij,ij->i", a, z), 0.0, atol=1e-12)
    for v, v0 in ((a, AXIS), (z, APPROACH)):
        ang = _angle(v, np.tile(v0, (N, 1)))
        assert np.sqrt(np.mean(ang**2)) == pytest.approx(np.sqrt(2) * sigma, rel=0.05)
    if name == "gripper_rotation_sigma_rad":  # about the grasp centre: the centre stays put
        assert np.array_equal(c, np.tile(CENTER, (N, 1)))
    else:  # about the object's origin: the centre keeps its distance from it and turns with the axes
        assert np.allclose(np.linalg.norm(c, axis=1), np.linalg.norm(CENTER), rtol=1e-12)
        moved = _angle(c / np.linalg.norm(c, axis=1, keepdims=True), np.tile(CENTER / np.linalg.norm(CENTER), (N, 1)))
        assert moved.mean() > 0.5 * sigma


def test_all_sigmas_zero_leave_every_sample_the_grasp_itself():
    c, a, z = _only("gripper_translation_sigma_m", 0.0)
    assert np.array_equal(c, np.tile(CENTER, (N, 1))) and np.array_equal(a, np.tile(AXIS, (N, 1)))


def test_the_gripper_sigmas_at_their_defaults_both_take_effect_at_their_own_size():
    """Defaults 1 mm and 1 mrad, the object's sigmas set to 0: the centres move by 1 mm per axis,
    the axes turn by an RMS of sqrt(2) mrad; scaling one sigma scales only its perturbation."""
    base = dict(samples=N, friction_sigma=0, object_translation_sigma_m=0, object_rotation_sigma_rad=0)
    for t_scale, r_scale in ((1, 1), (5, 1), (1, 5)):
        cfg = UncertaintyConfig(
            **base, gripper_translation_sigma_m=0.001 * t_scale, gripper_rotation_sigma_rad=0.001 * r_scale
        )
        c, a, _ = perturbed_grasps(CENTER[None], AXIS[None], APPROACH[None], cfg, np.random.default_rng(1))
        assert (c - CENTER).std(axis=0) == pytest.approx([0.001 * t_scale] * 3, rel=0.05)
        rms = np.sqrt(np.mean(_angle(a, np.tile(AXIS, (N, 1))) ** 2))
        assert rms == pytest.approx(np.sqrt(2) * 0.001 * r_scale, rel=0.05)


def test_rotations_are_scipys_rotation_vectors():
    """Rodrigues' formula against ``scipy.spatial.transform.Rotation.from_rotvec``: small and large
    angles (beyond pi), along the axes and in general directions, and the zero vector (identity)."""
    rng = np.random.default_rng(3)
    omega = np.concatenate(
        [
            np.zeros((1, 3)),
            np.eye(3) * 0.7,
            -np.eye(3) * 2.5,
            rng.normal(0, 0.01, (20, 3)),
            rng.normal(0, 1.5, (40, 3)),
        ]
    )
    np.testing.assert_allclose(rotations(omega), Rotation.from_rotvec(omega).as_matrix(), atol=1e-12)


def test_truncated_friction_draws_are_scipys_truncated_normal():
    """``truncate``: N(mean, sigma) redrawn outside [0, 1] is the normal truncated to [0, 1]
    (Kolmogorov-Smirnov against ``scipy.stats.truncnorm``), for means inside, near and beyond
    the bounds; with sigma 0, the mean clipped to [0, 1]."""
    rng = np.random.default_rng(8)
    for mean, sigma in ((0.5, 0.1), (0.05, 0.2), (0.9, 0.3), (1.1, 0.25)):
        d = sample_friction(rng, mean, sigma, 20_000, "truncate")
        assert d.shape == (20_000,) and 0 <= d.min() and d.max() <= 1
        ref = stats.truncnorm((0 - mean) / sigma, (1 - mean) / sigma, loc=mean, scale=sigma)
        assert stats.kstest(d, ref.cdf).pvalue > 1e-3, (mean, sigma)
    # few draws (a grasp's 25 samples) near the upper bound: those above 1 are redrawn, not clipped
    # to 1, even when none fell below 0 (KS on 400 such sets pooled)
    small = np.concatenate([sample_friction(rng, 0.95, 0.1, 25, "truncate") for _ in range(400)])
    assert (small < 1).all() and (small > 0).all()
    assert stats.kstest(small, stats.truncnorm(-9.5, 0.5, loc=0.95, scale=0.1).cdf).pvalue > 1e-3
    # a mean the redraws cannot bring into [0, 1] (100 rounds): the draws end clipped to it
    assert sample_friction(rng, 3.0, 0.1, 50, "truncate").tolist() == [1.0] * 50
    assert sample_friction(rng, -2.0, 0.1, 50, "truncate").tolist() == [0.0] * 50
    for mean, want in ((0.4, 0.4), (1.3, 1.0), (-0.2, 0.0)):
        assert sample_friction(rng, mean, 0.0, 4, "truncate").tolist() == [want] * 4
    assert sample_friction(rng, 0.4, 0.0, 2, "clip").tolist() == [0.4, 0.4]


def test_clipped_friction_draws_are_a_normal_with_its_negative_part_at_zero():
    """``clip``: max(N(mean, sigma), 0): P(0) = Phi(-mean / sigma), and above 0 the draws are the
    normal's (KS against the normal truncated to [0, inf)); nothing is capped at 1."""
    rng = np.random.default_rng(9)
    mean, sigma = 0.3, 0.4
    d = sample_friction(rng, mean, sigma, 40_000, "clip")
    p0 = stats.norm.cdf(-mean / sigma)
    assert (d == 0).mean() == pytest.approx(p0, abs=4 * np.sqrt(p0 * (1 - p0) / len(d)))
    pos = stats.truncnorm(-mean / sigma, np.inf, loc=mean, scale=sigma)
    assert stats.kstest(d[d > 0], pos.cdf).pvalue > 1e-3
    assert d.max() > 1.0
