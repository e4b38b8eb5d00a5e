"""The simulate workflow's closed-loop settings: the true head's model errors."""

from __future__ import annotations

import numpy as np
import pytest
from test_control_fixtures import ellipsoid_mechanism

from iabcli.control.plant import build_plant
from iabcli.control.runs import ClosedLoopSettings


@pytest.fixture(scope="module")
def plant():
    return build_plant(ellipsoid_mechanism())


def test_per_iab_gain_errors_are_seeded_normal_factors():
    """(1 + model_error)(1 + sd N(0, 1)) per IAB: the same seed gives the same factors, another
    seed others; over many IABs their spread is the requested one."""
    a = ClosedLoopSettings(gain_error_sd=0.2, model_seed=0).force_factors(8)
    assert np.array_equal(a, ClosedLoopSettings(gain_error_sd=0.2, model_seed=0).force_factors(8))
    assert not np.array_equal(
        a, ClosedLoopSettings(gain_error_sd=0.2, model_seed=1).force_factors(8)
    )
    rng = np.random.default_rng(0)
    assert np.allclose(a, 1.0 + 0.2 * rng.standard_normal(8), rtol=0, atol=1e-15)
    many = ClosedLoopSettings(gain_error_sd=0.2, model_error=0.1, model_seed=5).force_factors(20000)
    assert abs(np.mean(many) - 1.1) < 0.01
    assert abs(np.std(many) / 1.1 - 0.2) < 0.01
    assert np.all(ClosedLoopSettings().force_factors(8) == 1.0)


def test_true_head_carries_the_gain_damping_and_friction_errors(plant):
    st = ClosedLoopSettings(gain_error_sd=0.2, damping_error=-0.4, friction_error=0.3, model_seed=2)
    truth = st.true_plant(plant)
    p, s = plant.operating_pressures_pa, plant.standoff_m
    ratio = truth.actuators_eval.normal_force_n(p, s) / plant.actuators_eval.normal_force_n(p, s)
    want = np.where(plant.actuated_mask, st.force_factors(plant.n), 1.0)
    assert np.allclose(ratio, want, rtol=1e-12)
    assert truth.damping_ratio == pytest.approx(0.6 * plant.damping_ratio, rel=1e-12)
    w1 = 2 * np.pi * truth.natural_frequencies_hz().min()  # the true head's slowest mode
    assert truth.damping_beta_s == pytest.approx(2 * truth.damping_ratio / w1, rel=1e-9)
    assert truth.friction == pytest.approx(1.3 * plant.friction, rel=1e-12)
    # the controller's model is untouched
    assert np.array_equal(
        plant.actuators_eval.normal_force_n(p, s),
        build_plant(ellipsoid_mechanism()).actuators_eval.normal_force_n(p, s),
    )
