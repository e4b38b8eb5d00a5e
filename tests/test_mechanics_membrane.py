"""Clamped ring-reinforced membrane: three independent solvers, small-deflection limit, equilibrium."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from iabcli.mechanics.energies import make_energy
from iabcli.mechanics.errors import InflationDomainError
from iabcli.mechanics.membrane import ClampedMembrane
from iabcli.mechanics.reference import (
    foppl_hencky_apex,
    foppl_hencky_volume,
    shoot_free_scalar,
    solve_free_bvp,
)
from iabcli.units import PSI_PA as PSI

A, H = 0.0275, 0.0025
warnings.filterwarnings("ignore", category=RuntimeWarning)


@pytest.fixture(scope="module")
def nh():
    return ClampedMembrane(make_energy("neo-hookean", {"mu": 7.2e4}), A, H)


@pytest.fixture(scope="module")
def reinforced():
    from iabcli.layout.materials import material_energy

    # the solver checks below were set up on the SOROTOKI Yeoh set (the default until the
    # measured-curve Ogden fit replaced it); they test the solvers, not the material
    return ClampedMembrane(material_energy("dragon-skin-10-sorotoki").with_fibre(1.0e6), A, H)


def test_batch_rk4_shooting_matches_adaptive_shooting(nh):
    lam = np.array([1.02, 1.3, 2.0])
    st = nh.state_from_pole_stretch(lam)
    for k, l0 in enumerate(lam):
        p, h, v = shoot_free_scalar(nh, l0)
        assert st.pressure_pa[k] == pytest.approx(p, rel=2e-5)
        assert st.apex_height_m[k] == pytest.approx(h, rel=2e-5)
        assert st.volume_m3[k] == pytest.approx(v, rel=5e-5)


@pytest.fixture(scope="module")
def mild():
    from iabcli.layout.materials import material_energy

    return ClampedMembrane(material_energy("dragon-skin-10-sorotoki").with_fibre(2.0e5), A, H)


@pytest.mark.parametrize("which", ["nh", "mild"])
def test_collocation_matches_shooting(which, request):
    # single shooting is ill-conditioned for stiff rings (sensitivity ~ (1/x_core)^sqrt(C4/mu));
    # it is the independent check for unreinforced and mildly reinforced discs
    m = request.getfixturevalue(which)
    p = np.array([0.5, 1.5]) * PSI if which == "nh" else np.array([3.0, 10.0]) * PSI
    col = m.free_state(pressure_pa=p)
    sh = m.state_from_pole_stretch(col.pole_stretch)
    assert np.all(np.abs(sh.rim_residual) < 1e-8)
    assert np.allclose(sh.pressure_pa, p, rtol=2e-3)
    assert np.allclose(sh.apex_height_m, col.apex_height_m, rtol=2e-3)


def test_solve_bvp_agrees(nh, reinforced):
    for m, p in ((nh, 5000.0), (nh, 10000.0), (reinforced, 3 * PSI), (reinforced, 12 * PSI)):
        st = m.free_state(pressure_pa=np.array([p]))
        lam, h = solve_free_bvp(m, p)
        # the trapezoidal collocation is 2nd order: ~1e-4 on the default mesh
        assert lam == pytest.approx(float(st.pole_stretch[0]), rel=3e-4)
        assert h == pytest.approx(float(st.apex_height_m[0]), rel=3e-4)


def test_hencky_constant_and_small_deflection_limit(nh):
    # Hencky (1915): w0 = 0.653 a (P a / E h)^(1/3) for nu = 0.3
    assert foppl_hencky_apex(1.0, 1.0, 1.0, 1.0, 0.3) == pytest.approx(0.653, abs=1e-3)
    st = nh.state_from_pole_stretch(np.array([1.0005, 1.001, 1.002]))  # one batch
    # incompressible: E = 3 mu, nu = 1/2
    w = np.array([foppl_hencky_apex(float(p), A, H, 3 * 7.2e4, 0.5) for p in st.pressure_pa])
    errs = list(np.abs(st.apex_height_m / w - 1))
    assert errs[0] < 1e-3
    assert errs[0] < errs[1] < errs[2]  # converges as the strain vanishes


def test_collocation_converges_under_mesh_refinement(reinforced):
    p = np.array([3.0, 15.0]) * PSI
    fine = ClampedMembrane(reinforced.energy, A, H, n_log=60, n_lin=240)
    h1 = reinforced.free_state(pressure_pa=p).apex_height_m
    h2 = fine.free_state(pressure_pa=p).apex_height_m
    assert np.allclose(h1, h2, rtol=1e-4)


def test_free_equilibrium_rim_reaction_balances_pressure(nh, reinforced):
    for m, p in ((nh, np.array([2000.0, 8000.0])), (reinforced, np.array([3, 15]) * PSI)):
        st = m.free_state(pressure_pa=p)
        # free inflation: the clamp's vertical reaction carries all of P pi a^2
        assert np.all(np.abs(st.rim_force_n) < 2e-3 * p * np.pi * A**2)
        assert np.all(st.volume_m3 > 0)


def test_unreinforced_limit_point_two_ways(nh):
    lim = nh.limit_point
    assert lim is not None
    assert lim.pressure_pa < 3 * PSI  # ~1.78 psi: far below the 3-15 psi band
    # the pressure maximum over a pole-stretch scan (shooting) gives the same limit
    lam = np.linspace(1.9, 2.5, 25)
    p = nh.state_from_pole_stretch(lam).pressure_pa
    k = int(np.argmax(p))
    assert 0 < k < lam.size - 1
    assert lim.pressure_pa == pytest.approx(p[k], rel=2e-4)
    assert lim.stretch == pytest.approx(lam[k], abs=0.03)
    with pytest.raises(InflationDomainError, match="above the membrane's limit point"):
        nh.free_state(pressure_pa=np.array([1.01 * lim.pressure_pa]))


def test_ring_reinforced_default_is_stable_to_15psi(reinforced):
    assert reinforced.limit_point is None
    br = reinforced.free_branch
    assert br.pressure_pa[-1] >= 15 * PSI
    sel = br.pressure_pa <= 15 * PSI
    assert np.all(np.diff(br.apex_height_m[sel]) > 0)
    assert np.all(np.diff(br.pole_stretch[sel]) > 0)


def test_inverse_queries_roundtrip(reinforced):
    p = np.array([2.0, 7.0, 14.0]) * PSI
    st = reinforced.free_state(pressure_pa=p)
    by_h = reinforced.free_state(apex_height_m=st.apex_height_m)
    by_l = reinforced.free_state(pole_stretch=st.pole_stretch)
    assert np.allclose(by_h.pressure_pa, p, rtol=1e-8)
    assert np.allclose(by_l.pressure_pa, p, rtol=1e-8)
    with pytest.raises(InflationDomainError, match="beyond the stable branch"):
        reinforced.free_state(apex_height_m=np.array([10.0]))
    with pytest.raises(InflationDomainError, match="must be finite and >= 0"):
        reinforced.free_state(pressure_pa=np.array([-1.0]))


def test_profile_is_consistent(reinforced):
    pr = reinforced.free_profile(5 * PSI)
    st = reinforced.free_state(pressure_pa=np.array([5 * PSI]))
    assert pr.height_m[0] == pytest.approx(float(st.apex_height_m[0]), rel=1e-9)
    assert pr.height_m[-1] == pytest.approx(0.0, abs=1e-12)
    assert pr.radius_m[-1] == pytest.approx(A, rel=1e-9)  # clamped rim
    assert np.all(pr.meridional_tension_n_per_m > 0)


def test_bad_geometry_is_refused():
    e = make_energy("neo-hookean", {"mu": 7.2e4})
    with pytest.raises(InflationDomainError, match="thickness must be positive"):
        ClampedMembrane(e, A, -1e-3)
    with pytest.raises(InflationDomainError, match="much smaller than the radius"):
        ClampedMembrane(e, A, 0.03)


def test_unreinforced_dragon_skin_disc_runs_away_below_3psi(reinforced):
    from iabcli.layout.materials import material_energy

    # Yeoh's C30 stiffening removes the strict limit point of the flat disc, but the bare disc
    # runs away: its pole stretch goes from ~1.4 at 1.5 psi to ~4 at 3 psi, the ringed one stays
    # near 1.03
    bare = ClampedMembrane(material_energy("dragon-skin-10-sorotoki"), A, H)
    lam = bare.free_state(pressure_pa=np.array([1.5, 3.0]) * PSI).pole_stretch
    assert lam[0] < 1.6 and lam[1] > 3.5
    ringed = reinforced.free_state(pressure_pa=np.array([3.0]) * PSI).pole_stretch
    assert ringed[0] < 1.05


# ---------------------------------------------------------------------------- gas volume
def test_free_gas_volume_and_compliance_in_the_small_deflection_limit(nh):
    # Föppl–Hencky: V ~ P^(1/3), so dV/dP = V / (3 P); E = 3 mu, nu = 1/2 (incompressible)
    ev, ed = [], []
    for lam in (1.0005, 1.002):
        p = float(nh.state_from_pole_stretch(np.array([lam])).pressure_pa[0])
        g = nh.gas_volume(np.array([p]))
        v_ref = foppl_hencky_volume(p, A, H, 3 * 7.2e4, 0.5)
        ev.append(abs(float(g.volume_m3[0]) / v_ref - 1))
        ed.append(abs(float(g.dvolume_dpressure_m3_per_pa[0]) * 3 * p / v_ref - 1))
        assert not g.in_contact[0]
    assert ev[0] < 2e-3 and ed[0] < 5e-3
    assert ev[0] < ev[1] and ed[0] < ed[1]  # converges as the strain vanishes


def test_free_gas_volume_equals_the_profile_integral(reinforced):
    # independent: V = pi int r^2 dz over the deformed meridian (trapezoid on the profile nodes)
    for p in (3 * PSI, 12 * PSI):
        prof = reinforced.free_profile(p)
        r, z = prof.radius_m, prof.height_m
        v_prof = float(np.sum(np.pi * 0.5 * (r[1:] ** 2 + r[:-1] ** 2) * -np.diff(z)))
        g = reinforced.gas_volume(np.array([p]))
        assert float(g.volume_m3[0]) == pytest.approx(v_prof, rel=2e-3)


def test_contact_gas_volume_is_continuous_at_touch_and_smaller_when_pressed(reinforced):
    p = np.array([6 * PSI])
    free = reinforced.gas_volume(p)
    h = float(reinforced.free_state(pressure_pa=p).apex_height_m[0])
    near = reinforced.gas_volume(p, np.array([h * (1 - 1e-4)]))
    pressed = reinforced.gas_volume(p, np.array([0.7 * h]))
    assert near.in_contact[0] and pressed.in_contact[0]
    assert float(near.volume_m3[0]) == pytest.approx(float(free.volume_m3[0]), rel=1e-3)
    assert float(pressed.volume_m3[0]) < float(near.volume_m3[0])
    # compliance at fixed standoff: smaller than free (the head takes part of the bulge), > 0
    assert (
        0
        < float(pressed.dvolume_dpressure_m3_per_pa[0])
        < float(free.dvolume_dpressure_m3_per_pa[0])
    )
    # and equal to a wider central difference of exact contact volumes (O(d^2) agreement)
    s = np.array([0.7 * h, 0.7 * h])
    v = reinforced.contact_state(np.array([p[0] * 1.01, p[0] * 0.99]), s).volume_m3
    assert float(pressed.dvolume_dpressure_m3_per_pa[0]) == pytest.approx(
        (v[0] - v[1]) / (0.02 * p[0]), rel=2e-3
    )


# ----------------------------------------------------------------------------------- collocation
def _rhs_reference(m, x, l1, l2, psi, pbar, khead):
    # the free and contact right-hand sides written out from _derivs (membrane_derivatives)
    m1, m2, m11, m12, _ = m._derivs(l1, l2, x)
    if psi is None:
        s = -khead * x * l2
        c = np.sqrt(np.maximum(1.0 - s * s, 0.0))
    else:
        c, s = np.cos(psi), np.sin(psi)
    dl2 = (l1 * c - l2) / x
    dl1 = ((m2 * c - m1) / x - m12 * dl2) / m11
    if psi is None:
        return dl1, dl2, l1 * s, np.pi * (x * l2) ** 2 * l1 * s
    dpsi = (pbar * l1 * l2 - m2 * s / x) / m1
    return dl1, dl2, dpsi, l1 * s, np.pi * (x * l2) ** 2 * l1 * s


def _collocation_reference(m, pbar, xc, kh, C, F):
    """Residual and banded Jacobian (solve_banded storage) of the collocation equations,
    assembled block by block from the right-hand sides (forward differences, steps 1e-7
    max(|l|, 1) and 1e-7 for the angle): what the solver's fused kernels must equal."""
    from iabcli.mechanics.membrane import _EPS
    from iabcli.mechanics.numerics import trapezoid_blocks, trapezoid_defects

    contact, xk, xf = m._meshes(xc)
    b, nc, nf = pbar.size, C.shape[1], F.shape[1]
    pcol, kcol = pbar[:, None], kh[:, None]
    fF = _rhs_reference(m, xf, F[..., 0], F[..., 1], F[..., 2], pcol, None)
    fK = _rhs_reference(m, xk, C[..., 0], C[..., 1], None, None, kcol)
    rF = trapezoid_defects(F, np.stack(fF[:3], axis=-1), xf)
    rK = trapezoid_defects(C, np.stack(fK[:2], axis=-1), xk)
    m1, m2, _, _, _ = m._derivs(F[:, 0, 0], F[:, 0, 1], xf[:, 0])
    psi_series = pbar * F[:, 0, 0] * F[:, 0, 1] * _EPS / (m1 + m2)
    psi_edge = np.arcsin(np.clip(-kh * xc * C[:, -1, 1], -1.0, 1.0))
    j1 = np.where(contact, F[:, 0, 0] - C[:, -1, 0], F[:, 0, 0] - F[:, 0, 1])
    j2 = np.where(contact, F[:, 0, 1] - C[:, -1, 1], C[:, -1, 0] - F[:, 0, 0])
    j3 = np.where(contact, F[:, 0, 2] - psi_edge, F[:, 0, 2] - psi_series)
    R = np.concatenate(
        [
            (C[:, 0, 0] - C[:, 0, 1])[:, None],
            rK.reshape(b, -1),
            np.stack([j1, j2, j3], axis=1),
            rF.reshape(b, -1),
            (F[:, -1, 1] - 1.0)[:, None],
        ],
        axis=1,
    )

    def jac(x, Y, free):
        n = 3 if free else 2
        f0 = _rhs_reference(m, x, Y[..., 0], Y[..., 1], Y[..., 2] if free else None, pcol, kcol)
        J = np.empty((*Y.shape[:2], n, n))
        for j in range(n):
            d = 1e-7 * (1.0 if j == 2 else np.maximum(np.abs(Y[..., j]), 1.0))
            Z = [Y[..., i] for i in range(n)]
            Z[j] = Z[j] + d
            fk = _rhs_reference(m, x, Z[0], Z[1], Z[2] if free else None, pcol, kcol)
            for i in range(n):
                J[..., i, j] = (fk[i] - f0[i]) / d
        return J

    JF, JK = jac(xf, F, True), jac(xk, C, False)
    mm = 2 * nc + 3 * nf
    ab = np.zeros((b, 11, mm))

    def put(r, c, v):  # adds into scipy.linalg.solve_banded storage (main diagonal row 5)
        r, c = np.asarray(r), np.asarray(c)
        ab[:, 5 + r - c, c] += v

    ones = np.ones(b)
    put([0, 0], [0, 1], np.stack([ones, -ones], axis=1))
    kl, kr = trapezoid_blocks(np.diff(xk, axis=1), JK)
    fl, fr = trapezoid_blocks(np.diff(xf, axis=1), JF)
    f0, r, cl = 2 * nc, 2 * nc - 1, 2 * (nc - 1)
    cn = np.where(contact, 1.0, 0.0)
    for j in range(nc - 1):
        for i in range(2):
            put([1 + 2 * j + i] * 2, [2 * j, 2 * j + 1], kl[:, j, i])
            put([1 + 2 * j + i] * 2, [2 * j + 2, 2 * j + 3], kr[:, j, i])
    put([r] * 3, [f0, cl, f0 + 1], np.stack([ones, -cn, -(1 - cn)], axis=1))
    put([r + 1] * 4, [f0 + 1, cl + 1, cl, f0], np.stack([cn, -cn, 1 - cn, -(1 - cn)], axis=1))
    put([r + 2], [f0 + 2], np.ones((b, 1)))
    for j in range(nf - 1):
        for i in range(3):
            rr = [2 * nc + 2 + 3 * j + i] * 3
            put(rr, f0 + 3 * j + np.arange(3), fl[:, j, i])
            put(rr, f0 + 3 * j + 3 + np.arange(3), fr[:, j, i])
    put([mm - 1], [mm - 2], np.ones((b, 1)))
    return R, ab, fF, fK


