"""Ring-stiffness interpolation between actuator tables, against a table solved directly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iabcli.grasp.actuators import AnalyticDomeActuator
from iabcli.synthesis.ring_stiffness import (
    PressureBandedActuator,
    RingFamily,
    RingInterpolatedActuator,
)
from iabcli.synthesis.size_synthesis import ScaledActuator

C4_LO, C4_HI = 1.0e6, math.sqrt(2.0) * 1.0e6  # the family's node spacing (ratio sqrt 2)
C4_MID = math.sqrt(C4_LO * C4_HI)  # the worst place: half-way in log C4
METHODS = ("normal_force_n", "force_gain_n_per_pa", "normal_stiffness_n_per_m", "contact_radius_m")


@pytest.fixture(scope="module")
def tables():
    """Dragon Skin 10 discs of the paper's size at three ring stiffnesses (coarse grids, so the
    three solves stay short; all three on the same grid)."""
    from iabcli.layout.materials import energy_of
    from iabcli.layout.model import resolve_material
    from iabcli.mechanics.actuator import TabulatedActuator
    from iabcli.mechanics.table_cache import active_store

    energy = energy_of(resolve_material({}, "dragon-skin-10"))
    return {
        c4: TabulatedActuator.build(
            energy, 0.0275, 0.0025, c4, pressure_range_pa=(5e3, 104e3),
            n_pressure=12, n_contact=16, n_standoff=24, store=active_store(),
        )
        for c4 in (C4_LO, C4_MID, C4_HI)
    }  # fmt: skip


def test_interpolation_matches_a_table_solved_at_the_intermediate_stiffness(tables):
    fam = RingFamily((C4_LO, C4_HI), (tables[C4_LO], tables[C4_HI]), 0.0275, 0.0025)
    ri, direct = fam.at(C4_MID), tables[C4_MID]
    assert isinstance(ri, RingInterpolatedActuator) and ri.weight == pytest.approx(0.5)
    p = np.geomspace(6e3, 103e3, 25)
    np.testing.assert_allclose(ri.apex_height_m(p), direct.apex_height_m(p), rtol=0.01)
    # measured at this spacing: force 3.9 %, gain 3.2 %, stiffness 2.0 %, patch radius 1.8 %
    # (at u = s/h = 0.8; medians below 0.4 %); deeper indentations are closer
    tol = {
        "normal_force_n": 0.05,
        "force_gain_n_per_pa": 0.04,
        "normal_stiffness_n_per_m": 0.03,
        "contact_radius_m": 0.03,
    }
    for u in (0.8, 0.6, 0.4):
        s = u * direct.apex_height_m(p)
        for meth in METHODS:
            got, ref = getattr(ri, meth)(p, s), getattr(direct, meth)(p, s)
            np.testing.assert_allclose(got, ref, rtol=tol[meth], err_msg=f"{meth} at u={u}")
    # and the interpolation is much closer than either neighbouring table
    s = 0.6 * direct.apex_height_m(p)
    ref = direct.normal_force_n(p, s)
    err = np.max(np.abs(ri.normal_force_n(p, s) / ref - 1))
    for c4 in (C4_LO, C4_HI):
        assert err < 0.5 * np.max(np.abs(tables[c4].normal_force_n(p, s) / ref - 1))


def test_nodes_are_the_tables_and_derivatives_are_those_of_the_force(tables):
    fam = RingFamily((C4_LO, C4_HI), (tables[C4_LO], tables[C4_HI]), 0.0275, 0.0025)
    assert fam.at(C4_LO) is tables[C4_LO] and fam.at(C4_HI) is tables[C4_HI]
    with pytest.raises(ValueError, match="outside the tables"):
        fam.at(0.9e6)
    ri = fam.at(C4_MID)
    p = np.geomspace(10e3, 90e3, 9)
    s = 0.6 * ri.apex_height_m(p)
    dp, ds = 1e-3 * p, 1e-6
    gain = (ri.normal_force_n(p + dp, s) - ri.normal_force_n(p - dp, s)) / (2 * dp)
    stiff = -(ri.normal_force_n(p, s + ds) - ri.normal_force_n(p, s - ds)) / (2 * ds)
    np.testing.assert_allclose(ri.force_gain_n_per_pa(p, s), gain, rtol=1e-4)
    np.testing.assert_allclose(ri.normal_stiffness_n_per_m(p, s), stiff, rtol=1e-4)
    # sized actuators scale the interpolated reference table by membrane similarity
    big = fam.actuator(0.033, 0.0028, C4_MID)
    assert isinstance(big, ScaledActuator) and big.base_radius_m == 0.0275
    ra, rh = 0.033 / 0.0275, 0.0028 / 0.0025
    np.testing.assert_allclose(
        big.normal_force_n(p * rh / ra, s * ra), ra * rh * ri.normal_force_n(p, s), rtol=1e-12
    )


def test_family_refuses_bad_nodes():
    a = AnalyticDomeActuator()
    with pytest.raises(ValueError, match="ascending"):
        RingFamily((2e6, 1e6), (a, a), 0.0275, 0.0025)
    with pytest.raises(ValueError, match="one table per"):
        RingFamily((1e6,), (a, a), 0.0275, 0.0025)


def test_pressure_bands_dispatch_each_pressure_to_its_table():
    low, mid, high = (AnalyticDomeActuator(height_pressure_pa=v) for v in (10e3, 40e3, 80e3))
    banded = PressureBandedActuator((low, mid, high), (2e3, 100e3))
    p = np.array([1e3, 2e3, 50e3, 100e3, 120e3])
    s = np.full(5, 0.01)
    want = [low, mid, mid, high, high]
    for meth in METHODS:
        got = getattr(banded, meth)(p, s)
        ref = [getattr(t, meth)(p[i], s[i]) for i, t in enumerate(want)]
        np.testing.assert_allclose(got, ref, rtol=1e-14)
    with pytest.raises(ValueError, match="split"):
        PressureBandedActuator((low, mid), (5e3, 1e3))
