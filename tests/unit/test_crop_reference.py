"""The GQ-CNN crop (benchbin/vision/crop.py) against independent resamplers on random images.

By its docstring, output pixel (i, j) of an ``out_px`` crop samples the image at

    centre + R(angle) @ (scale * (j - (out_px - 1) / 2), scale * (i - (out_px - 1) / 2)),

(u, v) = (column, row), R the counter-clockwise rotation [[c, -s], [s, c]] in (u, v),
scale = crop_px / out_px, bilinearly, samples outside the image taking the nearest border pixel.
That is ``scipy.ndimage.map_coordinates(order=1, mode="nearest")`` at those points. A random
image (not a linear ramp, on which any linear extrapolation is exact) exposes the choice of the
neighbouring pixels.
"""

import numpy as np
import pytest
from scipy import ndimage

from benchbin.vision.crop import grasp_crops


def reference_crops(img, centres, angles, out_px=32, crop_px=96) -> np.ndarray:
    img = np.asarray(img, dtype=np.float64)
    t = (np.arange(out_px) - (out_px - 1) / 2.0) * (crop_px / out_px)
    y, x = np.meshgrid(t, t, indexing="ij")  # y: by output row i, x: by output column j
    out = []
    for (cu, cv), a in zip(np.asarray(centres, float), np.asarray(angles, float)):
        c, s = np.cos(a), np.sin(a)
        u = cu + c * x - s * y
        v = cv + s * x + c * y
        out.append(ndimage.map_coordinates(img, [v, u], order=1, mode="nearest"))
    return np.asarray(out)


def random_image(h=120, w=160, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).random((h, w)).astype(np.float32)


@pytest.mark.parametrize("out_px,crop_px", [(32, 96), (20, 50), (7, 9)])
def test_random_image_at_subpixel_centres_and_angles_equals_map_coordinates(out_px, crop_px):
    img = random_image()
    rng = np.random.default_rng(out_px)
    n = 40
    centres = rng.uniform([20.3, 20.3], [140.7, 100.7], (n, 2))  # mostly inside, some samples outside
    angles = rng.uniform(-2 * np.pi, 2 * np.pi, n)
    got = grasp_crops(img, centres, angles, out_px=out_px, crop_px=crop_px)
    assert got.shape == (n, out_px, out_px) and got.dtype == np.float32
    np.testing.assert_allclose(got, reference_crops(img, centres, angles, out_px, crop_px), rtol=0, atol=1e-5)


def test_far_outside_and_at_the_borders_equals_map_coordinates():
    img = random_image(60, 90, seed=1)
    centres = np.array([[-40.2, 30.6], [130.3, -20.7], [0.0, 0.0], [89.0, 59.0], [44.5, 59.9], [89.6, 12.25]])
    angles = np.array([0.0, 0.7, np.pi / 4, -1.1, np.pi / 2, 3.0])
    np.testing.assert_allclose(
        grasp_crops(img, centres, angles), reference_crops(img, centres, angles), rtol=0, atol=1e-5
    )


def test_the_grasp_axis_runs_along_the_rows_counter_clockwise_in_u_v():
    """Angle pi/2 at an integer centre: output column j samples the pixels below the centre (v
    growing with j), output row i those to its left (u falling with i); scale 1 hits pixel centres."""
    img = random_image(41, 41, seed=2)
    crop = grasp_crops(img, np.array([[20.0, 20.0]]), np.array([np.pi / 2]), out_px=5, crop_px=5)[0]
    i, j = np.mgrid[0:5, 0:5]
    np.testing.assert_allclose(crop, img[20 + (j - 2), 20 - (i - 2)], atol=1e-6)


def test_zero_angle_is_opencv_resize_of_the_96px_crop():
    """The docstring's claim: at angle 0 the 32 x 32 crop is cv2.resize(INTER_LINEAR) of the
    96 x 96 pixels around the centre (a centre between pixels, x.5, so the window is whole pixels)."""
    cv2 = pytest.importorskip("cv2")
    img = random_image(240, 320, seed=3)
    for cu, cv in ((160.5, 120.5), (60.5, 70.5), (250.5, 171.5)):
        u0, v0 = int(cu - 47.5), int(cv - 47.5)
        want = cv2.resize(img[v0 : v0 + 96, u0 : u0 + 96], (32, 32), interpolation=cv2.INTER_LINEAR)
        got = grasp_crops(img, np.array([[cu, cv]]), np.array([0.0]))[0]
        np.testing.assert_allclose(got, want, atol=1e-5)


@pytest.mark.parametrize("shape", [(1, 30), (25, 1), (1, 1), (2, 2)], ids=["one-row", "one-column", "one-pixel", "2x2"])
def test_images_one_or_two_pixels_across_equal_map_coordinates(shape):
    """A side of one pixel has no neighbour to interpolate with: every sample takes that row or
    column (map_coordinates' nearest border), and the other side is still bilinear."""
    img = random_image(*shape, seed=4)
    rng = np.random.default_rng(5)
    centres = rng.uniform([-3.0, -3.0], [shape[1] + 3.0, shape[0] + 3.0], (12, 2))
    angles = rng.uniform(-np.pi, np.pi, 12)
    got = grasp_crops(img, centres, angles, out_px=9, crop_px=27)
    np.testing.assert_allclose(got, reference_crops(img, centres, angles, 9, 27), rtol=0, atol=1e-5)


def test_no_grasps_give_an_empty_stack_of_the_crop_size():
    got = grasp_crops(random_image(), np.zeros((0, 2)), np.zeros(0), out_px=12, crop_px=36)
    assert got.shape == (0, 12, 12) and got.dtype == np.float32


def test_as_many_angles_as_centres_or_an_error_naming_both_counts():
    with pytest.raises(ValueError, match="3 centres but 2 angles"):
        grasp_crops(random_image(), np.zeros((3, 2)), np.zeros(2))
