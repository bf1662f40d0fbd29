"""The GQ-CNN's grasp crop: where each output pixel samples the image, borders, batches."""

import numpy as np
import pytest

from benchbin.vision.crop import CROP_PX, OUT_PX, grasp_crops

H, W = 480, 640
A_U, A_V, C0 = 1e-4, -2e-4, 0.7
R = (np.arange(OUT_PX) - (OUT_PX - 1) / 2.0) * (CROP_PX / OUT_PX)


def ramp() -> np.ndarray:
    v, u = np.mgrid[0:H, 0:W]
    return (C0 + A_U * u + A_V * v).astype(np.float64)


def expected(cu: float, cv: float, angle: float) -> np.ndarray:
    """The ramp's value at every sample point: bilinear interpolation is exact on a linear image."""
    jj, ii = np.meshgrid(R, R)  # columns run along the grasp axis
    u = cu + np.cos(angle) * jj - np.sin(angle) * ii
    v = cv + np.sin(angle) * jj + np.cos(angle) * ii
    return C0 + A_U * u + A_V * v


@pytest.mark.parametrize("angle", [0.0, np.pi / 2, 0.3, 2.5])
def test_samples_a_rotated_3x_grid_centred_on_the_grasp(angle):
    centre = (320.25, 241.5)
    crop = grasp_crops(ramp(), np.array([centre]), np.array([angle]))
    assert crop.shape == (1, OUT_PX, OUT_PX) and crop.dtype == np.float32
    np.testing.assert_allclose(crop[0], expected(*centre, angle), atol=2e-6)


def test_axis_lies_along_the_middle_row():
    # a bright bar along the grasp axis at 30 degrees: the crop's middle rows see it, its top and bottom rows do not
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    cu, cv, ang = 300.0, 200.0, np.deg2rad(30)
    dist = np.abs(-(u - cu) * np.sin(ang) + (v - cv) * np.cos(ang))  # distance from the axis line
    img = np.where(dist < 4, 0.6, 0.7)
    crop = grasp_crops(img, np.array([[cu, cv]]), np.array([ang]))[0]
    assert np.all(crop[15:17, :] < 0.61)
    assert np.all(crop[:12, :] > 0.69) and np.all(crop[-12:, :] > 0.69)


def test_samples_outside_the_image_take_the_nearest_border_pixel():
    img = ramp()
    crop = grasp_crops(img, np.array([[-200.0, 240.0]]), np.array([0.0]))[0]
    # every sample's u is clipped to column 0; v is unchanged
    np.testing.assert_allclose(crop, np.repeat((C0 + A_V * (240.0 + R))[:, None], OUT_PX, axis=1), atol=2e-6)
    corner = grasp_crops(img, np.array([[W + 500.0, H + 500.0]]), np.array([1.0]))[0]
    np.testing.assert_allclose(corner, img[H - 1, W - 1], atol=1e-6)


def test_a_batch_equals_its_crops_one_at_a_time_and_empty_batches_work():
    rng = np.random.default_rng(3)
    img = (0.7 - 0.05 * rng.random((H, W))).astype(np.float32)
    centres = rng.uniform([-10, -10], [W + 10, H + 10], (40, 2))
    angles = rng.uniform(0, np.pi, 40)
    batch = grasp_crops(img, centres, angles)
    one = np.stack([grasp_crops(img, centres[k : k + 1], angles[k : k + 1])[0] for k in range(40)])
    assert np.array_equal(batch, one)
    assert grasp_crops(img, np.zeros((0, 2)), np.zeros(0)).shape == (0, OUT_PX, OUT_PX)
    with pytest.raises(ValueError, match="3 centres but 2 angles"):
        grasp_crops(img, np.zeros((3, 2)), np.zeros(2))


def test_images_one_pixel_wide_or_high():
    col = np.linspace(0.6, 0.7, 9)[:, None]
    crop = grasp_crops(col, np.array([[0.0, 4.0]]), np.array([0.0]))[0]
    assert np.all(np.isfinite(crop)) and crop.min() >= 0.6 - 1e-7 and crop.max() <= 0.7 + 1e-7
