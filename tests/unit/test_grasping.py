import json

import numpy as np
import pytest
import trimesh

from benchbin.grasping.contacts import ContactConfig, jaw_contacts
from benchbin.grasping.raycast import Raycaster
from benchbin.grasping.robust import QualityConfig, UncertaintyConfig, grasp_quality
from benchbin.protocol.defaults import overlay

from benchbin.grasping.wrench import MetricConfig, epsilon
from benchbin.transforms import random_quat, quat_to_matrix

V1_FRICTION = overlay(1)["quality"]["uncertainty"]  # the draws of protocol version 1

ZERO = UncertaintyConfig(
    gripper_translation_sigma_m=0,
    gripper_rotation_sigma_rad=0,
    object_translation_sigma_m=0,
    object_rotation_sigma_rad=0,
    friction_sigma=0,
    samples=3,
)


def _q(mesh, center, axis, mu, cfg=None, seed=0, width=0.05, approach=None):
    cfg = cfg or QualityConfig()
    return grasp_quality(
        Raycaster(mesh),
        [center],
        [axis],
        width,
        mu,
        cfg,
        np.random.default_rng(seed),
        None if approach is None else [approach],
    )


def test_cube_values_match_the_reference_prototype():
    """CALIBRATION.md: a 4 cm cube at opposite face centres, torque scale 50, torsion r = 5 mm."""
    cfg = MetricConfig(torque_scaling=50)
    P = np.array([[[-0.02, 0, 0], [0.02, 0, 0]]])
    N = np.array([[[1.0, 0, 0], [-1.0, 0, 0]]])
    expected = {0.1: 3.9e-4, 0.3: 1.18e-3, 0.5: 1.96e-3, 0.8: 3.14e-3, 1.0: 3.93e-3}
    for mu, e in expected.items():
        assert epsilon(P, N, np.array([mu]), cfg)[0] == pytest.approx(e, rel=0.01)
    c = np.cos(np.pi / 4)
    assert epsilon(P, np.array([[[c, c, 0], [-c, c, 0]]]), np.array([0.5]), cfg)[0] == 0.0
    no_soft = MetricConfig(torque_scaling=50, soft_fingers=False)
    assert epsilon(P, N, np.array([0.5]), no_soft)[0] == 0.0  # torsion is what closes a 2-contact grasp


@pytest.mark.parametrize(
    "mesh",
    [trimesh.creation.icosphere(subdivisions=4, radius=0.02), trimesh.creation.box(extents=[0.04, 0.03, 0.06])],
    ids=["sphere", "box"],
)
def test_epsilon_positive_and_grows_with_friction(mesh):
    vals = [_q(mesh, [0, 0, 0], [1, 0, 0], mu).epsilon[0] for mu in (0.2, 0.5, 0.8)]
    assert vals[0] > 0 and vals[0] < vals[1] < vals[2]
    assert _q(mesh, [0, 0, 0], [1, 0, 0], 0.0).epsilon[0] == 0.0


def _prism(profile, depth):
    """A closed prism: the 2-D convex polygon ``profile`` (x, y) extruded along z by ``depth``."""
    n = len(profile)
    v = np.array([[x, y, z] for z in (-depth / 2, depth / 2) for x, y in profile])
    faces = [[0, i + 1, i] for i in range(1, n - 1)] + [[n, n + i, n + i + 1] for i in range(1, n - 1)]
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, j, n + j], [i, n + j, n + i]]
    m = trimesh.Trimesh(v, faces, process=True)
    m.fix_normals()
    return m


def test_contacts_outside_the_cones_give_zero():
    # a flat wedge: the jaws close on faces at 63 degrees to the axis, far outside the mu = 0.5
    # cone (26.6 degrees) even with friction and pose perturbed
    wedge = _prism([(-0.02, 0.0), (0.02, 0.0), (0.0, 0.01)], 0.03)
    assert wedge.is_watertight
    q = _q(wedge, [0, 0.004, 0], [1, 0, 0], 0.5)
    assert q.contacts.found[0]
    assert abs(q.contacts.normals[0, 0] @ np.array([1.0, 0, 0])) < np.cos(np.arctan(0.5))
    assert q.epsilon[0] == 0.0 and q.robust_epsilon[0] == 0.0
    # the same jaws on a box (faces square to the axis) are fine
    assert (
        _q(
            _prism([(-0.02, 0.0), (0.02, 0.0), (0.02, 0.035), (-0.02, 0.035)], 0.03), [0, 0.004, 0], [1, 0, 0], 0.5
        ).epsilon[0]
        > 0
    )


