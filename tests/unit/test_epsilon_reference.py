"""Ferrari-Canny epsilon against an independent reference: the wrench set rebuilt from the module
docstring's definition and the hull's facets taken from ``scipy.spatial.ConvexHull(...).equations``
(unit outward normal . x + offset <= 0 inside), epsilon = min over facets of -offset when the
origin is strictly inside, else 0. The grasps are off-centre, so the hull's facets lie at different
distances from the origin (the cube reference at face centres pins only the torsion bound, where
they are all equal) and only the smallest is the radius of the largest ball inside."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from benchbin.grasping import wrench
from benchbin.grasping.wrench import (
    MetricConfig,
    axis_in_cones,
    epsilon,
    epsilon_of_wrenches,
    grasp_wrenches,
    tangent_basis,
)


def _reference_wrenches(p, n, mu, cfg):
    """(c * (k + 2), 6) wrenches of one grasp, from the docstring: cone edges n + mu (cos t t1 +
    sin t t2), torques p x f times the torque scaling; soft fingers add (0, +-pi r^2 mu n x scaling)."""
    rows = []
    for pi, ni in zip(p, n):
        t1, t2 = tangent_basis(ni)
        for t in 2 * np.pi * np.arange(cfg.cone_edges) / cfg.cone_edges:
            f = ni + mu * (np.cos(t) * t1 + np.sin(t) * t2)
            rows.append(np.concatenate([f, np.cross(pi, f) * cfg.torque_scaling]))
    if cfg.soft_fingers:
        torsion = np.pi * cfg.contact_radius_m**2 * mu * cfg.torque_scaling
        for sign in (1.0, -1.0):
            rows += [np.concatenate([np.zeros(3), sign * torsion * ni]) for ni in n]
    return np.array(rows)


def _facet_distances(w):
    """-offset of every facet of the hull of ``w`` (positive: the origin is on the inner side)."""
    return -ConvexHull(w).equations[:, -1]


def _reference_epsilon(w):
    d = _facet_distances(w)
    return float(d.min()) if d.min() > 0 else 0.0


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _off_centre_grasps(rng, count):
    """Two-contact grasps on a 4 x 3 x 6 cm box's opposite x faces, the contacts shifted off the
    centre in y and z (and a little off each other), inward normals tilted a little: the line
    between the contacts stays well inside both friction cones (mu >= 0.4)."""
    out = []
    for _ in range(count):
        y = rng.uniform(-0.012, 0.012) + rng.uniform(-0.002, 0.002, 2)
        z = rng.uniform(-0.025, 0.025) + rng.uniform(-0.002, 0.002, 2)
        p = np.array([[-0.02, y[0], z[0]], [0.02, y[1], z[1]]])
        tilt = rng.normal(0, 0.03, (2, 3))
        n = np.array([_unit(np.array([1.0, 0, 0]) + tilt[0]), _unit(np.array([-1.0, 0, 0]) + tilt[1])])
        out.append((p, n))
    return out


@pytest.mark.parametrize(
    "cfg",
    [
        MetricConfig(),
        MetricConfig(torque_scaling=50),
        MetricConfig(cone_edges=6, contact_radius_m=0.01, torque_scaling=200),
        MetricConfig(cone_edges=5, torque_scaling=200),  # odd: n - mu t is not the cone n + mu t turned
    ],
    ids=["defaults", "scale50", "edges6", "edges5"],
)
def test_epsilon_of_off_centre_grasps_is_the_smallest_facet_distance(cfg):
    rng = np.random.default_rng(11)
    grasps = _off_centre_grasps(rng, 6)
    mus = rng.uniform(0.4, 0.9, len(grasps))
    P = np.array([p for p, _ in grasps])
    N = np.array([n for _, n in grasps])
    got = epsilon(P, N, mus, cfg)
    for i, ((p, n), mu) in enumerate(zip(grasps, mus)):
        u = _unit(p[1] - p[0])
        assert min(u @ n[0], -u @ n[1]) > np.cos(np.arctan(mu)) + 0.01  # inside both cones
        w = _reference_wrenches(p, n, mu, cfg)
        # the project's wrench set is the reference's, row for row up to order
        mine = grasp_wrenches(p[None], n[None], np.array([mu]), cfg)[0]
        assert np.allclose(np.sort(mine, axis=0), np.sort(w, axis=0), atol=1e-12)
        d = _facet_distances(w)
        assert d.min() > 0  # force closure: the origin is inside
        assert d.max() > 1.003 * d.min()  # the facets' distances differ: min and max are told apart
        assert got[i] == pytest.approx(_reference_epsilon(w), rel=1e-9, abs=1e-12)
        assert epsilon_of_wrenches(w) == pytest.approx(d.min(), rel=1e-9, abs=1e-12)


def test_epsilon_of_random_wrench_sets_is_the_smallest_facet_distance():
    """Random 6-D point clouds with the origin inside (anisotropic, shifted, so the facet distances
    differ widely) and clouds shifted until it is outside (epsilon 0)."""
    rng = np.random.default_rng(5)
    inside = outside = 0
    for k in range(12):
        w = rng.normal(0, 1, (40, 6)) * rng.uniform(0.2, 3.0, 6) + rng.normal(0, 0.3, 6)
        if k % 3 == 2:
            w = w + 10.0 * _unit(rng.normal(size=6))  # origin well outside the cloud
        d = _facet_distances(w)
        ref = _reference_epsilon(w)
        got = epsilon_of_wrenches(w)
        if d.min() > 0:
            inside += 1
            assert d.max() > 2 * d.min()
            assert got == pytest.approx(ref, rel=1e-9) and got == pytest.approx(d.min(), rel=1e-9)
        else:
            outside += 1
            assert got == 0.0 and ref == 0.0
    assert inside >= 6 and outside >= 4


def test_epsilon_of_a_known_box_hull_is_its_nearest_face():
    """A hand-computable hull: the 6-D box [-a_i, b_i] (its 64 corners) has facets at distances
    a_i and b_i from the origin, so epsilon is the smallest of them; shifted past a face, 0."""
    lo = np.array([0.3, 1.0, 2.0, 0.7, 1.5, 4.0])
    hi = np.array([0.9, 0.5, 3.0, 2.0, 1.1, 0.8])
    corners = np.array(np.meshgrid(*[[-a, b] for a, b in zip(lo, hi)], indexing="ij")).reshape(6, -1).T
    assert epsilon_of_wrenches(corners) == pytest.approx(0.3, rel=1e-9)
    assert epsilon_of_wrenches(corners + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5])) == pytest.approx(0.3, rel=1e-9)
    assert epsilon_of_wrenches(corners - np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.79])) == pytest.approx(0.01, rel=1e-6)
    assert epsilon_of_wrenches(corners + np.array([0.31, 0.0, 0.0, 0.0, 0.0, 0.0])) == 0.0


@pytest.mark.parametrize("soft", [True, False], ids=["soft", "hard"])
def test_epsilon_of_off_centre_multi_contact_grasps_is_the_smallest_facet_distance(soft):
    """Four contacts, one on each side face of the box, shifted off-centre: no torsion bottleneck,
    so the facet distances differ several-fold (two-contact hulls differ by a few per cent)."""
    rng = np.random.default_rng(23)
    cfg = MetricConfig(torque_scaling=50, soft_fingers=soft)
    faces = [
        ([-0.02, 0, 0], [1.0, 0, 0]),
        ([0.02, 0, 0], [-1.0, 0, 0]),
        ([0, -0.015, 0], [0, 1.0, 0]),
        ([0, 0.015, 0], [0, -1.0, 0]),
    ]
    P, N = [], []
    for _ in range(5):
        p, n = [], []
        for q, m in faces:
            q, m = np.array(q), np.array(m)
            free = np.abs(m) < 0.5  # the face's in-plane coordinates
            q = q + free * rng.uniform(-0.01, 0.01, 3)
            p.append(q)
            n.append(_unit(m + rng.normal(0, 0.05, 3)))
        P.append(p)
        N.append(n)
    P, N = np.array(P), np.array(N)
    mus = rng.uniform(0.3, 0.8, len(P))
    got = epsilon(P, N, mus, cfg)
    closed = 0
    for i in range(len(P)):
        w = _reference_wrenches(P[i], N[i], mus[i], cfg)
        d = _facet_distances(w)
        if d.min() > 0:
            closed += 1
            assert d.max() > 1.5 * d.min()
            assert got[i] == pytest.approx(d.min(), rel=1e-9)
        else:  # the origin outside the hull: no ball fits
            assert got[i] == 0.0
    assert closed >= 3


def test_tangent_basis_is_orthonormal_for_every_normal_direction():
    """t1, t2 and n are a right-handed orthonormal frame for normals all over the sphere,
    including those along the axes and the diagonals (where a fixed reference vector can be
    parallel to n)."""
    rng = np.random.default_rng(2)
    axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 0], [0, 1, 1], [1, 1, 1], [0.9, 0.1, 0.0]]
    n = np.array([_unit(v) for v in axes] + [_unit(v) for v in rng.normal(size=(200, 3))])
    n = np.concatenate([n, -n])
    t1, t2 = tangent_basis(n)
    for a, b in ((t1, n), (t2, n), (t1, t2)):
        np.testing.assert_allclose(np.einsum("ij,ij->i", a, b), 0.0, atol=1e-12)
    for t in (t1, t2):
        np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-12)


def test_a_non_finite_grasp_scores_zero_and_leaves_the_others_as_they_are():
    """A batch with a NaN contact: that grasp's epsilon is 0, every other grasp's is its reference
    (the smallest facet distance of its own wrench set)."""
    rng = np.random.default_rng(13)
    cfg = MetricConfig()
    grasps = _off_centre_grasps(rng, 4)
    P = np.array([p for p, _ in grasps])
    N = np.array([n for _, n in grasps])
    P[2, 1, 0] = np.nan
    mus = np.full(len(P), 0.6)
    got = epsilon(P, N, mus, cfg)
    assert got[2] == 0.0
    for i in (0, 1, 3):
        want = _reference_epsilon(_reference_wrenches(P[i], N[i], mus[i], cfg))
        assert want > 0 and got[i] == pytest.approx(want, rel=1e-9)


def test_without_scipys_private_qhull_the_convex_hull_path_gives_the_same_epsilon(monkeypatch):
    """The fallback for a scipy without ``scipy.spatial._qhull._Qhull`` (ConvexHull's equations)
    gives the reference epsilon, inside and outside."""
    monkeypatch.setattr(wrench, "_Qhull", None)
    lo = np.array([0.3, 1.0, 2.0, 0.7, 1.5, 4.0])
    hi = np.array([0.9, 0.5, 3.0, 2.0, 1.1, 0.8])
    corners = np.array(np.meshgrid(*[[-a, b] for a, b in zip(lo, hi)], indexing="ij")).reshape(6, -1).T
    assert epsilon_of_wrenches(corners) == pytest.approx(0.3, rel=1e-9)
    assert epsilon_of_wrenches(corners - np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.79])) == pytest.approx(0.01, rel=1e-6)
    assert epsilon_of_wrenches(corners + np.array([0.31, 0.0, 0.0, 0.0, 0.0, 0.0])) == 0.0
    rng = np.random.default_rng(11)
    (p, n), mu = _off_centre_grasps(rng, 1)[0], 0.7
    want = _reference_epsilon(_reference_wrenches(p, n, mu, MetricConfig()))
    assert epsilon(p[None], n[None], np.array([mu]), MetricConfig())[0] == pytest.approx(want, rel=1e-9)


def _box_corners():
    lo = np.array([0.3, 1.0, 2.0, 0.7, 1.5, 4.0])
    hi = np.array([0.9, 0.5, 3.0, 2.0, 1.1, 0.8])
    return lo, hi, np.array(np.meshgrid(*[[-a, b] for a, b in zip(lo, hi)], indexing="ij")).reshape(6, -1).T


def test_a_nearly_degenerate_full_rank_set_is_joggled_to_its_nearest_face():
    """The 6-D box's corners plus 30 points on each of its 12 faces, each moved by ~1e-12: Qhull
    without premerging gives up on the (nearly) coplanar points, the set spans 6 dimensions, and the
    joggled hull still finds the nearest face at 0.3 (the box's closed form)."""
    lo, hi, corners = _box_corners()
    rng = np.random.default_rng(0)
    pts = [corners]
    for k in range(6):
        for val in (-lo[k], hi[k]):
            p = rng.uniform(-lo, hi, (30, 6))
            p[:, k] = val
            pts.append(p + rng.normal(0, 1e-12, p.shape))
    w = np.concatenate(pts)
    assert epsilon_of_wrenches(w) == pytest.approx(0.3, rel=1e-6)


def test_wrenches_spanning_fewer_than_six_dimensions_give_zero():
    """No 6-D ball fits in a hull that lies in a 5-D subspace, however large it is there."""
    rng = np.random.default_rng(1)
    basis = np.linalg.qr(rng.normal(size=(6, 5)))[0]  # an orthonormal 5-D subspace
    w = rng.normal(0, 1, (60, 5)) @ basis.T
    assert np.linalg.matrix_rank(w) == 5
    assert epsilon_of_wrenches(w) == 0.0
    assert epsilon_of_wrenches(np.concatenate([w, -w])) == 0.0


def test_axis_in_cones_is_the_angle_between_the_contact_line_and_each_normal():
    """The closed form: the line between the contacts lies in contact i's cone when its angle to
    the inward normal is at most arctan(mu); vectorised over any leading shape."""
    rng = np.random.default_rng(4)
    shape = (3, 50)
    p1 = rng.normal(0, 0.02, shape + (3,))
    p2 = p1 + np.array([0.05, 0.0, 0.0]) + rng.normal(0, 0.01, shape + (3,))
    n1 = np.array([1.0, 0, 0]) + rng.normal(0, 0.5, shape + (3,))
    n1 /= np.linalg.norm(n1, axis=-1, keepdims=True)
    n2 = np.array([-1.0, 0, 0]) + rng.normal(0, 0.5, shape + (3,))
    n2 /= np.linalg.norm(n2, axis=-1, keepdims=True)
    mu = rng.uniform(0.1, 1.2, shape)
    line = (p2 - p1) / np.linalg.norm(p2 - p1, axis=-1, keepdims=True)
    a1 = np.arccos(np.clip(np.sum(line * n1, axis=-1), -1, 1))
    a2 = np.arccos(np.clip(np.sum(-line * n2, axis=-1), -1, 1))
    want = (a1 <= np.arctan(mu)) & (a2 <= np.arctan(mu))
    got = axis_in_cones(p1, n1, p2, n2, mu)
    assert got.shape == shape and 0.2 < want.mean() < 0.8
    assert np.array_equal(got, want)
    flat = axis_in_cones(p1[0], n1[0], p2[0], n2[0], mu[0])
    assert np.array_equal(flat, want[0])
    assert not axis_in_cones(p1[0, :1], n1[0, :1], p1[0, :1], n2[0, :1], mu[0, :1]).any()  # one point: no line
