"""Thick-sphere inflation (the paper's SOFT IK, eqs 10/30/31 corrected) against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize

from iabcli.mechanics.energies import make_energy
from iabcli.mechanics.sphere import (
    InflationDomainError,
    SphereShell,
    sphere_pressure_quad,
    thin_sphere_pressure_pa,
)

PSI = 6894.757293168361
MU = 7.2e4


def nh_closed(mu, la, lb):
    return 2 * mu * (1 / lb - 1 / la + (lb**-4 - la**-4) / 4)


def mr_closed(c10, c01, la, lb):
    f = lambda v: 4 * c10 * (-1 / v - v**-4 / 4) + 4 * c01 * (v - v**-2 / 2)  # noqa: E731
    return f(la) - f(lb)


@pytest.mark.parametrize("a,b", [(0.0275, 0.030), (0.01, 0.03), (1.0, 1.001)])
def test_neo_hookean_closed_form(a, b):
    s = SphereShell(make_energy("neo-hookean", {"mu": MU}), a, b)
    la = np.array([1.001, 1.05, 1.3, 2.0, 5.0, 40.0])
    lb = s.outer_stretch(la)
    assert np.allclose(s.pressure_pa(la), nh_closed(MU, la, lb), rtol=1e-9, atol=0)


@pytest.mark.parametrize("c01", [0.0, 2.0e3, 1.5e4])
def test_mooney_rivlin_closed_form(c01):
    s = SphereShell(make_energy("mooney-rivlin", {"c10": 3.0e4, "c01": c01}), 0.02, 0.03)
    la = np.array([1.01, 1.2, 1.7, 3.0, 10.0])
    lb = s.outer_stretch(la)
    assert np.allclose(s.pressure_pa(la), mr_closed(3.0e4, c01, la, lb), rtol=1e-9, atol=0)


def test_adaptive_quadrature_agrees():
    e = make_energy("yeoh", {"c10": 3.6e4, "c20": 250.0, "c30": 23.0}, c4_pa=5e5)
    s = SphereShell(e, 0.0275, 0.03)
    for la in (1.02, 1.4, 2.5):
        assert float(s.pressure_pa(la)) == pytest.approx(
            sphere_pressure_quad(e, 0.0275, 0.03, la), rel=1e-10
        )


def test_thin_shell_limit():
    e = make_energy("yeoh", {"c10": 3.6e4, "c20": 250.0, "c30": 23.0})
    for t in (1e-3, 1e-4):
        s = SphereShell(e, 1.0, 1.0 + t)
        la = np.array([1.1, 1.5, 2.5])
        # the thin formula uses the mid-surface stretch; the error is O(H/R)
        lm = 0.5 * (la + s.outer_stretch(la))
        rel = s.pressure_pa(la) / thin_sphere_pressure_pa(e, t, lm) - 1
        assert np.all(np.abs(rel) < 3 * t)


def test_neo_hookean_thin_sphere_limit_point():
    s = SphereShell(make_energy("neo-hookean", {"mu": MU}), 1.0, 1.0 + 1e-5)
    lim = s.limit_point
    assert lim.stretch == pytest.approx(7 ** (1 / 6), rel=1e-4)
    # P_max = 2 mu (H/R) (lam^-1 - lam^-7) at lam = 7^(1/6)
    l7 = 7 ** (1 / 6)
    assert lim.pressure_pa == pytest.approx(2 * MU * 1e-5 * (1 / l7 - l7**-7), rel=1e-4)


def test_mooney_rivlin_limit_point_vanishes_above_critical_ratio():
    # thin sphere: dP/dlam = 0  <=>  C01/C10 = (lam^6 - 7)/(lam^8 + 5 lam^2); critical = its max
    g = lambda v: (v**6 - 7) / (v**8 + 5 * v**2)  # noqa: E731
    res = optimize.minimize_scalar(
        lambda v: -g(v), bounds=(1.0, 5.0), method="bounded", options={"xatol": 1e-12}
    )
    beta = -res.fun
    assert beta == pytest.approx(0.2143, abs=1e-3)
    c10 = 3.0e4
    below = SphereShell(
        make_energy("mooney-rivlin", {"c10": c10, "c01": 0.97 * beta * c10}), 1.0, 1.0001
    )
    above = SphereShell(
        make_energy("mooney-rivlin", {"c10": c10, "c01": 1.03 * beta * c10}), 1.0, 1.0001
    )
    assert below.limit_point is not None
    assert above.limit_point is None
    assert np.all(np.diff(above.pressure_pa(np.linspace(1.0, 10.0, 2000))) > 0)


def test_cavity_limit_is_five_halves_mu():
    s = SphereShell(make_energy("neo-hookean", {"mu": MU}), 1.0, 1.0e6)
    la = 1.0e4
    p = float(s.pressure_pa(la))
    assert p == pytest.approx(nh_closed(MU, la, float(s.outer_stretch(la))), rel=1e-9)
    assert p == pytest.approx(2.5 * MU, rel=1e-3)
    assert s.limit_point is None


def test_inverse_roundtrip_and_domain():
    s = SphereShell(make_energy("yeoh", {"c10": 3.6e4, "c20": 250.0, "c30": 23.0}), 0.0275, 0.03)
    lim = s.limit_point
    rng = np.random.default_rng(3)
    p = rng.uniform(0, 0.9999 * lim.pressure_pa, 2000)
    lam = s.inner_stretch(p)
    assert np.all(lam < lim.stretch)
    assert np.allclose(s.pressure_pa(lam), p, rtol=1e-9, atol=1e-9)
    with pytest.raises(InflationDomainError, match="at or above the limit point"):
        s.inner_stretch(1.01 * lim.pressure_pa)
    with pytest.raises(InflationDomainError, match=">= 0"):
        s.inner_stretch(-1.0)
    with pytest.raises(InflationDomainError, match="inner stretch must be >= 1"):
        s.state(inner_stretch=0.9)
    with pytest.raises(InflationDomainError, match="outer radius must exceed"):
        SphereShell(s.energy, 0.03, 0.02)


def test_wall_stress_satisfies_equilibrium_and_boundary_conditions():
    s = SphereShell(make_energy("mooney-rivlin", {"c10": 3e4, "c01": 3e3}), 0.02, 0.03)
    la = 1.4
    r, srr, stt = s.wall_stress(la, n=401)
    p = float(s.pressure_pa(la))
    assert srr[0] == pytest.approx(-p, rel=1e-10)
    assert srr[-1] == pytest.approx(0.0, abs=1e-8 * p)
    dsrr = np.gradient(srr, r)
    rhs = 2.0 * (stt - srr) / r  # d sigma_rr/dr = (2/r)(sigma_tt - sigma_rr)
    assert np.allclose(dsrr[5:-5], rhs[5:-5], rtol=1e-4)


def test_unreinforced_dragon_skin_snaps_far_below_3psi_reinforced_is_stable():
    from iabcli.layout.materials import material_energy

    for name in ("dragon-skin-10", "dragon-skin-10-ogden"):
        e = material_energy(name)
        bare = SphereShell(e, 0.0275, 0.030)  # the paper's shells: radii 2.75 / 3.0 cm
        assert bare.limit_point is not None
        assert bare.limit_point.pressure_pa < 0.4 * 3 * PSI
        rings = SphereShell(e.with_fibre(1.0e6), 0.0275, 0.030)
        assert rings.limit_point is None
        lam = rings.inner_stretch(15 * PSI)
        assert 1.0 < lam < 1.5
        assert np.all(np.diff(rings.pressure_pa(np.linspace(1, 20, 4000))) > 0)


def test_fibre_angle_does_not_matter_for_the_sphere():
    e = make_energy("neo-hookean", {"mu": MU})
    p = [
        float(SphereShell(e.with_fibre(5e5, ang), 0.02, 0.025).pressure_pa(1.3))
        for ang in (0.0, 0.5, np.pi / 2)
    ]
    assert p[0] == pytest.approx(p[1], rel=1e-14) and p[1] == pytest.approx(p[2], rel=1e-14)


def test_vectorised_shapes():
    s = SphereShell(make_energy("neo-hookean", {"mu": MU}), 0.0275, 0.03)
    la = np.linspace(1.0, 1.4, 12).reshape(3, 4)
    assert s.pressure_pa(la).shape == (3, 4)
    st = s.state(pressure_pa=np.full((2, 5), 3000.0))
    assert st.inner_stretch.shape == (2, 5)
    assert np.all(st.apex_rise_m > 0)
