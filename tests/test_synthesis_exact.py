"""Exact tests: the hold SOCP's pressures really hold the head; peak pressure; closure."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from test_synthesis_problem import ellipsoid_problem, head24_sites

from iabcli.grasp.actuators import contact_radii_m, normal_forces_n
from iabcli.grasp.closure import force_closure
from iabcli.grasp.operating import gravity_wrench
from iabcli.synthesis import site_tables
from iabcli.synthesis.exact import (
    closure_exact,
    grasp_of,
    hold_exact,
    peak_pressure,
    pressures_for_forces,
)

SIX = [
    "occiput-low-L",
    "occiput-low-R",
    "forehead-L",
    "forehead-R",
    "temple-high-L",
    "temple-high-R",
]


def _six():
    ids = head24_sites()[0]
    return ellipsoid_problem([ids.index(x) for x in SIX])


def test_hold_pressures_balance_the_head_within_limits_and_cones():
    prob = _six()
    t = site_tables(prob)
    m = prob.sites
    sub = np.arange(6)
    r = hold_exact(prob, t, sub)
    assert r.feasible and r.method == "socp"
    assert np.all(r.pressures_pa >= m.p_min_pa - 1e-6) and np.all(
        r.pressures_pa <= m.p_max_pa + 1e-6
    )
    fn = normal_forces_n(m.actuators, r.pressures_pa, m.standoff_m)
    np.testing.assert_allclose(fn, r.forces[:, 2], rtol=1e-6)  # P really gives f_n
    f = r.forces.copy()
    f[:, 2] = fn
    resid = grasp_of(t, sub) @ f.reshape(-1) + gravity_wrench(m.head_mass_kg)
    assert np.linalg.norm(resid[:3]) < 1e-4 * 49 and np.linalg.norm(resid[3:]) < 1e-5 * 49
    rho = prob.requirements.cone_margin
    assert np.all(np.linalg.norm(f[:, :2], axis=1) <= (1 - rho) * m.friction * fn * (1 + 1e-5))
    gam = 2 * m.friction * contact_radii_m(m.actuators, r.pressures_pa, m.standoff_m) / 3
    assert np.all(np.abs(f[:, 3]) <= (1 - rho) * gam * fn * (1 + 1e-5) + 1e-9)


def test_too_heavy_head_is_not_held():
    prob = _six()
    prob = replace(prob, sites=replace(prob.sites, head_mass_kg=200.0))
    r = hold_exact(prob, site_tables(prob), np.arange(6))
    assert r.feasible is False


def test_pressures_for_forces_inverts_the_actuator():
    prob = _six()
    m = prob.sites
    p = np.linspace(25e3, 95e3, 6)
    f = normal_forces_n(m.actuators, p, m.standoff_m)
    np.testing.assert_allclose(
        pressures_for_forces(m.actuators, m.standoff_m, f, m.p_min_pa, m.p_max_pa), p, rtol=1e-9
    )


def test_peak_pressure_is_the_smallest_cap_that_holds():
    prob = _six()
    t = site_tables(prob)
    sub = np.arange(6)
    peak = peak_pressure(prob, t, sub, t.p_min_pa)
    assert t.p_min_pa < peak < t.p_max_pa
    assert hold_exact(prob, t, sub, p_cap_pa=peak + 1.0).feasible
    assert not hold_exact(prob, t, sub, p_cap_pa=peak - 100.0).feasible


def test_closure_matches_the_grasp_core():
    prob = _six()
    t = site_tables(prob)
    for sub in (np.arange(6), np.array([0, 1]), np.array([0, 2, 4])):
        mine = closure_exact(prob, t, sub)
        ref = force_closure(
            grasp_of(t, sub),
            "soft-finger",
            prob.sites.friction,
            t.gamma_design_m[sub],
            float(np.sqrt(np.mean(t.r2_m2[sub]))),
        )
        assert mine.force_closure == ref.force_closure
        if np.isfinite(ref.margin):
            np.testing.assert_allclose(mine.margin, ref.margin, atol=1e-6)
