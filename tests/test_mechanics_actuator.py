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


@pytest.fixture(scope="module", params=["dragon-skin-10", "dragon-skin-10-sorotoki"])
def energy(request):
    from iabcli.layout.materials import material_energy

    # the default (measured-curve Ogden fit, shear modulus 49.7 kPa) and the former, stiffer
    # SOROTOKI Yeoh set (72 kPa): the table must meet its documented accuracy on both
    return material_energy(request.param)


@pytest.fixture(scope="module")
def table(energy):
    # through the run's own table cache (tests/conftest.py; never the user's): the default
    # material's table is the one `iab analyze` of the bundled layouts solves, so it is solved
    # once per run (a loaded table evaluates bit-identically: tests/test_cache_table_store.py)
    from iabcli.cache import install_default_store

    install_default_store()  # as every layout-built table does ($IAB_CACHE_DIR: the run's)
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
    s = table.apex_height_m(np.array([1.0, 5.0, 12.0]) * PSI)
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


def test_documented_accuracy_against_the_full_solution(table, full):
    # Deep indentation (the former grid's worst case: 9 % stiffness error on the default),
    # mid-range and near first touch, at grid (16 psi) and off-grid pressures, against the full
    # solution (1.5 times finer mesh): force <= 0.5 % up to u = 0.9 and <= 1 % within 3 % of
    # first touch (where F -> 0 and the two meshes resolve the small patch differently),
    # stiffness <= 2.5 %, gain and patch radius <= 3 % / 0.5 %.
    p = np.array([15.0, 16.0, 12.5, 6.0, 2.2, 0.5, 3.0]) * PSI
    u = np.array([0.05, table.u_min + 0.01, 0.3, 0.6, 0.15, 0.9, 0.97])
    s = u * table.apex_height_m(p)
    # one batch of full solves: the points and their forward-difference neighbours (relative
    # steps 1e-4: the truncation error, about 1e-4 of the derivative, is 250 times below the
    # 2.5 % / 3 % tolerances; central differences would cost two more solves per point)
    dp, ds = 1e-4 * p, 1e-4 * s
    ref = full.solve(np.stack([p, p + dp, p]), np.stack([s, s, s + ds]))
    fb = ref.normal_force_n
    gain_ref = (fb[1] - fb[0]) / dp
    k_ref = -(fb[2] - fb[0]) / ds
    assert np.all(ref.in_contact)
    f_tab = table.normal_force_n(p, s)
    f_ref = fb[0]
    np.testing.assert_allclose(f_tab[:-1], f_ref[:-1], rtol=5e-3)
    np.testing.assert_allclose(f_tab[-1], f_ref[-1], rtol=1e-2)
    np.testing.assert_allclose(table.normal_stiffness_n_per_m(p, s), k_ref, rtol=2.5e-2)
    np.testing.assert_allclose(table.force_gain_n_per_pa(p, s), gain_ref, rtol=3e-2)
    np.testing.assert_allclose(table.contact_radius_m(p, s), ref.contact_radius_m[0], rtol=5e-3)
    # the full solution satisfies the clamp equilibrium (to 3e-3 of P pi a^2)
    assert np.max(np.abs(ref.rim_force_n[0] - f_ref) / (p * math.pi * A**2)) < 3e-3
    st = table.apex_height_m(np.array([4.0]) * PSI)
    np.testing.assert_allclose(full.touch_pressure_pa(st), table.touch_pressure_pa(st), rtol=2e-3)


def test_domain_edges_are_inside_and_beyond_them_raises(table):
    lo, hi = table.p_min_pa, table.p_max_pa
    p = np.array([lo, hi])
    h = table.apex_height_m(p)
    deep = table.u_min * (1.0 + 1e-9) * h
    f = table.normal_force_n(p, deep)
    k = table.normal_stiffness_n_per_m(p, deep)
    assert np.all(np.isfinite(f)) and np.all(f > 0.0) and np.all(np.isfinite(k))
    for bad_p in (lo * (1.0 - 1e-9), hi * (1.0 + 1e-9)):
        with pytest.raises(ActuatorDomainError, match="outside the actuator table"):
            table.normal_force_n(bad_p, 1.0)
        with pytest.raises(ActuatorDomainError, match="outside the actuator table"):
            table.normal_stiffness_n_per_m(bad_p, 1.0)
    for q, hq in zip(p, h, strict=True):
        with pytest.raises(ActuatorDomainError, match="deepest indentation"):
            table.force_gain_n_per_pa(q, table.u_min * (1.0 - 1e-6) * hq)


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


