"""Actuator force model: zero before touch, F = P x area, tabulated vs full, derivatives, domain."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from iabcli.mechanics.actuator import (
    DEFAULT_RING_C4_PA,
    ActuatorDomainError,
    MembraneActuator,
    TabulatedActuator,
    tabulated_actuator,
)
from iabcli.mechanics.energies import make_energy

PSI = 6894.757293168361
A, H = 0.0275, 0.0025
warnings.filterwarnings("ignore", category=RuntimeWarning)


@pytest.fixture(scope="module")
def energy():
    from iabcli.layout.materials import material_energy

    # the table's accuracy bounds below were established on the SOROTOKI Yeoh set (the default
    # until the measured-curve Ogden fit replaced it); they test the table, not the material
    return material_energy("dragon-skin-10-sorotoki")


@pytest.fixture(scope="module")
def table(energy, tmp_path_factory):
    # the on-disk table cache goes to a private folder (tests never touch the user's cache)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("IAB_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        return tabulated_actuator(energy, A, H, DEFAULT_RING_C4_PA)


@pytest.fixture(scope="module")
def full(energy):
    return MembraneActuator(energy, A, H, DEFAULT_RING_C4_PA)


def test_zero_force_before_touching(table):
    p = np.array([3.0, 8.0, 15.0]) * PSI
    h = table.apex_height_m(p)
    assert np.all(table.normal_force_n(p, 1.001 * h) == 0.0)
    assert np.all(table.normal_stiffness_n_per_m(p, 1.5 * h) == 0.0)
    assert np.all(table.force_gain_n_per_pa(p, 1.5 * h) == 0.0)
    assert np.all(table.contact_radius_m(p, 2.0 * h) == 0.0)
    assert np.all(table.normal_force_n(p, 0.95 * h) > 0.0)
    # the touch pressure inverts the free apex height
    s = np.array([0.01, 0.03, 0.06])
    tp = table.touch_pressure_pa(s)
    assert np.allclose(table.apex_height_m(tp), s, rtol=1e-10)


def test_force_is_pressure_times_patch_area_and_clamp_equilibrium(table):
    g = table.grid
    p = g["pressure_pa"][:, None]
    f = g["solved_force_n"]
    # the clamp's reaction gives the same force (vertical equilibrium of the whole membrane)
    assert np.max(np.abs(g["solved_rim_force_n"] - f) / (p * math.pi * A**2)) < 3e-3
    pp = np.array([4.0, 10.0]) * PSI
    s = 0.5 * table.apex_height_m(pp)
    c = table.contact_radius_m(pp, s)
    assert np.allclose(table.normal_force_n(pp, s), pp * math.pi * c**2, rtol=2e-3)


def test_tabulated_matches_full_solution(table, full):
    p = np.array([3.0, 6.0, 11.0, 15.0]) * PSI
    s = np.array([0.010, 0.020, 0.015, 0.040])
    ref = full.solve(p, s)
    assert np.all(ref.in_contact)
    f_tab = table.normal_force_n(p, s)
    rel = np.abs(f_tab - ref.normal_force_n) / ref.normal_force_n
    assert np.all(rel < 5e-3), rel
    assert np.allclose(table.contact_radius_m(p, s), ref.contact_radius_m, rtol=5e-3)
    # the full solution also satisfies the clamp equilibrium
    assert np.allclose(ref.rim_force_n, ref.normal_force_n, rtol=2e-3)
    assert np.allclose(
        full.touch_pressure_pa(np.array([0.02])),
        table.touch_pressure_pa(np.array([0.02])),
        rtol=2e-3,
    )


def test_derivatives_are_consistent_and_signed(table):
    rng = np.random.default_rng(7)
    p = rng.uniform(3.0, 15.0, 200) * PSI
    s = rng.uniform(0.3, 0.9, 200) * table.apex_height_m(p)
    dp, ds = 1e-5 * p, 1e-7
    gain = table.force_gain_n_per_pa(p, s)
    k = table.normal_stiffness_n_per_m(p, s)
    fd_gain = (table.normal_force_n(p + dp, s) - table.normal_force_n(p - dp, s)) / (2 * dp)
    fd_k = -(table.normal_force_n(p, s + ds) - table.normal_force_n(p, s - ds)) / (2 * ds)
    assert np.allclose(gain, fd_gain, rtol=1e-5)
    assert np.allclose(k, fd_k, rtol=1e-4)
    assert np.all(gain > 0) and np.all(k > 0)


def test_full_model_derivatives(full, table):
    # a mid-range contact, a deep indentation (5 % of the free height) and one near first touch
    p = np.array([8.0, 15.0, 3.0]) * PSI
    s = np.array([0.02, 0.0, 0.0]) + np.array([0.0, 0.05, 0.97]) * table.apex_height_m(p)
    assert np.allclose(full.force_gain_n_per_pa(p, s), table.force_gain_n_per_pa(p, s), rtol=3e-2)
    assert np.allclose(
        full.normal_stiffness_n_per_m(p, s), table.normal_stiffness_n_per_m(p, s), rtol=5e-2
    )


def test_broadcasting_and_domain(table):
    p = np.array([3.0, 9.0, 15.0])[:, None] * PSI
    s = np.array([0.01, 0.02, 0.03, 0.2])
    f = table.normal_force_n(p, s)
    assert f.shape == (3, 4)
    assert np.all(np.diff(f, axis=1) <= 0)  # farther head, less force
    assert np.all(np.diff(f, axis=0) >= 0)  # more pressure, more force
    with pytest.raises(ActuatorDomainError, match="outside the actuator table"):
        table.normal_force_n(20 * PSI, 0.02)
    with pytest.raises(ActuatorDomainError, match="below the table's deepest indentation"):
        table.normal_force_n(15 * PSI, 1e-4)
    assert isinstance(ActuatorDomainError("x"), ValueError)


def test_unreinforced_iab_cannot_be_tabulated_to_15psi():
    with pytest.raises(ActuatorDomainError, match="snaps through at"):
        TabulatedActuator.build(make_energy("neo-hookean", {"mu": 7.2e4}), A, H, 0.0)


def test_sphere_head_contact_force_by_cap_equilibrium(full):
    # against a sphere the membrane wraps the head: F = P pi c^2 - 2 pi c t1 sin(psi_c) > P pi c^2
    m = full.membrane
    r = m.contact_state(np.array([6.0 * PSI]), np.array([0.02]), head_radius_m=0.08)
    f, c = float(r.normal_force_n[0]), float(r.contact_radius_m[0])
    assert f > 6.0 * PSI * math.pi * c**2
    assert f == pytest.approx(float(r.rim_force_n[0]), rel=3e-3)


def test_tabulated_gas_volume_matches_finite_differences_of_the_table(table):
    p = np.array([3.0, 6.0, 12.0]) * PSI
    h = table.apex_height_m(p)
    for s in (0.8 * h, 2.0 * h):  # in contact, and free
        g = table.gas_volume(p, s)
        d = 1e-5 * p
        fd = (table.volume_m3(p + d, s) - table.volume_m3(p - d, s)) / (2 * d)
        np.testing.assert_allclose(g.dvolume_dpressure_m3_per_pa, fd, rtol=1e-5)
        np.testing.assert_allclose(g.volume_m3, table.volume_m3(p, s), rtol=1e-14)
    assert np.all(table.gas_volume(p, 0.8 * h).in_contact)
    assert not np.any(table.gas_volume(p, 2.0 * h).in_contact)
