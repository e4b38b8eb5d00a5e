"""Skin pressure: the gauge pressure for a membrane IAB, force over area for a passive support."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MECHANISMS

from iabcli.grasp.skin import skin_pressure_pa, skin_pressures_pa


@pytest.fixture(scope="module")
def membrane():
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism

    return build_mechanism(load_layout(MECHANISMS / "paper-8iab.yaml")).actuators[0]


@pytest.mark.parametrize("p_pa", [10e3, 20e3, 40e3, 80e3])
@pytest.mark.parametrize("s_m", [0.006, 0.010, 0.014])
def test_membrane_patch_traction_equals_its_gauge_pressure(membrane, p_pa, s_m):
    """The tabulated membrane's own contact force over its own patch area is the gas pressure:
    the skin pressure model (gauge pressure) holds to the patch model's accuracy (< 0.1 %)."""
    f = float(membrane.normal_force_n(p_pa, s_m))
    c = float(membrane.contact_radius_m(p_pa, s_m))
    assert f / (np.pi * c * c) == pytest.approx(p_pa, rel=1e-3)
    assert skin_pressures_pa(np.array([p_pa]), np.array([f]))[0] == p_pa


def test_supports_press_with_force_over_area_and_lost_contacts_with_nothing():
    p = np.array([[20e3, 30e3, 0.0], [20e3, 30e3, 0.0]])
    f = np.array([[5.0, 0.0, 45.0], [5.0, 2.0, 30.0]])
    area = np.array([np.nan, np.nan, 0.008])
    out = skin_pressures_pa(p, f, area)
    np.testing.assert_allclose(out, [[20e3, 0.0, 45.0 / 0.008], [20e3, 30e3, 30.0 / 0.008]])


def test_mechanism_form_uses_the_actuated_mask():
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism

    mech = build_mechanism(load_layout(MECHANISMS / "headrest-8iab.yaml"))
    assert mech.actuated_mask.tolist() == [True] * 8 + [False]
    p = np.full(9, 10e3)
    f = np.full(9, 4.0)
    out = skin_pressure_pa(mech, p, f)
    np.testing.assert_allclose(out[:8], 10e3)
    assert out[8] == pytest.approx(4.0 / 80e-4)
