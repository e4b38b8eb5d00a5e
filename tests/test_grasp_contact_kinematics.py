"""Montana's contact equations against closed forms and rigid-body motion of two spheres."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from iabcli.grasp.contact_kinematics import (
    contact_rates,
    plane_forms,
    r_psi,
    rolling_speed_ratio,
    sphere_chart,
    sphere_forms,
    surface_forms,
)


def test_r_psi_is_a_symmetric_involution():
    r = r_psi(0.7)
    np.testing.assert_allclose(r, r.T)
    np.testing.assert_allclose(r @ r, np.eye(2), atol=1e-15)


def test_numerical_forms_of_the_sphere_chart_match_the_closed_form():
    num = surface_forms(sphere_chart(0.05), 0.4, 0.3)
    ref = sphere_forms(0.05, 0.4, 0.3)
    np.testing.assert_allclose(num.metric, ref.metric, rtol=1e-8)
    np.testing.assert_allclose(num.curvature, ref.curvature, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(num.torsion, ref.torsion, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(num.frame, ref.frame, atol=1e-9)


@pytest.mark.parametrize("ra, rb", [(0.09, 0.03), (0.05, 0.05), (np.inf, 0.02)])
def test_pure_rolling_speeds_match_the_closed_form(ra, rb):
    a = plane_forms(0.0, 0.0) if np.isinf(ra) else sphere_forms(ra, 0.2, 0.1)
    b = sphere_forms(rb, -0.3, 0.4)
    w = np.array([0.3, -0.4, 0.0])
    rates = contact_rates(a, b, 0.6, np.zeros(3), w)
    expected = rolling_speed_ratio(ra, rb) * np.linalg.norm(w)
    assert np.linalg.norm(rates.arc_rate_a) == pytest.approx(expected, rel=1e-12)
    assert np.linalg.norm(rates.arc_rate_b) == pytest.approx(expected, rel=1e-12)


def test_pure_sliding_on_a_plane_keeps_the_sphere_contact_point():
    a = plane_forms(0.0, 0.0)
    b = sphere_forms(0.02, 0.1, 0.2)
    rates = contact_rates(a, b, 0.3, np.array([0.01, -0.02, 0.0]), np.zeros(3))
    np.testing.assert_allclose(rates.arc_rate_b, 0, atol=1e-15)
    np.testing.assert_allclose(rates.arc_rate_a, [0.01, -0.02], atol=1e-15)


def _contact_coordinates(ra, rb, centre_b, rot_b):
    """Exact contact coordinates (u_A, v_A, u_B, v_B, ψ) of sphere B (centre, orientation) on
    the fixed sphere A at the origin, in the charts of sphere_chart."""
    d = centre_b / np.linalg.norm(centre_b)
    ua, va = np.arctan2(d[1], d[0]), np.arcsin(d[2])
    db = rot_b.T @ (-d)  # B's contact direction in B's body frame
    ub, vb = np.arctan2(db[1], db[0]), np.arcsin(db[2])
    fa = sphere_forms(ra, ua, va).frame
    fb = rot_b @ sphere_forms(rb, ub, vb).frame
    # x_B = cos ψ x_A − sin ψ y_A
    psi = np.arctan2(-fb[:, 0] @ fa[:, 1], fb[:, 0] @ fa[:, 0])
    return np.array([ua, va, ub, vb, psi])


def test_contact_rates_match_rigid_motion_of_two_spheres():
    """Second method: move sphere B rigidly with a twist and differentiate the exact contact
    coordinates numerically; Montana's equations must predict every rate, including ψ̇."""
    ra, rb = 0.09, 0.03
    rng = np.random.default_rng(15)
    for _ in range(3):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        centre = (ra + rb) * d
        rot = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
        eta0 = _contact_coordinates(ra, rb, centre, rot)
        fa = sphere_forms(ra, eta0[0], eta0[1])
        fb = sphere_forms(rb, eta0[2], eta0[3])
        # twist in A's contact frame, tangential sliding only (v_z = 0)
        v_loc = np.array([*rng.normal(scale=0.01, size=2), 0.0])
        w_loc = rng.normal(scale=0.5, size=3)
        v, w = fa.frame @ v_loc, fa.frame @ w_loc
        p = ra * d  # contact point (world)

        def pose(t, w=w, rot=rot, p=p, v=v, centre=centre):  # bound now: used this iteration
            r_t = Rotation.from_rotvec(w * t).as_matrix() @ rot
            # exact rigid motion with twist (v, ω) at the contact: the material point at p
            # translates with v while B rotates about it
            c_t = (p + v * t) + Rotation.from_rotvec(w * t).as_matrix() @ (centre - p)
            return c_t, r_t

        h = 1e-6
        e1 = _contact_coordinates(ra, rb, *pose(h))
        e0 = _contact_coordinates(ra, rb, *pose(-h))
        diff = (e1 - e0) / (2 * h)
        diff[4] = (np.angle(np.exp(1j * (e1[4] - e0[4])))) / (2 * h)
        rates = contact_rates(fa, fb, eta0[4], v_loc, w_loc)
        got = np.concatenate([rates.alpha_a_dot, rates.alpha_b_dot, [rates.psi_dot]])
        np.testing.assert_allclose(got, diff, rtol=1e-5, atol=1e-6)
