"""Force closure SOCP: hand-derived cases, closed-form margins, reuse and batching."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from conic_reference import assert_data_equal, bits
from test_grasp_fixtures import paper_like_ellipsoid, sphere_contacts

from iabcli.grasp.closure import ClosureProblem, force_closure, screen_closure
from iabcli.grasp.matrix import contact_dim, grasp_matrix, normal_index

R = 0.09


def test_two_antipodal_soft_fingers_are_force_closure_with_full_margin():
    # The squeeze f_n = 1 at both contacts, no tangential load, lies on the cone axes; with
    # Σ f_n = 2 the margin t ≤ min f_n = 1, so t = 1.
    pts, fr = sphere_contacts([[0, 0, 1], [0, 0, -1]], R)
    r = force_closure(grasp_matrix(pts, fr, "soft-finger"), "soft-finger", 0.5, 0.005)
    assert r.rank_g == 6 and r.force_closure
    assert r.margin == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(r.internal_force.reshape(2, 4)[:, 2], 1.0, atol=1e-6)


def test_two_point_contacts_are_not_closure_rank_five():
    pts, fr = sphere_contacts([[0, 0, 1], [0, 0, -1]], R)
    r = force_closure(grasp_matrix(pts, fr, "point-with-friction"), "point-with-friction", 0.5)
    assert r.rank_g == 5 and not r.force_closure and r.status == "rank-deficient"


def test_three_frictionless_contacts_are_not_closure():
    pts, fr = sphere_contacts(np.eye(3), R)
    r = force_closure(grasp_matrix(pts, fr, "frictionless"), "frictionless", 0.0)
    assert not r.force_closure and r.rank_g == 3


@pytest.mark.parametrize("alpha_deg, mu", [(20.0, 0.5), (10.0, 0.3), (30.0, 0.5), (40.0, 0.9)])
def test_tilted_soft_finger_pair_margin_is_one_minus_tan_over_mu(alpha_deg, mu):
    # Contacts at polar angle α on the upper and lower hemispheres, both in the x–z plane, joined
    # by a line along z. The squeeze along that line has f_n = 1, |f_t| = tan α per contact, so
    # tan α ≤ μ (1 − t) gives t = 1 − tan α / μ (the optimum is the symmetric squeeze).
    a = np.radians(alpha_deg)
    pts, fr = sphere_contacts([[np.sin(a), 0, np.cos(a)], [np.sin(a), 0, -np.cos(a)]], R)
    r = force_closure(grasp_matrix(pts, fr, "soft-finger"), "soft-finger", mu, 0.004)
    expected = 1.0 - np.tan(a) / mu
    assert r.margin == pytest.approx(expected, abs=1e-6)
    assert r.force_closure == (expected > 0)


def test_problem_is_reusable_and_matches_fresh_builds():
    rng = np.random.default_rng(5)
    prob = ClosureProblem(4, "point-with-friction")
    for _ in range(5):
        pts, fr = sphere_contacts(rng.normal(size=(4, 3)), R)
        g = grasp_matrix(pts, fr, "point-with-friction")
        a = prob.solve(g, 0.4)
        b = force_closure(g, "point-with-friction", 0.4)
        assert a.force_closure == b.force_closure
        if np.isfinite(a.margin):
            assert a.margin == pytest.approx(b.margin, abs=1e-6)


def test_margin_is_unit_independent():
    pts, fr, _, _ = paper_like_ellipsoid()
    g_m = grasp_matrix(pts, fr, "soft-finger")
    g_mm = grasp_matrix(1e3 * pts, fr, "soft-finger")
    a = force_closure(g_m, "soft-finger", 0.5, 0.01)
    b = force_closure(g_mm, "soft-finger", 0.5, 10.0)  # γ in the same (mm) unit
    assert a.force_closure and b.force_closure
    assert a.margin == pytest.approx(b.margin, abs=1e-6)


def test_internal_force_is_in_the_null_space_and_inside_the_cones():
    pts, fr, _, _ = paper_like_ellipsoid()
    g = grasp_matrix(pts, fr, "soft-finger")
    r = force_closure(g, "soft-finger", 0.5, 0.01)
    f = r.internal_force.reshape(-1, 4)
    np.testing.assert_allclose(g @ r.internal_force, 0, atol=1e-7)
    assert np.sum(f[:, 2]) == pytest.approx(len(f), rel=1e-7)
    assert np.all(np.linalg.norm(f[:, :2], axis=1) <= 0.5 * (f[:, 2] - r.margin) + 1e-7)
    assert np.all(np.abs(f[:, 3]) <= 0.01 * (f[:, 2] - r.margin) + 1e-7)


def test_batched_screen_matches_one_by_one():
    rng = np.random.default_rng(6)
    gs = []
    for k in range(12):
        n_dirs = rng.normal(size=(3, 3))
        if k % 3 == 0:
            n_dirs[1] = -n_dirs[0]  # some antipodal pairs
        pts, fr = sphere_contacts(n_dirs, R)
        gs.append(
            grasp_matrix(pts + rng.normal(scale=0.02, size=(3, 3)), fr, "point-with-friction")
        )
    gs = np.array(gs)
    scr = screen_closure(gs, "point-with-friction", 0.6)
    for k in range(len(gs)):
        one = force_closure(gs[k], "point-with-friction", 0.6)
        assert scr.rank_g[k] == one.rank_g
        assert scr.force_closure[k] == one.force_closure


MODELS = ("frictionless", "point-with-friction", "soft-finger")


def _grasps(rng, n, model, count):
    """Random sphere grasps; some rank-deficient, some not closure."""
    for _ in range(count):
        pts, fr = sphere_contacts(rng.normal(size=(n, 3)), R)
        yield grasp_matrix(pts, fr, model), rng.uniform(0.2, 0.8, n), rng.uniform(0, 0.01, n)


def _assert_closure_feasible(g, mu, gam, model, res, tol=1e-6):
    """The margin's internal force satisfies the closure SOCP's constraints (module docs)."""
    mc = contact_dim(model)
    f = res.internal_force.reshape(-1, mc)
    fn, t = f[:, normal_index(model)], res.margin
    assert np.abs(g @ res.internal_force).max() <= tol
    assert abs(fn.sum() - f.shape[0]) <= tol and t >= -1.0 - tol
    assert np.all(fn - t >= -tol)
    if mc > 1:
        assert np.all(np.linalg.norm(f[:, :2], axis=1) <= mu * (fn - t) + tol)
    if mc == 4:
        assert np.all(np.abs(f[:, 3]) <= gam * (fn - t) + tol)


@pytest.mark.parametrize("model", MODELS)
def test_direct_conic_data_are_cvxpys_bit_for_bit(model):
    rng = np.random.default_rng(7)
    for n in (2, 3, 6, 12):
        mine, ref = ClosureProblem(n, model), ClosureProblem(n, model, via_cvxpy=True)
        for g, mu, gam in _grasps(rng, n, model, 2):
            ref.g.value, ref.mu.value, ref.gamma.value = g, mu, gam
            values = mine.layout.vector({"g": g, "mu": mu, "gamma": gam})
            assert_data_equal(ref.problem, mine.program, values)


@pytest.mark.parametrize("model", MODELS)
def test_direct_solves_equal_cvxpys_bit_for_bit_and_agree_within_tolerance(model):
    # whole sequences on one problem each (Clarabel's solver is re-used through update)
    rng = np.random.default_rng(8)
    statuses = set()
    for n in (3, 6, 10):
        mine, ref = ClosureProblem(n, model), ClosureProblem(n, model, via_cvxpy=True)
        for g, mu, gam in _grasps(rng, n, model, 5):
            a, b = ref.solve(g, mu, gam), mine.solve(g, mu, gam)
            assert (a.status, a.rank_g, a.force_closure) == (b.status, b.rank_g, b.force_closure)
            assert np.array_equal(bits([a.margin]), bits([b.margin]))
            assert np.array_equal(bits(a.internal_force), bits(b.internal_force))
            if np.isfinite(b.margin):  # what any cvxpy version must meet: a feasible force
                _assert_closure_feasible(g, mu, gam, model, b)
            statuses.add(a.status)
    assert "optimal" in statuses


def test_direct_path_refuses_what_cvxpy_refuses():
    rng = np.random.default_rng(9)
    g, mu, gam = next(_grasps(rng, 6, "soft-finger", 1))
    for via in (False, True):
        prob = ClosureProblem(6, "soft-finger", via_cvxpy=via)
        with pytest.raises(ValueError):
            prob.solve(g, -mu, gam)
        with pytest.raises(ValueError):
            prob.solve(g, mu, gam - 1.0)
        with pytest.raises(ValueError, match="contains NaN or Inf"):  # cvxpy's data check
            prob.solve(g, np.inf, gam)