@pytest.mark.parametrize("which", ["reinforced", "ogden", "mooney"])
def test_fused_collocation_kernels_equal_the_block_by_block_equations_bit_for_bit(
    which, reinforced
):
    # a free member, a patch on a plane, a patch on a sphere, from a guess off the solution
    from iabcli.layout.materials import material_energy

    m = {
        "reinforced": reinforced,
        "ogden": ClampedMembrane(material_energy("dragon-skin-10").with_fibre(1e6), A, H),
        "mooney": ClampedMembrane(make_energy("mooney-rivlin", {"c10": 3e4, "c01": 4e3}), A, H),
    }[which]
    pb = np.array([1.0, 2.0, 2.5]) * PSI / m.pressure_scale_pa
    C0, F0, _ = m.solve_free(pb)
    xc, kh = np.array([0.0, 0.3, 0.5]), np.array([0.0, 0.0, 0.4])
    C, F = m._transfer(m._profile_at(np.zeros(3), C0, F0), xc, kh)
    F = F * (1.0 + 1e-3 * np.sin(np.arange(F.size)).reshape(F.shape))
    R_ref, ab_ref, fF, fK = _collocation_reference(m, pb, xc, kh, C, F)
    mesh = m._colloc_mesh(xc, kh)
    R, state, n_terms = m._colloc_residual(pb, xc, kh, mesh, C, F)
    ab = m._colloc_jacobian(pb, mesh, C, F, state, n_terms)
    assert np.array_equal(R, R_ref)
    assert np.all(ab[:, :5] == 0.0) and np.array_equal(
        ab[:, 5:].view(np.uint64), ab_ref.view(np.uint64)
    )
    # the public right-hand sides (energy kernel without Wm_22) are the same numbers
    _, xk, xf = m._meshes(xc)
    for got, ref in zip(
        m.free_rhs(xf, F[..., 0], F[..., 1], F[..., 2], pb[:, None]), fF, strict=True
    ):
        assert np.array_equal(got, ref)
    for got, ref in zip(m.contact_rhs(xk, C[..., 0], C[..., 1], kh[:, None]), fK, strict=True):
        assert np.array_equal(got, ref)
    # a subset of the members gives their rows of the whole batch, bit for bit
    rows = np.array([0, 2])
    Rs, st_s, _ = m._colloc_residual(
        pb[rows], xc[rows], kh[rows], mesh.rows(rows), C[rows], F[rows]
    )
    abs_ = m._colloc_jacobian(pb[rows], mesh.rows(rows), C[rows], F[rows], st_s, n_terms)
    assert np.array_equal(Rs, R[rows]) and np.array_equal(abs_, ab[rows])
