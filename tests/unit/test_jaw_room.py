"""The image-space collision constraint: room for both jaws of a top-down grasp in a depth image."""

import numpy as np

from benchbin.protocol.schema import GripperSpec
from benchbin.types import CameraIntrinsics
from benchbin.vision.jaw_room import jaw_footprints, jaws_free, obstructed_fractions

INTR = CameraIntrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
G = GripperSpec()  # 5 cm opening, 2 cm x 3.3 cm fingers, tips 5 mm past the centre


def scene(neighbour: bool = False) -> np.ndarray:
    """A table at 0.70 m, a 2 cm wide, 3 cm tall bar across the image centre (top at 0.67 m)."""
    d = np.full((480, 640), 0.70)
    d[:, 313:327] = 0.67  # 14 px = 2 cm at 0.7 m
    if neighbour:
        d[200:280, 336:356] = 0.66  # a taller object where the +x jaw goes down (u 338-353 at 0.68 m)
    return d


def grasp(depth_m, angle=0.0):
    return np.array([[320.0, 240.0]]), np.array([angle]), np.array([depth_m])


def test_footprints_sit_beside_the_opening_at_the_grasp_depth():
    pts, px = jaw_footprints(*grasp(0.68), G.max_width_m, INTR, G.finger_thickness_m, G.finger_breadth_m)
    assert pts.shape == (1, 2, 77, 2) and px[0] == 500.0 / 0.68
    inner = (G.max_width_m / 2) * px[0]
    u = pts[0, :, :, 0] - 320.0
    assert np.allclose(u[0].max(), -inner) and np.allclose(u[1].min(), inner)  # inner faces at +-2.5 cm
    assert np.allclose(u[1].max(), inner + G.finger_thickness_m * px[0])
    v = pts[0, 1, :, 1] - 240.0
    assert np.allclose([v.min(), v.max()], [-G.finger_breadth_m / 2 * px[0], G.finger_breadth_m / 2 * px[0]])


def test_a_grasp_on_the_bar_has_room_until_the_tips_reach_the_table():
    d, tip = scene(), G.finger_tip_beyond_m  # the table at 0.70 m
    at = 0.685 - tip  # tips at 0.685: 1.5 cm above the table
    assert jaws_free(d, *grasp(at), G.max_width_m, INTR, G)[0]
    assert jaws_free(d, *grasp(at), G.max_width_m, INTR, G, margin_m=0.01)[0]  # 1 cm clearance asked: there
    assert not jaws_free(d, *grasp(at), G.max_width_m, INTR, G, margin_m=0.02)[0]  # 2 cm: not there
    assert not jaws_free(d, *grasp(0.702 - tip), G.max_width_m, INTR, G)[0]  # tips at 0.702: 2 mm into the table
    assert jaws_free(d, *grasp(0.702 - tip), G.max_width_m, INTR, G, margin_m=-0.005)[0]  # forgiven as noise
    frac = obstructed_fractions(
        d, *grasp(0.715 - tip), G.max_width_m, INTR, G.finger_thickness_m, G.finger_breadth_m, tip
    )
    assert (frac == 1.0).all()  # tips 1.5 cm into the table: both jaws fully obstructed
    assert not jaws_free(d, *grasp(0.715 - tip), G.max_width_m, INTR, G)[0]


def test_a_neighbour_under_one_jaw_blocks_it_and_turning_the_grasp_clears_it():
    d = scene(neighbour=True)
    frac = obstructed_fractions(
        d, *grasp(0.68), G.max_width_m, INTR, G.finger_thickness_m, G.finger_breadth_m, G.finger_tip_beyond_m
    )
    assert frac[0, 0] == 0.0 and frac[0, 1] > 0.5
    assert not jaws_free(d, *grasp(0.68), G.max_width_m, INTR, G)[0]
    # along the bar the jaws stand on the bar itself (top 0.67 m, nearer than the tips): obstructed too
    assert not jaws_free(d, *grasp(0.68, np.pi / 2), G.max_width_m, INTR, G)[0]


def test_holes_count_neither_way_and_outside_the_image_is_free():
    d = scene(neighbour=True)
    d[190:290, 330:400] = 0.0  # the neighbour's pixels lost: nothing seen there
    assert jaws_free(d, *grasp(0.68), G.max_width_m, INTR, G)[0]
    d2 = scene()
    c = np.array([[2.0, 240.0]])  # the -x jaw falls outside the image
    assert jaws_free(d2, c, np.array([0.0]), np.array([0.68]), G.max_width_m, INTR, G)[0]


def test_vectorised_over_grasps():
    d = scene(neighbour=True)
    c = np.array([[320.0, 240.0], [320.0, 100.0], [320.0, 240.0]])
    ok = jaws_free(d, c, np.zeros(3), np.array([0.68, 0.68, 0.71]), G.max_width_m, INTR, G)
    assert ok.tolist() == [False, True, False]


def test_inner_margin_widens_the_footprint_toward_the_centre():
    px = 500.0 / 0.68  # pixels per metre at the grasp depth
    half = int(round(0.0235 * px))  # a bar 4.7 cm wide: 1.5 mm from each jaw's inner face
    d = np.full((480, 640), 0.70)
    d[:, 320 - half : 320 + half + 1] = 0.67
    assert jaws_free(d, *grasp(0.68), G.max_width_m, INTR, G)[0]
    assert not jaws_free(d, *grasp(0.68), G.max_width_m, INTR, G, inner_margin_m=0.003)[0]
    pts, _ = jaw_footprints(*grasp(0.68), G.max_width_m, INTR, G.finger_thickness_m, G.finger_breadth_m, 0.003)
    u = pts[0, 1, :, 0] - 320.0
    assert np.isclose(u.min(), (G.max_width_m / 2 - 0.003) * px) and np.isclose(
        u.max(), (G.max_width_m / 2 + G.finger_thickness_m) * px
    )
