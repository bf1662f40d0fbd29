"""The depth noise model (benchbin/sim/noise.py) against references written from its definition:

1. one Gamma(shape, scale) factor multiplies the whole image;
2. with probability ``gp_prob`` per image, a grid of N(0, gp_sigma_m) values (one per
   ``gp_grid_px`` pixels) upsampled bicubically is *added* to the pixels > 0;
and a depth never goes below 0 (no return stays 0).

The exact reference rebuilds the image from the same generator with numpy and
``scipy.ndimage.zoom``; the other tests check properties that hold whatever the draw order.
"""

import math

import numpy as np
import pytest
from scipy import ndimage, stats

from benchbin.protocol.schema import NoiseSpec
from benchbin.sim.noise import apply_noise


def scene(h=36, w=48, seed=0) -> np.ndarray:
    """A depth image with holes: depths in [0.5, 1.0] m, a block of zeros and scattered zeros."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.5, 1.0, (h, w)).astype(np.float32)
    d[:4, :7] = 0.0
    d[rng.random((h, w)) < 0.05] = 0.0
    return d


def reference(depth: np.ndarray, spec: NoiseSpec, rng: np.random.Generator) -> np.ndarray:
    """The model from its definition, drawing from ``rng`` in the order gamma, GP coin, GP grid."""
    d = depth.astype(np.float64)
    out = d * rng.gamma(spec.gamma_shape, spec.gamma_scale)
    if spec.gp_sigma_m > 0 and rng.random() < spec.gp_prob:
        h, w = d.shape
        gh, gw = max(2, math.ceil(h / spec.gp_grid_px)), max(2, math.ceil(w / spec.gp_grid_px))
        grid = rng.normal(0.0, spec.gp_sigma_m, (gh, gw))
        field = ndimage.zoom(grid, (h / gh, w / gw), order=3, mode="reflect")
        assert field.shape == d.shape
        out = np.where(d > 0, np.maximum(out + field, 0.0), 0.0)
    return out


@pytest.mark.parametrize(
    "spec",
    [
        NoiseSpec(),  # the paper's model
        NoiseSpec(gp_prob=1.0, gp_sigma_m=0.02, gp_grid_px=5),
        NoiseSpec(gp_prob=1.0, gp_sigma_m=0.4, gamma_shape=4.0, gamma_scale=0.25),  # clamps many pixels
        NoiseSpec(gp_prob=0.0),
    ],
)
def test_equals_the_model_rebuilt_from_the_same_draws(spec):
    depth = scene()
    for seed in range(6):
        got = apply_noise(depth, spec, np.random.default_rng(seed))
        want = reference(depth, spec, np.random.default_rng(seed))
        assert got.shape == depth.shape and got.dtype == np.float32
        np.testing.assert_allclose(got, want, rtol=0, atol=2e-6)


def test_one_gamma_factor_scales_every_pixel_of_an_image():
    """GP off: each noisy image is its clean image times a single factor, and the factors of many
    images are Gamma(shape, scale) distributed."""
    depth = scene()
    valid = depth > 0
    spec = NoiseSpec(gamma_shape=4.0, gamma_scale=0.25, gp_prob=0.0)  # wide: a per-pixel draw would show
    rng = np.random.default_rng(7)
    factors = []
    for _ in range(400):
        out = apply_noise(depth, spec, rng)
        assert (out[~valid] == 0).all()
        ratio = out[valid].astype(np.float64) / depth[valid]
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-6)
        factors.append(ratio[0])
    assert stats.kstest(factors, stats.gamma(a=4.0, scale=0.25).cdf).pvalue > 1e-3
    # a Gamma(4, 0.25) factor: mean 1, sd 0.5
    assert np.mean(factors) == pytest.approx(1.0, abs=4 * 0.5 / math.sqrt(400))


def test_the_field_is_applied_to_about_gp_prob_of_the_images():
    """gp_prob = 0.5: the field appears in a binomial(n, 0.5) number of images; where it appears it
    moves (almost) every valid pixel, and where it does not the image is exactly the Gamma image."""
    depth = np.full((24, 24), 0.7, np.float32)
    spec = NoiseSpec(gp_prob=0.5)
    rng = np.random.default_rng(3)
    n, perturbed = 1000, 0
    for _ in range(n):
        out = apply_noise(depth, spec, rng).astype(np.float64)
        dev = out - out.mean()  # a Gamma-only image is constant
        if np.abs(dev).max() > 1e-6:
            perturbed += 1
            assert np.mean(np.abs(dev) > 1e-6) > 0.9
    sd = math.sqrt(n * 0.5 * 0.5)
    assert abs(perturbed - n / 2) < 4 * sd, perturbed


def test_the_field_is_additive_the_same_in_metres_at_every_depth():
    """Flat images at 0.5 m and 1.0 m with the same draws: the noisy images differ by the Gamma
    factor times 0.5 m everywhere (the field adds the same metres to both), and over many draws the
    perturbation beyond the Gamma factor has the same spread at both depths."""
    spec = NoiseSpec(gp_prob=1.0, gp_sigma_m=0.01)
    near, far = np.full((36, 48), 0.5, np.float32), np.full((36, 48), 1.0, np.float32)
    for seed in range(5):
        a = apply_noise(near, spec, np.random.default_rng(seed)).astype(np.float64)
        b = apply_noise(far, spec, np.random.default_rng(seed)).astype(np.float64)
        g = np.random.default_rng(seed).gamma(spec.gamma_shape, spec.gamma_scale)
        np.testing.assert_allclose(b - a, 0.5 * g, atol=2e-6)
        assert (a - 0.5 * g).std() > 1e-3  # the field is there
    # independent draws: the spread of (noisy - clean x factor) is the field's, whatever the depth
    spec = NoiseSpec(gp_prob=1.0, gp_sigma_m=0.01, gamma_shape=1e9, gamma_scale=1e-9)  # factor 1 +- 3e-5
    rng = np.random.default_rng(11)
    spread = {}
    for z, img in ((0.5, near), (1.0, far)):
        spread[z] = np.std([apply_noise(img, spec, rng).astype(np.float64) - z for _ in range(300)])
    assert spread[0.5] == pytest.approx(spread[1.0], rel=0.1)
    assert 0.004 < spread[0.5] < 0.01  # the upsampled N(0, 0.01) field: in metres, not a fraction


def test_no_negative_depth_even_with_extreme_noise():
    depth = scene(seed=4)
    spec = NoiseSpec(gp_prob=1.0, gp_sigma_m=2.0, gamma_shape=0.5, gamma_scale=2.0)
    rng = np.random.default_rng(5)
    clamped = 0
    for _ in range(50):
        out = apply_noise(depth, spec, rng)
        assert np.isfinite(out).all() and out.min() >= 0.0
        assert (out[depth == 0] == 0).all(), "holes stay holes"
        clamped += int(np.sum((out == 0) & (depth > 0)))
    assert clamped > 0  # the field pushed pixels below 0, and they were clamped to 0


@pytest.mark.parametrize(
    "spec",
    [
        NoiseSpec(gp_prob=1.0, gp_sigma_m=0.0),  # no field: no coin, no grid drawn
        NoiseSpec(gp_prob=0.5, gp_sigma_m=0.01),
        NoiseSpec(gp_prob=1.0, gp_sigma_m=0.01, gp_grid_px=40),  # a grid of the minimum 2 x 2
    ],
)
def test_a_sequence_of_images_from_one_generator_equals_the_reference_sequence(spec):
    """Images drawn one after another from one generator: each equals the reference's, so the
    model draws exactly what its definition draws (no coin or grid when there is no field)."""
    depth = scene(h=30, w=37, seed=1)
    rng, ref_rng = np.random.default_rng(21), np.random.default_rng(21)
    for _ in range(8):
        got = apply_noise(depth, spec, rng)
        np.testing.assert_allclose(got, reference(depth, spec, ref_rng), rtol=0, atol=2e-6)


def test_an_image_smaller_than_the_grid_spacing_gets_a_two_by_two_grid():
    depth = scene(h=7, w=5, seed=2)
    spec = NoiseSpec(gp_prob=1.0, gp_sigma_m=0.05, gp_grid_px=12)
    for seed in range(4):
        got = apply_noise(depth, spec, np.random.default_rng(seed))
        np.testing.assert_allclose(got, reference(depth, spec, np.random.default_rng(seed)), rtol=0, atol=2e-6)


def test_disabled_noise_is_an_unchanged_copy_and_draws_nothing():
    depth = scene()
    rng = np.random.default_rng(4)
    out = apply_noise(depth, NoiseSpec(enabled=False), rng)
    assert out is not depth and np.array_equal(out, depth)
    out[0, 0] = 5.0
    assert depth[0, 0] != 5.0
    assert rng.random() == np.random.default_rng(4).random()
