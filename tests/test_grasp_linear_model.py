"""Linearised compliant model: K, S, head stiffness, M and the internal-force map."""

import os

from hypothesis import given, settings
from hypothesis import strategies as st

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
from test_grasp_fixtures import paper_like_ellipsoid, sphere_contacts

from iabcli.grasp.linear_model import (
    actuation_matrix,
    contact_stiffness,
    head_compliance,
    linear_model,
    manipulation_map,
)
from iabcli.grasp.matrix import characteristic_length_m, grasp_matrix

R = 0.09
AXES6 = np.vstack([np.eye(3), -np.eye(3)])


def test_dome_stiffness_blocks():
    k = contact_stiffness([300.0, 600.0], [0.01, 0.02], "soft-finger")
    kt = 2.0 / 3.0 * np.array([300.0, 600.0])
    np.testing.assert_allclose(
        k.reshape(2, 4), np.column_stack([kt, kt, [300.0, 600.0], kt * np.array([0.01, 0.02]) ** 2])
    )
    assert contact_stiffness([1.0], [0.01], "point-with-friction").shape == (3,)
    np.testing.assert_allclose(contact_stiffness([5.0, 6.0], [0.0, 0.0], "frictionless"), [5, 6])


def test_actuation_matrix_puts_the_gain_on_the_normal_rows():
    s = actuation_matrix([1e-3, 2e-3], "soft-finger")
    assert s.shape == (8, 2)
    assert s[2, 0] == 1e-3 and s[6, 1] == 2e-3 and np.count_nonzero(s) == 2
    sb = actuation_matrix(np.ones((5, 3)), "frictionless")
    assert sb.shape == (5, 3, 3)


def test_head_stiffness_of_six_axis_contacts_in_closed_form():
    # Per contact T_i = k_t I + (k_n − k_t) n nᵀ; over the six ±axes Σ T_i = (2k_n + 4k_t) I.
    # Rotational block: Σ ĉ T ĉᵀ + k_τ n nᵀ = k_t R² Σ (I − n nᵀ) + k_τ Σ n nᵀ
    #                  = (4 k_t R² + 2 k_τ) I. Coupling −k_t (Σ c_i)^ = 0.
    kn, c = 400.0, 0.015
    pts, fr = sphere_contacts(AXES6, R)
    g = grasp_matrix(pts, fr, "soft-finger")
    k = contact_stiffness(np.full(6, kn), np.full(6, c), "soft-finger")
    h, comp, rank = head_compliance(g, k, R)
    kt, ktau = 2 / 3 * kn, 2 / 3 * kn * c * c
    np.testing.assert_allclose(h[:3, :3], (2 * kn + 4 * kt) * np.eye(3), atol=1e-9)
    np.testing.assert_allclose(h[3:, 3:], (4 * kt * R * R + 2 * ktau) * np.eye(3), atol=1e-12)
    np.testing.assert_allclose(h[:3, 3:], 0, atol=1e-12)
    np.testing.assert_allclose(comp @ h, np.eye(6), atol=1e-9)
    assert rank == 6


def test_uniform_pressure_rise_on_six_axis_contacts_is_a_pure_squeeze():
    pts, fr = sphere_contacts(AXES6, R)
    g = grasp_matrix(pts, fr, "soft-finger")
    lm = linear_model(g, "soft-finger", np.full(6, 400.0), np.full(6, 2e-3), np.full(6, 0.01), R)
    dp = np.ones(6)
    np.testing.assert_allclose(lm.manipulation @ dp, 0, atol=1e-15)
    np.testing.assert_allclose(lm.internal_force_map @ dp, lm.actuation @ dp, atol=1e-15)


def test_internal_force_map_lies_in_the_null_space_and_balances():
    pts, fr, _, _ = paper_like_ellipsoid()
    g = grasp_matrix(pts, fr, "soft-finger")
    rng = np.random.default_rng(7)
    lm = linear_model(
        g,
        "soft-finger",
        rng.uniform(200, 800, 8),
        rng.uniform(1e-3, 3e-3, 8),
        rng.uniform(0.005, 0.02, 8),
        float(characteristic_length_m(pts)),
    )
    np.testing.assert_allclose(g @ lm.internal_force_map, 0, atol=1e-12)
    # δf = S δP − K Gᵀ M δP and the head stiffness maps M back onto the blocked wrench G S.
    np.testing.assert_allclose(
        lm.head_stiffness @ lm.manipulation, lm.blocked_wrench_map, rtol=1e-9, atol=1e-15
    )
    np.testing.assert_allclose(
        lm.internal_force_map,
        lm.actuation - (lm.stiffness_diag[:, None] * g.T) @ lm.manipulation,
        atol=1e-15,
    )


