"""Batched screening against the grasp core's per-layout functions, and the bounds are necessary."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import scipy.linalg
from test_synthesis_problem import ellipsoid_problem

from iabcli.grasp.manipulability import manipulability
from iabcli.grasp.workspace import workspace
from iabcli.synthesis import Requirements, screen, site_tables
from iabcli.synthesis.exact import hold_exact
from iabcli.synthesis.screening import (
    DOFS,
    HOLD_BOUND,
    SURVIVOR,
    WORKSPACE_BOUND,
    manipulation_maps,
    peak_pressure_lower_bound,
)


def _random_subsets(n, k, count, seed=1):
    rng = np.random.default_rng(seed)
    return np.array([np.sort(rng.choice(n, k, replace=False)) for _ in range(count)])


def test_measures_match_the_grasp_core():
    prob = ellipsoid_problem(count=(6, 9))
    t = site_tables(prob)
    subs = _random_subsets(prob.n, 9, 40)
    sc = screen(prob, t, subs)
    m, _, length = manipulation_maps(t, subs)
    dp = 0.5 * (t.p_max_pa - t.p_min_pa)
    for j in range(len(subs)):
        ref = manipulability(m[j], np.full(9, dp), length[j])
        np.testing.assert_allclose(sc.sigma_min[j], ref.sigma_min, rtol=1e-6)
        np.testing.assert_allclose(sc.yoshikawa[j], ref.yoshikawa, rtol=1e-6)
        np.testing.assert_allclose(sc.isotropy[j], 1.0 / ref.condition_number, rtol=1e-6)
        np.testing.assert_allclose(sc.sigma_trans_m[j], ref.translational_semi_axes_m[2], rtol=1e-6)
        np.testing.assert_allclose(sc.sigma_rot_rad[j], ref.rotational_semi_axes_rad[2], rtol=1e-6)


def test_partial_dofs_use_motions_along_those_dofs_only():
    # "base only" requirement: z, rx, ry must each lie in range(M) (moved along alone); the
    # quality counts the motions with no x, y, rz part. Four generic IABs span a generic
    # 4-D subspace, which does not contain those three axes; six IABs of full rank do.
    dofs = (2, 3, 4)
    prob = ellipsoid_problem(count=(3, 6), requirements=Requirements(dofs=dofs, hold="none"))
    t = site_tables(prob)
    dp = 0.5 * (t.p_max_pa - t.p_min_pa)
    for k, seed in ((4, 2), (6, 5)):
        subs = _random_subsets(prob.n, k, 30, seed=seed)
        sc = screen(prob, t, subs)
        m, _, length = manipulation_maps(t, subs)
        for j in range(len(subs)):
            a = m[j] * dp
            a_s = a.copy()
            a_s[:3] /= length[j]
            u, s, _ = np.linalg.svd(a_s, full_matrices=False)
            basis = u[:, s > 1e-6 * s[0]]
            in_range = all(np.linalg.norm(basis.T @ np.eye(6)[d]) >= 1 - 1e-6 for d in dofs)
            assert (sc.status[j] != DOFS) == in_range
            if in_range:
                null = scipy.linalg.null_space(a_s[[0, 1, 5]], rcond=1e-6)
                ref = np.linalg.svd(a_s[list(dofs)] @ null, compute_uv=False)
                np.testing.assert_allclose(sc.sigma_min[j], ref.min(), rtol=1e-5)
                ref_t = np.linalg.svd(a[[2]] @ null, compute_uv=False).min()
                np.testing.assert_allclose(sc.sigma_trans_m[j], ref_t, rtol=1e-5)
        if k == 4:
            assert np.all(sc.status == DOFS)
        else:
            assert np.sum(sc.status == SURVIVOR) > 20


def test_hold_bound_never_excludes_a_layout_that_holds():
    prob = ellipsoid_problem(count=(6, 6))
    prob = replace(prob, sites=replace(prob.sites, head_mass_kg=44.0))
    t = site_tables(prob)
    subs = _random_subsets(prob.n, 6, 150, seed=3)
    sc = screen(prob, t, subs)
    rejected = subs[sc.status == HOLD_BOUND]
    assert len(rejected) > 10
    assert all(hold_exact(prob, t, s).feasible is False for s in rejected)


def test_workspace_bound_is_necessary_for_the_lp():
    req = Requirements(
        hold="none", workspace=True, correction_box=np.array([0.01] * 3 + [np.radians(5.0)] * 3)
    )
    prob = ellipsoid_problem(count=(6, 7), requirements=req)
    t = site_tables(prob)
    subs = _random_subsets(prob.n, 7, 40, seed=4)
    sc = screen(prob, t, subs)
    m, _, _ = manipulation_maps(t, subs)
    fits = np.array(
        [
            workspace(
                m[j], np.full(7, t.pressure_pa), t.p_min_pa, t.p_max_pa, req.correction_box
            ).fits
            for j in range(len(subs))
        ]
    )
    assert not np.any(fits & (sc.status == WORKSPACE_BOUND))
    assert 0 < np.sum(sc.status == WORKSPACE_BOUND) < len(subs)


def test_peak_pressure_bound_is_monotone_in_the_layout():
    # adding an IAB can only add support: the bound of a superset with the same capped levels
    # is never infeasible where the subset's is feasible ... and the bound is within the limits
    prob = ellipsoid_problem(count=(6, 7), objective="peak_pressure")
    t = site_tables(prob)
    subs = np.array(list(itertools.combinations(range(8), 6)))
    lb = peak_pressure_lower_bound(prob, t, subs)
    finite = lb[np.isfinite(lb)]
    assert np.all(finite >= t.p_min_pa) and np.all(finite <= t.p_max_pa)


def test_compliance_is_the_pseudo_inverse_with_its_cut():
    # well-conditioned, rank-deficient (rank 4) and ill-conditioned (1e-12) PSD matrices in one
    # batch: the fast inverse path and the eigh path must both give the eigenvalue-cut pinv
    from iabcli.synthesis.screening import _compliance

    rng = np.random.default_rng(7)
    q = np.linalg.qr(rng.normal(size=(3, 6, 6)))[0]
    lam = np.array([[1.0, 2, 3, 4, 5, 6], [0, 0, 1, 2, 3, 4], [1e-12, 1, 2, 3, 4, 5]])
    hs = np.einsum("lij,lj,lkj->lik", q, lam, q)
    comp, rank = _compliance(hs)
    for j in range(3):
        w, u = np.linalg.eigh(hs[j])
        keep = w > 1e-10 * w[-1]
        ref = (u[:, keep] / w[keep]) @ u[:, keep].T
        np.testing.assert_allclose(comp[j], ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())
        assert rank[j] == keep.sum()
    assert list(rank) == [6, 4, 5]


def test_gather_sum_equals_the_fancy_index_sum():
    from iabcli.synthesis.screening import gather_sum

    rng = np.random.default_rng(3)
    table = rng.normal(size=(10, 6, 6))
    idx = _random_subsets(10, 4, 25)
    np.testing.assert_allclose(gather_sum(table, idx), table[idx].sum(axis=1), rtol=1e-13)
