"""Manipulability: closed forms, zero rotation through the centre, symmetry, batching."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from test_grasp_fixtures import ellipsoid_contacts, sphere_contacts

from iabcli.grasp.linear_model import linear_model
from iabcli.grasp.manipulability import (
    force_ellipsoid,
    kinematic_manipulability,
    manipulability,
    unconstrained_by_normals,
    uncontrollable_dofs,
)
from iabcli.grasp.matrix import characteristic_length_m, grasp_matrix, plucker_lines

R = 0.09
AXES6 = np.vstack([np.eye(3), -np.eye(3)])


def _lm(pts, fr, model="soft-finger", kn=None, gain=None, c=None):
    n = len(pts)
    kn = np.full(n, 400.0) if kn is None else kn
    gain = np.full(n, 2e-3) if gain is None else gain
    c = np.full(n, 0.01) if c is None else c
    return linear_model(
        grasp_matrix(pts, fr, model), model, kn, gain, c, float(characteristic_length_m(pts))
    )


@pytest.mark.parametrize("kn, gain, dp", [(400.0, 2e-3, 4e4), (1500.0, 1e-3, 1e4)])
def test_six_axis_translational_semi_axes_in_closed_form(kn, gain, dp):
    """Six contacts on the ±axes of a sphere, equal k_n, k_t = κ k_n, gain g, scale ΔP.

    Translational head stiffness (test_grasp_linear_model): (2k_n + 4k_t) I, no coupling, and
    the blocked wrench of valve i is g n_i with no moment. So M_v = g [n_1 … n_6]/(2k_n + 4k_t)
    and A_v A_vᵀ = (g ΔP/(2k_n + 4k_t))² Σ n_i n_iᵀ = 2 (g ΔP/(2k_n + 4k_t))² I: three equal
    semi-axes √2 g ΔP/(2k_n + 4k_t). Rotations: M_ω = 0.
    """
    pts, fr = sphere_contacts(AXES6, R)
    lm = _lm(pts, fr, kn=np.full(6, kn), gain=np.full(6, gain))
    man = manipulability(lm.manipulation, np.full(6, dp), R)
    kt = 2 / 3 * kn
    np.testing.assert_allclose(
        man.translational_semi_axes_m, np.sqrt(2) * gain * dp / (2 * kn + 4 * kt), rtol=1e-10
    )
    np.testing.assert_allclose(man.rotational_semi_axes_rad, 0, atol=1e-15)
    assert man.condition_number == np.inf
    assert set(uncontrollable_dofs(lm.manipulation, np.full(6, dp), R)) == {
        "rotation about x (left–right axis): not controllable",
        "rotation about y (superior axis): not controllable",
        "rotation about z (anterior axis): not controllable",
    }


def test_normals_through_the_centre_give_zero_rotational_manipulability():
    # Antipodal pairs with per-pair stiffness: Σ k_t c = 0, so the force–moment coupling of
    # G K Gᵀ vanishes and G S has no moment → M_ω = 0. Kinematically the Plücker lines have no
    # moment part for any centre-pointing layout.
    rng = np.random.default_rng(10)
    d = rng.normal(size=(4, 3))
    pts, fr = sphere_contacts(np.vstack([d, -d]), R)
    kn = np.tile(rng.uniform(200, 900, 4), 2)
    lm = _lm(pts, fr, kn=kn, gain=rng.uniform(1e-3, 3e-3, 8))
    man = manipulability(lm.manipulation, np.full(8, 3e4), R)
    np.testing.assert_allclose(man.rotational_semi_axes_rad, 0, atol=1e-14)
    assert np.all(man.translational_semi_axes_m > 1e-4)
    p_any, _ = sphere_contacts(rng.normal(size=(9, 3)), R)
    plu = plucker_lines(p_any, -p_any / R)
    kin = kinematic_manipulability(plu, R)
    assert kin.rotational_gain == pytest.approx(0.0, abs=1e-12)
    assert len(unconstrained_by_normals(plu, R)) == 3


def _mirror_layout():
    rng = np.random.default_rng(11)
    d = rng.normal(size=(4, 3))
    d[:, 0] = np.abs(d[:, 0]) + 0.2
    dm = d * np.array([-1.0, 1.0, 1.0])
    return ellipsoid_contacts(np.vstack([d, dm]))


def test_mirror_symmetric_layout_gives_mirror_symmetric_ellipsoids():
    # Mirror x → −x: translations transform with Q = diag(−1, 1, 1), rotations (pseudo-vectors)
    # with −Q. A symmetric layout maps the ellipsoid onto itself: T (A Aᵀ) T = A Aᵀ.
    pts, fr = _mirror_layout()
    kn = np.tile([300.0, 500.0, 700.0, 400.0], 2)
    lm = _lm(pts, fr, kn=kn, gain=np.tile([1e-3, 2e-3, 1.5e-3, 3e-3], 2))
    a = lm.manipulation * 3e4
    q = np.diag([-1.0, 1.0, 1.0])
    t = np.block([[q, np.zeros((3, 3))], [np.zeros((3, 3)), -q]])
    e = a @ a.T
    np.testing.assert_allclose(t @ e @ t, e, rtol=1e-9, atol=1e-12 * np.abs(e).max())
    man = manipulability(lm.manipulation, np.full(8, 3e4), float(characteristic_length_m(pts)))
    # each semi-axis direction is either along x or perpendicular to it
    ax = man.translational_axes
    assert np.all(np.minimum(np.abs(ax[0]), 1 - np.abs(ax[0])) < 1e-8)


def test_measures_are_consistent_and_batched():
    rng = np.random.default_rng(12)
    m = rng.normal(size=(40, 6, 8)) * 1e-7
    scale = rng.uniform(1e4, 5e4, (40, 8))
    length = rng.uniform(0.05, 0.15, 40)
    man = manipulability(m, scale, length)
    for k in (0, 17, 39):
        one = manipulability(m[k], scale[k], length[k])
        np.testing.assert_allclose(man.singular_values[k], one.singular_values, rtol=1e-12)
        a = m[k] * scale[k]
        st = np.linalg.svd(a[:3], compute_uv=False)
        np.testing.assert_allclose(man.translational_semi_axes_m[k], st, rtol=1e-12)
        a_s = a.copy()
        a_s[:3] /= length[k]
        assert man.yoshikawa[k] == pytest.approx(np.sqrt(np.linalg.det(a_s @ a_s.T)), rel=1e-9)
        sv = np.linalg.svd(a_s, compute_uv=False)
        assert man.condition_number[k] == pytest.approx(sv[0] / sv[-1], rel=1e-12)
        assert man.sigma_min[k] == pytest.approx(sv[-1], rel=1e-12)
    assert man.translational_semi_axes_mm.shape == (40, 3)


def test_single_valve_moves_one_direction_only():
    m = np.zeros((6, 1))
    m[0, 0] = 1e-7
    names = uncontrollable_dofs(m, [1e4], 0.1)
    assert len(names) == 5 and "translation along x (left–right): not controllable" not in names
    man = manipulability(m, [1e4], 0.1)
    np.testing.assert_allclose(man.translational_semi_axes_m, [1e-3, 0, 0])


def test_force_ellipsoid_of_six_axis_contacts():
    # Blocked wrench of valve i is g n_i: force semi-axes √2 g ΔP, no moments.
    pts, fr = sphere_contacts(AXES6, R)
    lm = _lm(pts, fr, gain=np.full(6, 2e-3))
    fe = force_ellipsoid(lm.blocked_wrench_map, np.full(6, 1e4))
    np.testing.assert_allclose(fe.force_semi_axes_n, np.sqrt(2) * 20.0, rtol=1e-12)
    np.testing.assert_allclose(fe.moment_semi_axes_nm, 0, atol=1e-12)


def test_kinematic_manipulability_of_an_octahedral_wrench_closure_layout():
    # Six lines along ±axes with offsets that make P invertible; compare with numpy directly.
    pts = np.array(
        [[0, 0.05, 0], [0, 0, 0.05], [0.05, 0, 0], [0, -0.05, 0], [0, 0, -0.05], [-0.05, 0, 0]],
        float,
    ) + 0.09 * np.vstack([np.eye(3), -np.eye(3)])
    nrm = -np.vstack([np.eye(3), -np.eye(3)])
    plu = plucker_lines(pts, nrm)
    length = float(characteristic_length_m(pts))
    kin = kinematic_manipulability(plu, length)
    ps = plu.copy()
    ps[:, 3:] /= length
    sv = np.linalg.svd(ps, compute_uv=False)
    np.testing.assert_allclose(kin.singular_values, sv, rtol=1e-12)
    assert kin.yoshikawa == pytest.approx(abs(np.linalg.det(ps)), rel=1e-9)
    assert unconstrained_by_normals(plu, length) == ()
