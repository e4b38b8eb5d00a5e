"""The analytic dome actuator: derivatives against finite differences, monotonicity."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from test_control_fixtures import ThreeMethodsOnly

from iabcli.grasp.actuators import (
    AnalyticDomeActuator,
    PassiveSupport,
    force_stiffness_gain,
    normal_forces_n,
)


def test_analytic_derivatives_match_finite_differences():
    a = AnalyticDomeActuator()
    p = np.linspace(5e3, 1.2e5, 9)
    s = np.linspace(0.005, 0.025, 9)
    hp, hs = 1.0, 1e-7
    dfdp = (a.normal_force_n(p + hp, s) - a.normal_force_n(p - hp, s)) / (2 * hp)
    dfds = (a.normal_force_n(p, s + hs) - a.normal_force_n(p, s - hs)) / (2 * hs)
    np.testing.assert_allclose(a.force_gain_n_per_pa(p, s), dfdp, rtol=1e-6)
    np.testing.assert_allclose(a.normal_stiffness_n_per_m(p, s), -dfds, rtol=1e-5)
    np.testing.assert_allclose(
        np.pi * a.contact_radius_m(p, s) ** 2 * p, a.normal_force_n(p, s), rtol=1e-12
    )


def test_every_method_is_the_closed_forms_bit_for_bit():
    # the force alone skips the derivatives' terms, the derivatives share the force's pieces:
    # each method's value is the closed forms written out in full (the class docstring's)
    rng = np.random.default_rng(3)
    for a in (AnalyticDomeActuator(), AnalyticDomeActuator(0.04, 0.02, 25e3, 0.003)):
        p = rng.uniform(0.0, 1.5e5, (7, 5))
        s = rng.uniform(-0.01, 0.05, (7, 5))
        h = a.max_height_m * (1.0 - np.exp(-p / a.height_pressure_pa))
        dh = a.max_height_m * np.exp(-p / a.height_pressure_pa) / a.height_pressure_pa
        x = (h - s) / a.overlap_scale_m
        sp = np.logaddexp(0.0, x)
        phi = sp / (1.0 + sp)
        dphi = 0.5 * (1.0 + np.tanh(0.5 * x)) / (1.0 + sp) ** 2
        a0 = np.pi * a.disc_radius_m**2
        force = p * a0 * phi
        stiffness = p * a0 * dphi / a.overlap_scale_m
        gain = a0 * phi + p * a0 * dphi * dh / a.overlap_scale_m
        for got in (a.normal_force_n(p, s), a.force_stiffness_gain(p, s)[0]):
            assert got.tobytes() == force.tobytes()
        for got in (a.normal_stiffness_n_per_m(p, s), a.force_stiffness_gain(p, s)[1]):
            assert got.tobytes() == stiffness.tobytes()
        for got in (a.force_gain_n_per_pa(p, s), a.force_stiffness_gain(p, s)[2]):
            assert got.tobytes() == gain.tobytes()
        assert a.contact_radius_m(p, s).tobytes() == np.sqrt(a0 * phi / np.pi).tobytes()
        assert np.float64(a.normal_force_n(3e4, 0.01)).tobytes() == (
            a.normal_force_n(np.array([3e4]), np.array([0.01]))[0].tobytes()
        )


def test_force_rises_with_pressure_and_falls_with_standoff():
    a = AnalyticDomeActuator()
    p = np.linspace(1e3, 1.5e5, 50)
    assert np.all(np.diff(a.normal_force_n(p, 0.012)) > 0)
    s = np.linspace(0.0, 0.04, 50)
    assert np.all(np.diff(a.normal_force_n(6e4, s)) < 0)


def test_evaluate_calls_one_actuator_per_contact():
    acts = [AnalyticDomeActuator(), AnalyticDomeActuator(disc_radius_m=0.04)]
    f = normal_forces_n(acts, [5e4, 5e4], [0.01, 0.01])
    assert f[1] > f[0] and f.shape == (2,)


class _Limited(AnalyticDomeActuator):
    """The analytic model with a domain: refuses P above 12 psi · (s / 12 mm)."""

    def normal_force_n(self, pressure_pa, standoff_m):
        if np.any(np.asarray(pressure_pa) > 12 * 6894.757 * np.asarray(standoff_m) / 0.012):
            raise ValueError("outside the tabulated domain")
        return super().normal_force_n(pressure_pa, standoff_m)


def test_usable_pressure_range_shrinks_to_the_model_domain():
    from iabcli.grasp.actuators import usable_pressure_range

    psi = 6894.757
    lo, hi = usable_pressure_range(
        [_Limited(), AnalyticDomeActuator()], [0.012, 0.012], 3 * psi, 15 * psi
    )
    np.testing.assert_allclose(lo, 3 * psi)
    assert hi[0] == pytest.approx(12 * psi, rel=1e-9) and hi[1] == 15 * psi
    lo, hi = usable_pressure_range([_Limited()], [0.001], 3 * psi, 15 * psi)
    assert np.isnan(lo[0]) and np.isnan(hi[0])


def test_analysis_reports_shrunk_limits_and_refuses_unusable_iabs():
    from test_grasp_fixtures import paper_like_ellipsoid

    from iabcli.errors import InputError
    from iabcli.grasp import analyze_contacts

    psi = 6894.757
    pts, fr, s, acts = paper_like_ellipsoid()
    acts = [_Limited(), *acts[1:]]
    a = analyze_contacts(pts, fr, s, "soft-finger", 0.5, None, acts, 3 * psi, 15 * psi, 5.0)
    assert a.pressure_max_pa[0] == pytest.approx(12 * psi, rel=1e-9)
    assert a.notes and a.notes[0].startswith("IAB 0: maximum pressure reduced to 82.74 kPa")
    assert a.operating.pressures_pa[0] <= 12 * psi + 1e-6
    s2 = s.copy()
    s2[0] = 0.001
    with pytest.raises(InputError, match=r"^iabs\[0\]: the actuator model accepts no pressure"):
        analyze_contacts(pts, fr, s2, "soft-finger", 0.5, None, acts, 3 * psi, 15 * psi, 5.0)


def test_typed_evaluators_take_leading_batch_axes():
    from iabcli.grasp.actuators import (
        contact_radii_m,
        evaluate,
        force_gains_n_per_pa,
        normal_forces_n,
        normal_stiffnesses_n_per_m,
    )

    acts = [AnalyticDomeActuator(), AnalyticDomeActuator(disc_radius_m=0.03)]
    p = np.array([[20e3, 30e3], [40e3, 50e3], [60e3, 70e3]])
    s = np.array([0.012, 0.015])
    for fn, name in (
        (normal_forces_n, "normal_force_n"),
        (force_gains_n_per_pa, "force_gain_n_per_pa"),
        (normal_stiffnesses_n_per_m, "normal_stiffness_n_per_m"),
        (contact_radii_m, "contact_radius_m"),
    ):
        out = fn(acts, p, s)
        assert out.shape == (3, 2)
        want = [[getattr(a, name)(p[b, i], s[i]) for i, a in enumerate(acts)] for b in range(3)]
        np.testing.assert_allclose(out, want, rtol=1e-14)
        with pytest.warns(DeprecationWarning):
            np.testing.assert_allclose(evaluate(acts, name, p[0], s), out[0], rtol=1e-14)
    with pytest.raises(ValueError, match="last axis of 2 contacts"):
        normal_forces_n(acts, np.ones(3), np.ones(3))


@pytest.mark.parametrize("batch", [(), (3,)])
def test_contacts_sharing_a_model_are_one_call_with_the_per_contact_values(batch, monkeypatch):
    from iabcli.grasp.actuators import (
        contact_radii_m,
        force_gains_n_per_pa,
        normal_stiffnesses_n_per_m,
    )

    # six contacts: three equal domes (separate objects), a larger one twice (one object), and
    # a subclass instance (unequal to the plain dome: a group of its own)
    big = AnalyticDomeActuator(disc_radius_m=0.035)
    acts = [AnalyticDomeActuator() for _ in range(3)] + [big, big, _Limited()]
    rng = np.random.default_rng(11)
    p = rng.uniform(10e3, 60e3, (*batch, 6))
    s = rng.uniform(0.012, 0.02, (*batch, 6))
    for fn, name in (
        (normal_forces_n, "normal_force_n"),
        (force_gains_n_per_pa, "force_gain_n_per_pa"),
        (normal_stiffnesses_n_per_m, "normal_stiffness_n_per_m"),
        (contact_radii_m, "contact_radius_m"),
    ):
        want = np.stack(
            [np.asarray(getattr(a, name)(p[..., i], s[..., i])) for i, a in enumerate(acts)], -1
        )
        calls = []
        original = getattr(AnalyticDomeActuator, name)

        def counted(self, pressure_pa, standoff_m, original=original, calls=calls):
            calls.append(np.shape(pressure_pa))
            return original(self, pressure_pa, standoff_m)

        with monkeypatch.context() as m:
            m.setattr(AnalyticDomeActuator, name, counted)
            got = fn(acts, p, s)
        np.testing.assert_array_equal(got, want)  # the same arithmetic, element by element
        # the equal domes and the shared object are one call each
        assert (*batch, 3) in calls and (*batch, 2) in calls


def test_a_shared_model_outside_its_domain_raises_the_per_contact_error():
    # one contact of a shared group outside the model's domain: the grouped call fails, and
    # the per-contact calls raise the same error as before the grouping
    lim = _Limited()
    with pytest.raises(ValueError, match="outside the tabulated domain"):
        normal_forces_n([lim, lim], [10e3, 2e5], [0.012, 0.012])


def _same_bits(got, want) -> bool:
    g, w = np.asarray(got), np.asarray(want)
    return g.dtype == w.dtype and g.shape == w.shape and g.tobytes() == w.tobytes()


@pytest.mark.parametrize(
    "model",
    [
        AnalyticDomeActuator(),
        AnalyticDomeActuator(disc_radius_m=0.035, overlap_scale_m=0.002),
        PassiveSupport(0.02, (0.002, 0.005), (4.0, 34.0), 0.05),
        ThreeMethodsOnly(),
    ],
    ids=["dome", "dome-2", "support", "no-combined-method"],
)
def test_combined_evaluation_is_the_three_methods_bit_for_bit(model):
    rng = np.random.default_rng(3)
    for p, s in (
        (4e4, 0.014),
        (rng.uniform(1e4, 9e4, 7), rng.uniform(0.005, 0.03, 7)),
        (rng.uniform(1e4, 9e4, (3, 1)), rng.uniform(0.005, 0.03, 5)),
        (np.zeros(0), np.zeros(0)),
    ):
        f, k, g = force_stiffness_gain(model, p, s)
        assert _same_bits(f, model.normal_force_n(p, s))
        assert _same_bits(k, model.normal_stiffness_n_per_m(p, s))
        assert _same_bits(g, model.force_gain_n_per_pa(p, s))
        if hasattr(model, "force_stiffness_gain"):  # the helper calls the model's own
            for a, b in zip(model.force_stiffness_gain(p, s), (f, k, g), strict=True):
                assert _same_bits(a, b)
