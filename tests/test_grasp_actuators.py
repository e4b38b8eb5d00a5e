"""The analytic dome actuator: derivatives against finite differences, monotonicity."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np

from iabcli.grasp.actuators import AnalyticDomeActuator, evaluate


def test_analytic_derivatives_match_finite_differences():
    a = AnalyticDomeActuator()
    p = np.linspace(5e3, 1.2e5, 9)
    s = np.linspace(0.005, 0.025, 9)
    hp, hs = 1.0, 1e-7
    dfdp = (a.normal_force_n(p + hp, s) - a.normal_force_n(p - hp, s)) / (2 * hp)
    dfds = (a.normal_force_n(p, s + hs) - a.normal_force_n(p, s - hs)) / (2 * hs)
    np.testing.assert_allclose(a.force_gain_n_per_pa(p, s), dfdp, rtol=1e-6)
    np.testing.assert_allclose(a.normal_stiffness_n_per_m(p, s), -dfds, rtol=1e-5)
    np.testing.assert_allclose(np.pi * a.contact_radius_m(p, s) ** 2 * p, a.normal_force_n(p, s),
                               rtol=1e-12)


def test_force_rises_with_pressure_and_falls_with_standoff():
    a = AnalyticDomeActuator()
    p = np.linspace(1e3, 1.5e5, 50)
    assert np.all(np.diff(a.normal_force_n(p, 0.012)) > 0)
    s = np.linspace(0.0, 0.04, 50)
    assert np.all(np.diff(a.normal_force_n(6e4, s)) < 0)


def test_evaluate_calls_one_actuator_per_contact():
    acts = [AnalyticDomeActuator(), AnalyticDomeActuator(disc_radius_m=0.04)]
    f = evaluate(acts, "normal_force_n", [5e4, 5e4], [0.01, 0.01])
    assert f[1] > f[0] and f.shape == (2,)