def test_frictionless_sphere_leaves_rotations_unresisted():
    rng = np.random.default_rng(8)
    pts, fr = sphere_contacts(rng.normal(size=(8, 3)), R)
    lm = linear_model(
        grasp_matrix(pts, fr, "frictionless"),
        "frictionless",
        np.full(8, 500.0),
        np.full(8, 1e-3),
        np.full(8, 0.01),
        R,
    )
    assert lm.stiffness_rank == 3
    assert set(lm.unresisted) == {
        "rotation about x (left–right axis)",
        "rotation about y (superior axis)",
        "rotation about z (anterior axis)",
    }
    np.testing.assert_allclose(lm.manipulation[3:], 0, atol=1e-15)


def test_batched_manipulation_map_matches_per_layout():
    rng = np.random.default_rng(9)
    n_lay, n = 20, 7
    pts = np.zeros((n_lay, n, 3))
    fr = np.zeros((n_lay, n, 3, 3))
    for k in range(n_lay):
        pts[k], fr[k] = sphere_contacts(rng.normal(size=(n, 3)), R)
        pts[k] += rng.normal(scale=0.01, size=(n, 3))
    kn = rng.uniform(200, 800, (n_lay, n))
    kd = contact_stiffness(kn, rng.uniform(0.005, 0.02, (n_lay, n)), "soft-finger")
    s = actuation_matrix(rng.uniform(1e-3, 3e-3, (n_lay, n)), "soft-finger")
    g = grasp_matrix(pts, fr, "soft-finger")
    length = characteristic_length_m(pts)
    mb = manipulation_map(g, kd, s, length)
    for k in range(n_lay):
        np.testing.assert_allclose(
            mb[k], manipulation_map(g[k], kd[k], s[k], length[k]), rtol=1e-10, atol=1e-18
        )


def test_manipulation_map_is_unit_consistent():
    # Positions in mm, stiffnesses per mm: translations come out in mm, rotations unchanged.
    pts, fr, _, _ = paper_like_ellipsoid()
    kn, gain, c = np.full(8, 500.0), np.full(8, 2e-3), np.full(8, 0.01)
    m_si = linear_model(
        grasp_matrix(pts, fr, "soft-finger"),
        "soft-finger",
        kn,
        gain,
        c,
        float(characteristic_length_m(pts)),
    ).manipulation
    m_mm = linear_model(
        grasp_matrix(1e3 * pts, fr, "soft-finger"),
        "soft-finger",
        kn / 1e3,
        gain,
        1e3 * c,
        float(characteristic_length_m(1e3 * pts)),
    ).manipulation
    np.testing.assert_allclose(m_mm[:3], 1e3 * m_si[:3], rtol=1e-8)
    np.testing.assert_allclose(m_mm[3:], m_si[3:], rtol=1e-8)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(6, 10),
    model=st.sampled_from(["soft-finger", "point-with-friction"]),
)
def test_compliant_model_invariants_on_random_layouts(seed, n, model):
    rng = np.random.default_rng(seed)
    pts, fr = sphere_contacts(rng.normal(size=(n, 3)), R)
    pts = pts + rng.normal(scale=0.01, size=pts.shape)  # normals off the centre
    g = grasp_matrix(pts, fr, model)
    length = float(characteristic_length_m(pts))
    lm = linear_model(
        g,
        model,
        rng.uniform(100, 1000, n),
        rng.uniform(5e-4, 3e-3, n),
        rng.uniform(0.005, 0.02, n),
        length,
    )
    scale = np.abs(lm.internal_force_map).max()
    np.testing.assert_allclose(g @ lm.internal_force_map, 0, atol=1e-9 * max(scale, 1e-30))
    np.testing.assert_allclose(
        lm.head_stiffness @ lm.manipulation,
        lm.blocked_wrench_map,
        atol=1e-9 * np.abs(lm.blocked_wrench_map).max(),
    )
    # the batched fast path (Cholesky) agrees with the eigen pseudo-inverse of LinearModel
    m_fast = manipulation_map(
        g[None], lm.stiffness_diag[None], lm.actuation[None], np.array([length])
    )[0]
    np.testing.assert_allclose(
        m_fast, lm.manipulation, rtol=1e-7, atol=1e-9 * np.abs(lm.manipulation).max()
    )
