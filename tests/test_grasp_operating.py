"""Operating point under gravity (SCP) and the M check against the non-linear equilibrium."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from test_grasp_fixtures import ellipsoid_contacts, paper_like_ellipsoid

from iabcli.grasp.actuators import (
    AnalyticDomeActuator,
    contact_radii_m,
    force_gains_n_per_pa,
    normal_forces_n,
    normal_stiffnesses_n_per_m,
)
from iabcli.grasp.linear_model import linear_model
from iabcli.grasp.matrix import characteristic_length_m, grasp_matrix
from iabcli.grasp.operating import GRAVITY_M_S2, gravity_wrench, nonlinear_statics, operating_point

PSI = 6894.757
P_MIN, P_MAX = 3 * PSI, 15 * PSI


@pytest.fixture(scope="module")
def paper_op():
    pts, fr, s, acts = paper_like_ellipsoid()
    return (
        pts,
        fr,
        s,
        acts,
        operating_point(pts, fr, s, "soft-finger", 0.5, None, acts, P_MIN, P_MAX, 5.0),
    )


def test_gravity_wrench_of_an_offset_centre_of_mass():
    w = gravity_wrench(2.0, [0.0, 0.01, 0.0])
    np.testing.assert_allclose(w, [0, 0, -2 * GRAVITY_M_S2, -0.01 * 2 * GRAVITY_M_S2, 0, 0])


def test_paper_like_layout_holds_a_5_kg_head_within_3_to_15_psi(paper_op):
    pts, fr, s, acts, op = paper_op
    assert op.feasible, op.reason
    assert np.all(op.pressures_pa >= P_MIN - 1e-6) and np.all(op.pressures_pa <= P_MAX + 1e-6)
    # exact (non-linearised) normal forces, in equilibrium with the weight
    np.testing.assert_allclose(op.normal_forces_n, normal_forces_n(acts, op.pressures_pa, s))
    g = grasp_matrix(pts, fr, "soft-finger")
    np.testing.assert_allclose(
        g @ op.contact_forces.reshape(-1) + gravity_wrench(5.0), 0, atol=1e-3
    )
    assert np.max(op.cone_utilisation) <= 0.8 + 1e-4
    assert op.cone_margin == pytest.approx(1 - np.max(op.cone_utilisation))
    np.testing.assert_allclose(
        op.gamma_m, 2 * 0.5 * contact_radii_m(acts, op.pressures_pa, s) / 3, rtol=1e-6
    )


def test_given_torsional_friction_is_used(paper_op):
    pts, fr, s, acts, _ = paper_op
    op = operating_point(pts, fr, s, "soft-finger", 0.5, 0.003, acts, P_MIN, P_MAX, 5.0)
    assert op.feasible
    np.testing.assert_allclose(op.gamma_m, 0.003)
    assert np.all(np.abs(op.contact_forces[:, 3]) <= 0.003 * 0.8 * op.normal_forces_n + 1e-6)


def test_contacts_only_on_the_anterior_side_cannot_hold_a_supine_head():
    # Every IAB pushes the head down (−z), the same way as gravity.
    d = np.array([[0.3, 0.2, 1.0], [-0.3, 0.2, 1.0], [0.0, -0.3, 1.0], [0.2, 0.5, 0.8]])
    pts, fr = ellipsoid_contacts(d)
    acts = [AnalyticDomeActuator()] * 4
    op = operating_point(
        pts, fr, np.full(4, 0.012), "point-with-friction", 0.5, None, acts, P_MIN, P_MAX, 5.0
    )
    assert not op.feasible
    assert "cannot balance the head weight" in op.reason
    assert "even with the limits relaxed" in op.reason


def test_too_low_a_pressure_limit_is_reported(paper_op):
    pts, fr, _s, acts, _ = paper_op
    # Far standoffs: at 1 psi the domes barely touch, so the weight cannot be carried.
    op = operating_point(
        pts, fr, np.full(8, 0.028), "soft-finger", 0.5, None, acts, 0.0, 1 * PSI, 5.0
    )
    assert not op.feasible
    assert "pressures up to" in op.reason or "cannot keep a normal force" in op.reason


def test_frictionless_operating_point_uses_normal_forces_only(paper_op):
    pts, fr, s, acts, _ = paper_op
    op = operating_point(pts, fr, s, "frictionless", 0.0, None, acts, P_MIN, P_MAX, 5.0)
    assert op.feasible
    assert op.contact_forces.shape == (8, 1)
    np.testing.assert_allclose(op.cone_utilisation, 0.0)


def test_manipulation_map_matches_finite_differences_of_the_nonlinear_equilibrium(paper_op):
    pts, fr, s, acts, op = paper_op
    p = op.pressures_pa
    g = grasp_matrix(pts, fr, "soft-finger")
    length = float(characteristic_length_m(pts))
    lm = linear_model(
        g,
        "soft-finger",
        normal_stiffnesses_n_per_m(acts, p, s),
        force_gains_n_per_pa(acts, p, s),
        contact_radii_m(acts, p, s),
        length,
    )
    ns = nonlinear_statics(
        pts, fr, s, acts, "soft-finger", op.contact_forces, lm.stiffness_diag, 5.0
    )
    u0 = ns.solve(p)
    assert np.max(np.abs(u0[:3])) < 1e-6  # the operating point is an equilibrium already
    dp = 200.0
    m_fd = np.zeros((6, 8))
    blocked = np.zeros((6, 8))
    for j in range(8):
        e = np.zeros(8)
        e[j] = dp
        m_fd[:, j] = (ns.solve(p + e, u0) - ns.solve(p - e, u0)) / (2 * dp)
        blocked[:, j] = (ns.wrench(u0, p + e) - ns.wrench(u0, p - e)) / (2 * dp)
    # (a) the exact linearisation of the same model (tangent stiffness incl. geometric terms)
    m_tangent = np.linalg.solve(ns.tangent_stiffness(u0, p), blocked)
    np.testing.assert_allclose(m_fd, m_tangent, atol=1e-5 * np.abs(m_fd).max())
    # (b) the design's M = (G K Gᵀ)⁻¹ G S omits the preload (geometric) stiffness; here it is
    # within 2 % of the full derivative, and G S is the blocked-head wrench exactly.
    np.testing.assert_allclose(blocked, lm.blocked_wrench_map, atol=1e-6 * np.abs(blocked).max())
    assert np.abs(m_fd - lm.manipulation).max() <= 0.02 * np.abs(m_fd).max()


def test_oblique_iab_axes_scale_the_normal_stiffness_consistently(paper_op):
    # IAB axes tilted 30° from the normals: the non-linear model re-casts the rays along the
    # axes; the linear model uses k_n = k_s / (n·a).
    from iabcli.grasp.analysis import normal_contact_stiffness
    from iabcli.grasp.operating import nonlinear_statics

    pts, fr, s, acts, op = paper_op
    tilt = np.radians(30.0)
    axes = np.cos(tilt) * fr[:, :, 2] + np.sin(tilt) * fr[:, :, 0]
    p = op.pressures_pa
    g = grasp_matrix(pts, fr, "soft-finger")
    length = float(characteristic_length_m(pts))
    kn = normal_contact_stiffness(normal_stiffnesses_n_per_m(acts, p, s), fr[:, :, 2], axes)
    np.testing.assert_allclose(kn, normal_stiffnesses_n_per_m(acts, p, s) / np.cos(tilt))
    lm = linear_model(
        g,
        "soft-finger",
        kn,
        force_gains_n_per_pa(acts, p, s),
        contact_radii_m(acts, p, s),
        length,
    )
    ns = nonlinear_statics(
        pts, fr, s, acts, "soft-finger", op.contact_forces, lm.stiffness_diag, 5.0, axes=axes
    )
    u0 = ns.solve(p)
    k_full = ns.tangent_stiffness(u0, p)
    # agree with G K Gᵀ up to the small geometric terms (0.3 %; without the 1/cos correction
    # the mismatch is 8 %)
    assert np.abs(k_full - lm.head_stiffness).max() <= 0.01 * np.abs(lm.head_stiffness).max()
