"""Size synthesis: membrane-similarity actuator scaling, seeded reproducible optimisation."""

from __future__ import annotations

import numpy as np
from test_synthesis_problem import ellipsoid_problem, head24_sites

from iabcli.grasp.actuators import AnalyticDomeActuator
from iabcli.synthesis import ScaledActuator, scaled_actuator, size_synthesis
from iabcli.synthesis.size_synthesis import _Design, _SizeObjective

SIX = [
    "occiput-low-L",
    "occiput-low-R",
    "forehead-L",
    "forehead-R",
    "temple-high-L",
    "temple-high-R",
]


def test_scaled_actuator_identity_and_derivatives():
    base = AnalyticDomeActuator()
    same = scaled_actuator(base, 0.0275, 0.0025, 0.0275, 0.0025)
    p, s = np.linspace(20e3, 100e3, 7), np.full(7, 0.012)
    for meth in (
        "normal_force_n",
        "force_gain_n_per_pa",
        "normal_stiffness_n_per_m",
        "contact_radius_m",
    ):
        np.testing.assert_allclose(getattr(same, meth)(p, s), getattr(base, meth)(p, s), rtol=1e-12)
    big = scaled_actuator(base, 0.0275, 0.0025, 0.033, 0.0021)
    assert isinstance(big, ScaledActuator)
    # the chain-rule factors: gain = dF/dP, stiffness = -dF/ds
    hp, hs = 1.0, 1e-7
    dfdp = (big.normal_force_n(p + hp, s) - big.normal_force_n(p - hp, s)) / (2 * hp)
    dfds = (big.normal_force_n(p, s + hs) - big.normal_force_n(p, s - hs)) / (2 * hs)
    np.testing.assert_allclose(big.force_gain_n_per_pa(p, s), dfdp, rtol=1e-5)
    np.testing.assert_allclose(big.normal_stiffness_n_per_m(p, s), -dfds, rtol=1e-5)
    # similarity: same p a/H and s/a give force in proportion to H a
    ra, rh = 0.033 / 0.0275, 0.0021 / 0.0025
    np.testing.assert_allclose(
        big.normal_force_n(p * rh / ra, s * ra), ra * rh * base.normal_force_n(p, s), rtol=1e-12
    )
    # rescaling a scaled model starts again from the base
    again = scaled_actuator(big, 0.033, 0.0021, 0.03, 0.0025)
    assert again.base is base and again.base_radius_m == 0.0275


def test_size_synthesis_is_reproducible_feasible_and_no_worse():
    ids = head24_sites()[0]
    prob = ellipsoid_problem([ids.index(x) for x in SIX], standoff_range_m=(0.008, 0.014))
    a = size_synthesis(prob, range(6), seed=7, starts=2, max_evaluations=120)
    b = size_synthesis(prob, range(6), seed=7, starts=2, max_evaluations=120)
    np.testing.assert_array_equal(a.radius_m, b.radius_m)
    np.testing.assert_array_equal(a.thickness_m, b.thickness_m)
    np.testing.assert_array_equal(a.standoff_m, b.standoff_m)
    assert a.score_after >= a.score_before
    lo, hi = prob.radius_range_m
    assert np.all((a.radius_m >= lo - 1e-12) & (a.radius_m <= hi + 1e-12))
    lo, hi = prob.thickness_range_m
    assert np.all((a.thickness_m >= lo - 1e-12) & (a.thickness_m <= hi + 1e-12))
    assert np.all((a.standoff_m >= 0.008 - 1e-12) & (a.standoff_m <= 0.014 + 1e-12))
    # the chosen sizes meet every requirement when evaluated afresh
    m = prob.sites
    ok, score, metrics = _SizeObjective(prob, range(6)).evaluate(
        _Design(a.radius_m, a.thickness_m, a.standoff_m, None, m.p_min_pa, m.p_max_pa)
    )
    assert ok and np.isclose(score, a.score_after)
    assert "hold_pressures_kpa" in metrics