def test_invariant_to_moving_object_and_grasp_together():
    """The grasp is a gripper pose (centre, axis, approach): moving it with the object changes nothing.
    Exactly for epsilon; in distribution for robust epsilon (the pose perturbations are isotropic;
    the friction draws, which no frame enters, are left out so the pose's part shows)."""
    mesh = trimesh.creation.capsule(height=0.04, radius=0.015)
    cfg = QualityConfig(uncertainty=UncertaintyConfig(samples=400, friction_sigma=0))
    base = _q(mesh, [0.002, 0.001, 0.004], [1, 0.1, 0], 0.5, cfg, seed=3, approach=[0, 0, -1])
    rng = np.random.default_rng(1)
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(random_quat(rng))
    # the metric takes torques about the mesh origin (its centre of mass): rotate about it
    moved = mesh.copy()
    moved.apply_transform(T)
    c = T[:3, :3] @ np.array([0.002, 0.001, 0.004])
    a = T[:3, :3] @ np.array([1, 0.1, 0])
    other = _q(moved, c, a, 0.5, cfg, seed=4, approach=T[:3, :3] @ np.array([0, 0, -1.0]))
    assert other.epsilon[0] == pytest.approx(base.epsilon[0], rel=1e-3)
    assert other.robust_epsilon[0] == pytest.approx(base.robust_epsilon[0], rel=0.1)


def test_zero_sigmas_give_the_deterministic_value():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.02)
    q = _q(mesh, [0, 0, 0.003], [1, 0, 0], 0.6, QualityConfig(uncertainty=ZERO))
    assert q.robust_epsilon[0] == pytest.approx(q.epsilon[0], rel=1e-9) and q.epsilon[0] > 0


def test_miss_and_one_jaw_give_zero():
    mesh = trimesh.creation.box(extents=[0.03, 0.03, 0.03])
    q = _q(mesh, [0.2, 0, 0], [1, 0, 0], 0.5)
    assert not q.contacts.found[0] and q.epsilon[0] == 0 and q.robust_epsilon[0] == 0
    assert np.isinf(q.contacts.travel[0]).all()
    wide = trimesh.creation.box(extents=[0.08, 0.03, 0.03])  # wider than the opening: jaws start inside
    c = jaw_contacts(Raycaster(wide), [[0, 0, 0]], [[1, 0, 0]], 0.05, ContactConfig())
    assert c.back_face[0]


def test_open_mesh_still_gets_contacts():
    tube = trimesh.creation.cylinder(radius=0.02, height=0.05)
    tube.update_faces(np.abs(tube.face_normals[:, 2]) < 0.9)
    assert not tube.is_watertight
    q = _q(tube, [0, 0, 0], [1, 0, 0], 0.5)
    assert q.contacts.found[0] and q.epsilon[0] > 0
    # normals point into the object
    assert q.contacts.normals[0, 0, 0] > 0.9 and q.contacts.normals[0, 1, 0] < -0.9


