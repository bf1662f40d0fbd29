"""The views ``symmetries: 2`` and ``4`` add to a GQ-CNN policy's crops: the rotated view is the
same grasp with the jaws swapped (against a scipy reference crop), and the symmetric q is the mean
over the views, in one pass."""

import numpy as np
import pytest

from benchbin.vision.crop import grasp_crops
from benchbin_policies.gqcnn.symmetries import symmetric_q, symmetric_views
from conftest import box_scene


def reference_crops(depth, centers, angles, out_px=32, crop_px=96):
    """The crop as its docstring defines it, by scipy: output pixel (i, j) samples the image
    bilinearly (the nearest border pixel outside) at centre + R(angle) @ (3 (j - 15.5), 3 (i - 15.5))."""
    from scipy import ndimage

    t = (np.arange(out_px) - (out_px - 1) / 2.0) * (crop_px / out_px)
    y, x = np.meshgrid(t, t, indexing="ij")
    img = np.asarray(depth, np.float64)
    return np.asarray(
        [
            ndimage.map_coordinates(
                img, [cv + np.sin(a) * x + np.cos(a) * y, cu + np.cos(a) * x - np.sin(a) * y], order=1, mode="nearest"
            )
            for (cu, cv), a in zip(centers, angles)
        ]
    )


def test_the_rotated_view_is_the_same_grasp_with_the_jaws_swapped():
    """The crop of a grasp at angle + pi is its crop turned by 180 degrees, which is why the view
    ``symmetries: 2`` adds is an exact symmetry of the grasp."""
    depth, _, _ = box_scene()
    rng = np.random.default_rng(3)
    centers = rng.uniform([150, 150], [350, 300], size=(6, 2))
    angles = rng.uniform(0, np.pi, size=6)
    a = grasp_crops(depth, centers, angles)
    b = grasp_crops(depth, centers, angles + np.pi)
    np.testing.assert_allclose(a, reference_crops(depth, centers, angles), atol=1e-5)
    np.testing.assert_allclose(b, reference_crops(depth, centers, angles + np.pi), atol=1e-5)
    np.testing.assert_allclose(b, a[:, ::-1, ::-1], atol=1e-6)
    views = symmetric_views(a, 4)
    assert views.shape == (24, 32, 32) and views.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(views[6:12], a[:, ::-1, ::-1])
    np.testing.assert_array_equal(views[12:18], a[:, ::-1, :])
    np.testing.assert_array_equal(views[18:], a[:, :, ::-1])
    with pytest.raises(ValueError, match="1, 2 or 4"):
        symmetric_views(a, 3)


class CornerScorer:
    """q = the crop's top-left pixel, so each view gives a different value."""

    def __init__(self):
        self.calls = []

    def predict(self, crops, depth_m):
        self.calls.append((len(crops), np.asarray(depth_m).copy()))
        return crops[:, 0, 0].astype(np.float32)


def test_symmetric_q_is_the_mean_over_the_views_in_one_pass():
    crops = np.random.default_rng(0).random((5, 32, 32), dtype=np.float32)
    z = np.arange(5, dtype=np.float32)
    s = CornerScorer()
    np.testing.assert_array_equal(symmetric_q(s, crops, z, 1), crops[:, 0, 0])
    two = (crops[:, 0, 0] + crops[:, -1, -1]) / 2
    np.testing.assert_allclose(symmetric_q(s, crops, z, 2), two, rtol=1e-6)
    four = (crops[:, 0, 0] + crops[:, -1, -1] + crops[:, -1, 0] + crops[:, 0, -1]) / 4
    np.testing.assert_allclose(symmetric_q(s, crops, z, 4), four, rtol=1e-6)
    assert [n for n, _ in s.calls] == [5, 10, 20]  # one predict call each, every view with its depth
    np.testing.assert_array_equal(s.calls[2][1], np.tile(z, 4))