def _same_bits(got, want) -> bool:
    """The same type, shape and bytes (signed zeros included), not merely close."""
    g, w = np.asarray(got), np.asarray(want)
    return type(got) is type(want) and g.shape == w.shape and g.tobytes() == w.tobytes()


def test_combined_evaluation_is_the_three_methods_bit_for_bit(table):
    h = table.apex_height_m(np.array([3.0, 9.0, 15.0]) * PSI)
    cases = [
        (9 * PSI, 0.8 * h[1]),  # scalars, in contact
        (np.array([3.0, 9.0, 15.0]) * PSI, np.array([0.9, 0.75, 0.8]) * h),  # all in contact
        (np.array([3.0, 9.0, 15.0]) * PSI, np.array([0.9, 1.2, 0.8]) * h),  # one not touching
        (np.array([3.0, 9.0, 15.0])[:, None] * PSI, np.array([0.01, 0.02, 0.03, 0.2])),
        (np.array([9.0, 15.0])[:, None] * PSI, np.array([0.5, 0.6, 0.7]) * h[1]),  # 2-D, touching
        (np.array([3.0, 9.0, 15.0]) * PSI, 0.2),  # nothing touching
        (np.zeros(0), np.zeros(0)),
    ]
    for p, s in cases:
        f, k, g = table.force_stiffness_gain(p, s)
        assert _same_bits(f, table.normal_force_n(p, s))
        assert _same_bits(k, table.normal_stiffness_n_per_m(p, s))
        assert _same_bits(g, table.force_gain_n_per_pa(p, s))


def test_every_evaluation_refuses_the_same_states_with_the_same_message(table):
    # the in-domain fast path must not change which error a state outside the domain gets
    bad = [
        (20 * PSI, 0.02, "outside the actuator table"),
        (np.array([9 * PSI, np.nan]), 0.02, "pressure must be finite"),
        (np.array([9 * PSI, -1.0]), 0.02, "outside the actuator table"),
        (9 * PSI, np.array([0.02, np.nan]), "standoff must be finite"),
        (9 * PSI, np.array([0.02, np.inf]), "standoff must be finite"),
        (9 * PSI, -np.inf, "standoff must be finite"),
        (15 * PSI, np.array([0.02, 1e-4]), "below the table's deepest indentation"),
    ]
    methods = (
        table.normal_force_n,
        table.normal_stiffness_n_per_m,
        table.force_gain_n_per_pa,
        table.contact_radius_m,
        table.force_stiffness_gain,
    )
    for p, s, msg in bad:
        seen = set()
        for method in methods:
            with pytest.raises(ActuatorDomainError, match=msg) as err:
                method(p, s)
            seen.add(str(err.value))
        assert len(seen) == 1, seen


def test_all_touching_states_evaluate_as_in_a_mixed_batch(table):
    # every state touching takes the direct spline call, a batch with a free state the masked
    # gather/scatter: the touching states' values are the same bits either way
    p = np.array([3.0, 6.0, 9.0, 12.0, 15.0]) * PSI
    s = np.array([0.9, 0.8, 0.7, 0.6, 0.5]) * table.apex_height_m(p)
    p_mixed, s_mixed = np.append(p, 9 * PSI), np.append(s, 0.2)
    for method in (
        table.normal_force_n,
        table.normal_stiffness_n_per_m,
        table.force_gain_n_per_pa,
        table.contact_radius_m,
    ):
        alone, mixed = method(p, s), method(p_mixed, s_mixed)
        assert mixed[-1] == 0.0 and alone.tobytes() == mixed[:-1].tobytes()
    for alone, mixed in zip(
        table.force_stiffness_gain(p, s), table.force_stiffness_gain(p_mixed, s_mixed), strict=True
    ):
        assert alone.tobytes() == mixed[:-1].tobytes()
