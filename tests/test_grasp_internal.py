"""Internal forces: null space, controllable internal forces and the best squeeze."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from test_grasp_fixtures import paper_like_ellipsoid, sphere_contacts

from iabcli.grasp.actuators import (
    contact_radii_m,
    force_gains_n_per_pa,
    normal_stiffnesses_n_per_m,
)
from iabcli.grasp.internal import controllable_internal_forces, internal_forces
from iabcli.grasp.linear_model import linear_model
from iabcli.grasp.matrix import characteristic_length_m, grasp_matrix
from iabcli.grasp.operating import operating_point

PSI = 6894.757
P_MIN, P_MAX = 3 * PSI, 15 * PSI


@pytest.fixture(scope="module")
def paper_case():
    pts, fr, s, acts = paper_like_ellipsoid()
    op = operating_point(pts, fr, s, "soft-finger", 0.5, None, acts, P_MIN, P_MAX, 5.0)
    g = grasp_matrix(pts, fr, "soft-finger")
    length = float(characteristic_length_m(pts))
    p = op.pressures_pa
    lm = linear_model(
        g,
        "soft-finger",
        normal_stiffnesses_n_per_m(acts, p, s),
        force_gains_n_per_pa(acts, p, s),
        contact_radii_m(acts, p, s),
        length,
    )
    res = internal_forces(
        g,
        "soft-finger",
        lm.internal_force_map,
        op.contact_forces,
        p,
        P_MIN,
        P_MAX,
        0.5,
        op.gamma_m,
        length,
    )
    return g, op, lm, res


def test_controllable_internal_forces_are_internal(paper_case):
    g, _op, _lm, res = paper_case
    assert res.null_space_dim == 32 - 6
    assert res.controllable_dim == 8  # every valve changes the internal force
    np.testing.assert_allclose(g @ res.controllable_basis, 0, atol=1e-10)
    # range(E) ⊂ 𝒩(G): projecting onto the null-space basis changes nothing
    ns = res.null_space_basis
    np.testing.assert_allclose(
        ns @ (ns.T @ res.controllable_basis), res.controllable_basis, atol=1e-9
    )


def test_best_squeeze_is_at_least_the_operating_margin_and_respects_limits(paper_case):
    g, op, _lm, res = paper_case
    f0 = op.contact_forces
    # δP = 0 is feasible, so t* ≥ min_i min(f_n − ‖f_t‖/μ, f_n − |m_n|/γ).
    t0 = np.min(
        np.minimum(
            f0[:, 2] - np.linalg.norm(f0[:, :2], axis=1) / 0.5,
            f0[:, 2] - np.abs(f0[:, 3]) / op.gamma_m,
        )
    )
    assert res.squeeze_feasible and res.squeeze_margin_n >= t0 - 1e-6
    assert np.all(res.squeeze_pressures_pa >= P_MIN - 1e-3)
    assert np.all(res.squeeze_pressures_pa <= P_MAX + 1e-3)
    f = res.squeeze_forces
    t = res.squeeze_margin_n
    assert np.all(np.linalg.norm(f[:, :2], axis=1) <= 0.5 * (f[:, 2] - t) + 1e-5)
    # the squeeze still balances the weight (only internal forces were added)
    np.testing.assert_allclose(g @ f.reshape(-1), g @ f0.reshape(-1), atol=1e-6)
    assert res.controllable_closure_margin > 0


def test_controllable_basis_rank():
    e = np.zeros((6, 3))
    e[0, 0] = 1.0
    e[1, 1] = 2.0
    e[:, 2] = e[:, 0] + e[:, 1]
    basis, dim = controllable_internal_forces(e)
    assert dim == 2 and basis.shape == (6, 2)


def test_six_axis_frictionless_squeeze_in_closed_form():
    # Six frictionless contacts on the ±axes, no weight: E = S restricted to the antipodal
    # squeezes. Raising every pressure to P_max gives f_n = gain ΔP up from f⁰; the margin is the
    # smallest normal force, f⁰ + g (P_max − P⁰).
    r = 0.09
    pts, fr = sphere_contacts(np.vstack([np.eye(3), -np.eye(3)]), r)
    g = grasp_matrix(pts, fr, "frictionless")
    gain = np.full(6, 1e-3)
    lm = linear_model(g, "frictionless", np.full(6, 500.0), gain, np.zeros(6), r)
    f0 = np.full((6, 1), 10.0)
    p0 = np.full(6, 5e4)
    res = internal_forces(g, "frictionless", lm.internal_force_map, f0, p0, 2e4, 1e5, 0.0, None, r)
    assert res.controllable_dim == 3
    assert res.squeeze_margin_n == pytest.approx(10.0 + 1e-3 * 5e4, rel=1e-6)