def test_score_cli(cli, tmp_path):
    trimesh.creation.box(extents=[0.04, 0.04, 0.04]).export(tmp_path / "cube.stl")
    code, out, err = cli("grasps", "score", tmp_path / "cube.stl", "--center", 0, 0, 0, "--axis", 1, 0, 0, "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["epsilon"] > 0.002 and res["robust_epsilon"] > 0 and len(res["contacts"]) == 2
    assert res["contacts"][0]["point"][0] == pytest.approx(-0.02, abs=1e-6)
    code, out, err = cli("grasps", "score", tmp_path / "cube.stl", "--center", 0.3, 0, 0, "--axis", 1, 0, 0, "--json")
    res = json.loads(out)
    assert code == 0 and res["contacts"] == [] and res["epsilon"] == 0 and "miss" in res["reason"]
    for bad, words in [
        (["--width", "0.08"], "gripper"),
        (["--friction", "2"], "friction"),
        (["--center", "nan", "0", "0"], "finite"),
    ]:
        args = ["grasps", "score", tmp_path / "cube.stl", "--center", 0, 0, 0, "--axis", 1, 0, 0, *bad]
        code, out, err = cli(*args)
        assert code == 2 and words in err
    code, out, err = cli("grasps", "score", tmp_path / "cube.stl", "--center", 0, 0, 0, "--axis", 0, 0, 0)
    assert code == 2 and "zero-length" in err


def test_friction_draws_are_dex_nets_variance_clipped_at_zero():
    """The supplement's variance 0.1, drawn as dex-net's ParamsGaussianRV draws it (the config's
    0.1 is a covariance; max(draw, 0), no upper bound); the rule of before stays one setting away."""
    from benchbin.grasping.robust import sample_friction

    u = UncertaintyConfig()
    assert u.friction_sigma == pytest.approx(np.sqrt(0.1)) and u.friction_draw == "clip"
    rng = np.random.default_rng(0)
    d = sample_friction(rng, 0.5, u.friction_sigma, 200_000, u.friction_draw)
    assert d.min() == 0.0 and d.max() > 1.0
    assert (d == 0).mean() == pytest.approx(0.057, abs=0.003)  # P(N(0.5, 0.316) < 0)
    assert np.percentile(d, 75) == pytest.approx(0.5 + 0.6745 * np.sqrt(0.1), abs=0.005)  # untouched above 0
    old = sample_friction(rng, 0.5, 0.1, 200_000, "truncate")
    assert 0 < old.min() and old.max() < 1 and old.std() == pytest.approx(0.1, abs=0.003)
    assert sample_friction(rng, -0.2, 0.0, 3, "clip").tolist() == [0.0, 0.0, 0.0]


def test_robust_epsilon_of_a_face_grasp_follows_the_mean_friction_draw():
    """On a box's opposite faces epsilon is proportional to mu, so robust epsilon (pose fixed) is
    epsilon(mu) x E[draw] / mu: E[max(N(mu, 0.316), 0)] now, the mean of N(mu, 0.1) truncated to
    [0, 1] before. At mu = 0.05 the clipped draws give three times epsilon, the old ones twice."""
    from math import erf, exp, pi, sqrt

    def phi(x):
        return exp(-x * x / 2) / sqrt(2 * pi)

    def cdf(x):
        return 0.5 * (1 + erf(x / sqrt(2)))

    def clipped_mean(m, s):
        return m * cdf(m / s) + s * phi(m / s)

    def truncated_mean(m, s):
        a, b = -m / s, (1 - m) / s
        return m + s * (phi(a) - phi(b)) / (cdf(b) - cdf(a))

    box = trimesh.creation.box(extents=[0.04, 0.03, 0.06])
    pose = dict(
        gripper_translation_sigma_m=0,
        gripper_rotation_sigma_rad=0,
        object_translation_sigma_m=0,
        object_rotation_sigma_rad=0,
        samples=400,
    )
    new = QualityConfig(uncertainty=UncertaintyConfig(**pose))
    old = QualityConfig(uncertainty=UncertaintyConfig(**pose, **V1_FRICTION))
    for mu in (0.05, 0.5, 0.9):
        q_new, q_old = (_q(box, [0, 0, 0], [1, 0, 0], mu, c) for c in (new, old))
        slope = q_new.epsilon[0] / mu
        assert q_new.robust_epsilon[0] == pytest.approx(slope * clipped_mean(mu, np.sqrt(0.1)), rel=0.08), mu
        assert q_old.robust_epsilon[0] == pytest.approx(slope * truncated_mean(mu, 0.1), rel=0.05), mu
    assert q_new.epsilon[0] == q_old.epsilon[0]  # the unperturbed value takes mu itself


def test_the_friction_draws_are_in_the_dump_whatever_their_rule():
    """Every setting is in the dump (the resolved protocol hashes them all): version 1's draws
    (sigma 0.1, truncate) and version 2's (sigma 0.316, clip) dump differently."""
    old = UncertaintyConfig(**V1_FRICTION).model_dump()
    assert old["friction_draw"] == "truncate" and old["friction_sigma"] == 0.1
    assert UncertaintyConfig().model_dump()["friction_draw"] == "clip"
