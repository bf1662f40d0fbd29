"""Robust epsilon of grasps scored together: the database and the dataset generator call
``grasp_quality`` with many grasps at once, and each grasp's value must be the mean over its own
Monte-Carlo samples only. A grasp whose jaws close on air scores exactly 0 whatever its
neighbours in the batch, and the good grasps score what they score alone."""

import numpy as np
import pytest
import trimesh

from benchbin.grasping.raycast import Raycaster
from benchbin.grasping.robust import QualityConfig, UncertaintyConfig, grasp_quality

BOX = trimesh.creation.box(extents=[0.04, 0.03, 0.06])
# centred through the x faces; off-centre near a corner (lower epsilon, some samples slip off);
# 20 cm to the side: no perturbation of a few mm brings the jaws onto the box
GOOD, CORNER, MISS = ([0.0, 0.0, 0.0], [1, 0, 0]), ([0.0, 0.011, 0.025], [1, 0.03, 0]), ([0.2, 0.0, 0.0], [1, 0, 0])
ZERO = dict(
    gripper_translation_sigma_m=0,
    gripper_rotation_sigma_rad=0,
    object_translation_sigma_m=0,
    object_rotation_sigma_rad=0,
    friction_sigma=0,
)


def _quality(grasps, uncertainty, seed=0, mu=0.5):
    cfg = QualityConfig(uncertainty=uncertainty)
    return grasp_quality(
        Raycaster(BOX), [c for c, _ in grasps], [a for _, a in grasps], 0.05, mu, cfg, np.random.default_rng(seed)
    )


def test_without_uncertainty_each_grasp_in_a_batch_scores_its_own_epsilon_exactly():
    u = UncertaintyConfig(samples=4, **ZERO)
    batch = _quality([GOOD, MISS, CORNER], u)
    singles = [_quality([g], u) for g in (GOOD, MISS, CORNER)]
    assert list(batch.contacts.found) == [True, False, True]
    assert batch.epsilon[0] > 0 and batch.epsilon[2] > 0 and batch.epsilon[0] != pytest.approx(batch.epsilon[2])
    for k, s in enumerate(singles):
        assert batch.epsilon[k] == s.epsilon[0]
        assert batch.robust_epsilon[k] == pytest.approx(s.robust_epsilon[0], rel=1e-12, abs=0)
        assert batch.robust_epsilon[k] == pytest.approx(batch.epsilon[k], rel=1e-12, abs=0)
    assert batch.robust_epsilon[1] == 0.0


def test_a_miss_between_good_grasps_scores_zero_and_the_good_ones_what_they_score_alone():
    """With the default uncertainty the batch draws its own perturbations (one generator for all
    samples of all grasps), so the good grasps agree with their single-grasp values in
    distribution: within 15 % (about three standard errors of the difference at 1000 samples,
    where each value's spread over seeds is 3 %). The miss is exactly 0."""
    u = UncertaintyConfig(samples=1000)
    batch = _quality([GOOD, MISS, CORNER], u, seed=7)
    assert batch.robust_epsilon[1] == 0.0 and batch.epsilon[1] == 0.0
    # its neighbours' values are far above delta (0.002): any leak of theirs into the miss shows
    assert batch.robust_epsilon[0] > 0.003
    for k, g in ((0, GOOD), (2, CORNER)):
        alone = _quality([g], u, seed=7).robust_epsilon[0]
        assert alone > 0 and batch.robust_epsilon[k] == pytest.approx(alone, rel=0.15), k
    # and the two good grasps do not share a value: the corner grasp is the weaker
    assert batch.robust_epsilon[2] < 0.8 * batch.robust_epsilon[0]
    # the miss stays 0 at either end of the batch, too
    assert _quality([MISS, GOOD, GOOD], u, seed=1).robust_epsilon[0] == 0.0
    assert _quality([GOOD, GOOD, MISS], u, seed=1).robust_epsilon[2] == 0.0


def test_the_unperturbed_epsilon_of_grasps_with_an_approach_is_epsilon_of_their_jaw_contacts():
    """Given approach directions (which orient the jaw pads), each grasp's unperturbed epsilon is
    the wrench metric of the jaw contacts cast with that approach (contacts.jaw_contacts, then
    wrench.epsilon); for the tilted third grasp that differs from the contacts cast without one.
    No load test asked for: ``holds`` is None."""
    from benchbin.grasping.contacts import jaw_contacts
    from benchbin.grasping.wrench import epsilon

    centres = np.array([[0.0, 0.012, 0.027], [0.0, 0.0, 0.0], [0.0, -0.013, 0.02]])
    axes = np.array([[1.0, 0, 0]] * 3)
    approach = np.array([[0, 0, -1.0], [0, 1.0, 0], [0, 0.6, -0.8]])
    cfg = QualityConfig(uncertainty=UncertaintyConfig(samples=3))
    caster = Raycaster(BOX)

    def reference(app):
        base = jaw_contacts(caster, centres, axes, 0.05, cfg.contacts, app)
        out = np.zeros(len(centres))
        out[base.found] = epsilon(base.points[base.found], base.normals[base.found], 0.5, cfg.metric)
        return out

    q = grasp_quality(caster, centres, axes, 0.05, 0.5, cfg, np.random.default_rng(0), approach=approach)
    want = reference(approach)
    assert (want > 0).all() and abs(want[2] - reference(None)[2]) > 0.1 * want[2]
    np.testing.assert_allclose(q.epsilon, want, rtol=1e-12)
    assert q.robust_epsilon.shape == (3,) and q.holds is None
