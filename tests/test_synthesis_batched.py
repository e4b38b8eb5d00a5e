"""evaluate_grouped: one model call per distinct table or closed-form model, the same values as
the per-IAB calls (element by element)."""

from __future__ import annotations

import numpy as np
import pytest

from iabcli.grasp.actuators import AnalyticDomeActuator
from iabcli.synthesis.batched import METHODS, evaluate_grouped


@pytest.mark.parametrize("method", sorted(METHODS))
def test_equal_closed_form_models_are_one_call_with_the_per_iab_values(method, monkeypatch):
    # six sites with models equal by value (separate objects, as a layout builds them), two of
    # a different size
    acts = [AnalyticDomeActuator() for _ in range(4)]
    acts += [AnalyticDomeActuator(disc_radius_m=0.03) for _ in range(2)]
    rng = np.random.default_rng(3)
    p = rng.uniform(5e3, 100e3, 6)
    s = rng.uniform(0.005, 0.02, 6)
    per_iab = np.array([float(getattr(a, method)(p[i], s[i])) for i, a in enumerate(acts)])
    calls = []
    original = getattr(AnalyticDomeActuator, method)

    def counted(self, pressure_pa, standoff_m):
        calls.append(np.size(pressure_pa))
        return original(self, pressure_pa, standoff_m)

    monkeypatch.setattr(AnalyticDomeActuator, method, counted)
    got = evaluate_grouped(acts, method, p, s)
    np.testing.assert_array_equal(got, per_iab)
    assert sorted(calls) == [2, 4]  # one call per distinct model


def test_grouped_models_built_once_give_evaluate_grouped_bit_for_bit():
    from iabcli.synthesis.batched import GroupedModels
    from iabcli.synthesis.exact import pressures_for_forces
    from iabcli.synthesis.size_synthesis import ScaledActuator

    base = AnalyticDomeActuator()
    acts = [
        ScaledActuator(AnalyticDomeActuator(), 0.0275, 0.0025, r, h)
        for r, h in ((0.0275, 0.0025), (0.03, 0.0025), (0.025, 0.003))
    ] + [base, AnalyticDomeActuator(disc_radius_m=0.03)]
    rng = np.random.default_rng(5)
    p, s = rng.uniform(5e3, 90e3, 5), rng.uniform(0.008, 0.02, 5)
    models = GroupedModels(acts)
    assert len(models.groups) == 3  # the scaled IABs share one base call; two plain domes
    for method in sorted(METHODS):
        # each IAB's own model, one state at a time (the scaled ones map their own arguments)
        per_iab = np.array([float(getattr(a, method)(p[i], s[i])) for i, a in enumerate(acts)])
        got = models.evaluate(method, p, s)
        assert got.tobytes() == per_iab.tobytes(), method
        # one value for every IAB is broadcast, a (k,) array taken as it is
        one = np.array([float(getattr(a, method)(p[0], s[i])) for i, a in enumerate(acts)])
        assert models.evaluate(method, p[0], s).tobytes() == one.tobytes(), method
        assert evaluate_grouped(acts, method, p, s).tobytes() == got.tobytes(), method
    f = 0.7 * evaluate_grouped(acts, "normal_force_n", p, s)
    np.testing.assert_array_equal(
        pressures_for_forces(models, s, f, 1e3, 1e5), pressures_for_forces(acts, s, f, 1e3, 1e5)
    )
