"""Does a parallel-jaw grasp hold its object's weight? A wrench-resistance test (optional model).

The paper's model accepts a grasp when its robust Ferrari-Canny epsilon exceeds delta: whether the
contacts resist *every* small disturbance wrench relative to the grip. That refuses low-friction
grasps a robot lifts (README, "Fidelity": 20 N jaws hold a 50 g box at mu = 0.1). This test asks the
question a lift asks instead, as Dex-Net's wrench-resistance metric does for a target wrench: can the
two contacts, squeezed with the gripper's force ``F`` (``gripper.force_n``), supply forces inside
their friction cones and torsional friction that cancel the object's load, its weight plus the lift's
acceleration, ``m (g + a)`` along gravity, with no net torque about the centre of mass?

A jaw's contact is a patch: the pad rays (``contacts.pad_grid`` squared) that touch within
``patch_tol_m`` of its first touch, ``resistance.patch_tol_m`` = 1 mm here (a rubber pad pressed on
a face; the epsilon model's 0.2 mm makes a pad 0.01 rad off a flat face touch at one corner). Each
point's force is a non-negative combination of its cone's ``cone_edges`` edges
``n + mu (cos t t1 + sin t t2)``; the patch adds a torsional moment ``tau n`` with
``|tau| <= (2/3) mu r N`` (uniform pressure on a disc of radius r = ``metric.contact_radius_m``
under the patch's normal force N: a single-point patch on a curved face still has one). The drive
squeezes: the jaws' force components along their closing directions sum to ``2 F`` and are shared
as the load needs (one drive and geared fingers hold the fingers' positions against an axial
load), each jaw's normal force at most ``2 F``. A linear feasibility problem (HiGHS through scipy)
per contact set. The polygonal cone lies inside the circular one, so the test is conservative.

``robust`` form (``quality.resistance``): the fraction of the model's Monte-Carlo samples (the same
perturbed contacts and frictions as robust epsilon; gravity's direction taken in the unperturbed
object frame) whose contacts hold the load; accepted above ``threshold``.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.optimize import linprog

from .wrench import tangent_basis

G = 9.81


class ResistanceConfig(BaseModel):
    """``quality.resistance``: judge grasps by whether they hold the load, not by robust epsilon."""

    model_config = ConfigDict(extra="forbid")
    threshold: float = Field(
        0.5, ge=0, lt=1, description="accept when more than this fraction of the Monte-Carlo samples hold the load"
    )
    accel_m_s2: float = Field(
        5.0, ge=0, description="the lift's acceleration added to gravity (the pybullet arm's arm_accel_m_s2 default)"
    )
    torsion: bool = Field(True, description="torsional friction of each contact patch, up to (2/3) mu r N")
    patch_tol_m: float = Field(
        0.001, ge=0, description="pad rays this close to a jaw's first touch share its patch (the pad's compliance)"
    )


def holds_load(
    points: np.ndarray,
    normals: np.ndarray,
    in_patch: np.ndarray,
    mu: np.ndarray,
    load: np.ndarray,
    com: np.ndarray,
    axis: np.ndarray,
    force_n: float,
    cone_edges: int,
    radius_m: float,
) -> np.ndarray:
    """(b,) bool: can each grasp's two contact patches cancel ``load`` (3,), the force on the object
    in its frame, with no net torque about ``com`` (3,)? A patch is its jaw's pad rays that touch
    (points and unit inward normals (b, 2, k, 3), membership (b, 2, k)); jaw 0 closes along
    ``axis`` (b, 3), jaw 1 against it. The drive squeezes with ``force_n`` per jaw: the jaws' forces
    along their closing directions sum to 2 ``force_n`` (shared between the jaws as the load needs:
    one drive, geared fingers), each point's force inside its friction cone, each patch's torsional
    moment at most (2/3) mu r times its normal force."""
    b = points.shape[0]
    theta = 2 * np.pi * np.arange(cone_edges) / cone_edges
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    out = np.zeros(b, dtype=bool)
    gamma_r = (2.0 / 3.0) * radius_m
    for i in range(b):
        m = float(mu[i])
        cols_f, cols_t, jaw, push = [], [], [], []
        for j, sign in enumerate((1.0, -1.0)):
            idx = np.flatnonzero(in_patch[i, j])
            if idx.size == 0 or not np.isfinite(points[i, j, idx]).all():
                break
            n = normals[i, j, idx]  # (r, 3)
            t1, t2 = tangent_basis(n)
            f = n[:, None, :] + m * (cos_t[None, :, None] * t1[:, None, :] + sin_t[None, :, None] * t2[:, None, :])
            f = f.reshape(-1, 3)  # (r * edges, 3), normal component 1
            cols_f.append(f)
            cols_t.append(np.cross(np.repeat(points[i, j, idx] - com, cone_edges, axis=0), f))
            jaw.append(np.full(len(f), j))
            push.append(f @ (sign * axis[i] / np.linalg.norm(axis[i])))
        else:
            f, tq, jaw, push = (np.concatenate(x) for x in (cols_f, cols_t, jaw, push))
            n_a = len(f)
            n_jaw = np.stack([normals[i, j][in_patch[i, j]].mean(axis=0) for j in range(2)])
            n_jaw /= np.linalg.norm(n_jaw, axis=1, keepdims=True)
            a_eq = np.zeros((7, n_a + 2))
            a_eq[0:3, :n_a] = f.T
            a_eq[3:6, :n_a] = tq.T
            a_eq[3:6, n_a] = n_jaw[0]
            a_eq[3:6, n_a + 1] = n_jaw[1]
            a_eq[6, :n_a] = push
            b_eq = np.concatenate([-load, np.zeros(3), [2.0 * force_n]])
            # |tau_j| <= gamma N_j and N_j <= 2 F (a face parallel to the axis takes no unbounded force)
            a_ub = np.zeros((6, n_a + 2))
            for j in range(2):
                on = (jaw == j).astype(float)
                a_ub[2 * j, :n_a], a_ub[2 * j, n_a + j] = -gamma_r * m * on, 1.0
                a_ub[2 * j + 1, :n_a], a_ub[2 * j + 1, n_a + j] = -gamma_r * m * on, -1.0
                a_ub[4 + j, :n_a] = on
            b_ub = np.array([0.0, 0.0, 0.0, 0.0, 2.0 * force_n, 2.0 * force_n])
            bounds = [(0, None)] * n_a + [(None, None)] * 2
            res = linprog(np.zeros(n_a + 2), A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
            out[i] = res.status == 0
    return out


def load_in_frame(mass_kg: float, accel_m_s2: float, world_R_obj: np.ndarray) -> np.ndarray:
    """The object's load (weight plus the lift's inertia) in its own frame, newtons."""
    return world_R_obj.T @ np.array([0.0, 0.0, -mass_kg * (G + accel_m_s2)])
