"""The contact plant: analytic derivatives, conservative forces, agreement with the grasp core."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_control_fixtures import (
    ThreeMethodsOnly,
    ellipsoid_mechanism,
    sphere_plant_and_statics,
)

from iabcli.control.plant import (
    PlantError,
    _rotation_matrix,
    build_plant,
    left_jacobian,
    left_jacobian_inverse,
    with_damping,
    with_force_error,
)
from iabcli.grasp.actuators import contact_radii_m, force_gains_n_per_pa, normal_stiffnesses_n_per_m
from iabcli.grasp.linear_model import linear_model
from iabcli.grasp.matrix import grasp_matrix

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def plant():
    return build_plant(ellipsoid_mechanism())


@pytest.fixture(scope="module")
def oblique():
    return build_plant(ellipsoid_mechanism(tilt_axes=True))


def _random_state(p, scale=1.0):
    u = RNG.normal(size=6) * np.r_[[1e-3] * 3, [0.02] * 3] * scale
    return u, p.operating_pressures_pa + RNG.normal(size=p.n) * 2e3


@pytest.mark.parametrize("which", ["plant", "oblique"])
def test_analytic_derivatives_match_central_differences(which, request):
    p = request.getfixturevalue(which)
    u, P = _random_state(p)
    lin = p.linearise(u, P)
    h = 1e-7
    jac = np.column_stack(
        [(p.wrench(u + e, P) - p.wrench(u - e, P)) / (2 * h) for e in h * np.eye(6)]
    )
    assert np.allclose(lin.dw_du, jac, rtol=0, atol=1e-6 * np.abs(jac).max())
    jp = np.column_stack([(p.wrench(u, P + e) - p.wrench(u, P - e)) / 2.0 for e in np.eye(p.n)])
    assert np.allclose(lin.dw_dp, jp, rtol=0, atol=1e-6 * np.abs(jp).max())

    def comp(uu):
        c = p.contact_state(uu, P)
        return np.column_stack([c.tangential_n, c.normal_n, c.torsion_nm])

    dc = np.stack([(comp(u + e) - comp(u - e)) / (2 * h) for e in h * np.eye(6)], axis=-1)
    assert np.allclose(lin.dcontact_du, dc, rtol=0, atol=1e-6 * np.abs(dc).max())


@pytest.mark.parametrize("which", ["plant", "oblique"])
def test_forces_are_the_gradient_of_the_potential(which, request):
    """Conservative contacts: −∂V/∂u equals the generalised force of the wrench."""
    p = request.getfixturevalue(which)
    u, P = _random_state(p, 2.0)
    h = 1e-7
    grad = np.array(
        [
            -(p.potential_energy(u + e, P) - p.potential_energy(u - e, P)) / (2 * h)
            for e in h * np.eye(6)
        ]
    )
    w = p.wrench(u, P)
    moment_about_head_origin = w[3:] - np.cross(u[:3], w[:3])
    gen = np.concatenate([w[:3], left_jacobian(u[3:]).T @ moment_about_head_origin])
    assert np.allclose(grad, gen, rtol=0, atol=1e-6 * np.abs(gen).max())


def test_operating_point_holds_the_head_at_the_nominal_pose(plant):
    u = plant.static_pose(plant.operating_pressures_pa)
    assert np.max(np.abs(u[:3])) < 1e-9 and np.max(np.abs(u[3:])) < 1e-8


def test_linearisation_is_the_grasp_cores_compliant_model():
    """At u = 0 the stiffness is G K Gᵀ (plus small preload terms) and the manipulation map
    is (G K Gᵀ)⁻¹ G S, for axes along the normals on a spherical head."""
    mech = ellipsoid_mechanism(sphere=True)
    p = build_plant(mech)
    op = p.operating_pressures_pa
    kn = normal_stiffnesses_n_per_m(mech.actuators, op, mech.standoff_m)
    c = contact_radii_m(mech.actuators, op, mech.standoff_m)
    gain = force_gains_n_per_pa(mech.actuators, op, mech.standoff_m)
    g = grasp_matrix(mech.points_m, mech.frames, mech.contact_model)
    lm = linear_model(g, mech.contact_model, kn, gain, c, 0.09)
    lin = p.linearise(np.zeros(6), op)
    assert np.allclose(
        -lin.dw_du, lm.head_stiffness, rtol=0, atol=1e-3 * np.abs(lm.head_stiffness).max()
    )
    assert np.allclose(lin.dw_dp, lm.blocked_wrench_map, rtol=1e-9, atol=1e-12)
    assert np.allclose(
        lin.manipulation(), lm.manipulation, rtol=0, atol=2e-2 * np.abs(lm.manipulation).max()
    )


def test_static_pose_matches_the_grasp_cores_nonlinear_statics_on_a_sphere():
    op, p, ns = sphere_plant_and_statics()
    dp = np.array([1, -1, 0.5, 0, -0.5, 1, 0, 0.3]) * 2e3
    ug = ns.solve(op.pressures_pa + dp)
    up = p.static_pose(op.pressures_pa + dp)
    scale = np.r_[1, 1, 1, [p.length_m] * 3]
    # the two differ only in how tangential / torsional preloads turn with the head
    assert np.linalg.norm((up - ug) * scale) < 0.01 * np.linalg.norm(ug * scale)


def test_rotation_helpers():
    th = np.array([0.3, -0.2, 0.5])
    assert np.allclose(left_jacobian(th) @ left_jacobian_inverse(th), np.eye(3), atol=1e-12)
    # ω̂ = Ṙ Rᵀ with ω = J_l(θ) θ̇
    thdot = np.array([0.1, 0.4, -0.3])
    h = 1e-6
    rdot = (_rotation_matrix(th + h * thdot) - _rotation_matrix(th - h * thdot)) / (2 * h)
    w_hat = rdot @ _rotation_matrix(th).T
    w = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
    assert np.allclose(w, left_jacobian(th) @ thdot, atol=1e-8)
    for small in (np.zeros(3), np.full(3, 1e-9)):
        assert np.allclose(left_jacobian(small), np.eye(3), atol=1e-8)
        assert np.allclose(_rotation_matrix(small), np.eye(3), atol=1e-8)


def test_inertia_includes_the_moving_dome_mass(plant):
    mech = ellipsoid_mechanism()
    m_disc = 1070.0 * np.pi * 0.0275**2 * 0.0025
    assert np.allclose(plant.iab_mass_kg, m_disc / 3)
    assert np.isclose(plant.inertial_mass_kg, mech.head_mass_kg + 8 * m_disc / 3)
    mm = plant.mass_matrix()
    assert np.allclose(mm, mm.T) and np.all(np.linalg.eigvalsh(mm) > 0)
    # the domes add inertia but no weight: the operating point is unchanged
    assert np.allclose(plant.wrench(np.zeros(6), plant.operating_pressures_pa), 0, atol=1e-3)


def test_damping_ratio_sets_beta_from_the_slowest_mode(plant):
    f1 = plant.natural_frequencies_hz().min()
    assert np.isclose(plant.damping_beta_s, 2 * 0.3 / (2 * np.pi * f1))
    assert with_damping(plant, 0.0).damping_beta_s == 0.0


def test_force_error_scales_the_normal_forces(plant):
    q = with_force_error(plant, 1.1)
    P = plant.operating_pressures_pa
    assert np.allclose(
        q.contact_state(np.zeros(6), P).normal_n, 1.1 * plant.contact_state(np.zeros(6), P).normal_n
    )
    assert with_force_error(plant, 1.0) is plant


def test_layout_that_does_not_hold_the_head_is_refused():
    with pytest.raises(PlantError, match="elastically"):
        build_plant(ellipsoid_mechanism(model="frictionless"))
    mech = replace(ellipsoid_mechanism(), head_mass_kg=2000.0)
    with pytest.raises(PlantError, match="no operating point"):
        build_plant(mech)


def test_iab_modal_masses_against_quadrature():
    from scipy.integrate import quad

    from iabcli.control.plant import disc_modal_mass_kg, sphere_shell_modal_mass_kg

    rho, a, h = 1070.0, 0.0275, 0.0025
    ref = rho * h * quad(lambda r: (1 - r * r / a / a) ** 2 * 2 * np.pi * r, 0, a)[0]
    assert np.isclose(disc_modal_mass_kg(rho, a, h), ref)
    # thick hemisphere A = 20 mm, B = 22 mm inflated to a = 30 mm: ½ m ȧ² = ½ ∫ ρ v² dV
    A, B, ap = 0.020, 0.022, 0.030
    b = np.cbrt(ap**3 + B**3 - A**3)
    ke = 0.5 * rho * quad(lambda r: (ap * ap / r / r) ** 2 * 2 * np.pi * r * r, ap, b)[0]
    assert np.isclose(0.5 * sphere_shell_modal_mass_kg(rho, A, B, ap), ke)
    # thin-shell limit: the whole hemisphere's mass moves with the apex
    thin = sphere_shell_modal_mass_kg(rho, 0.02, 0.02001, 0.02)
    assert np.isclose(thin, rho * 2 * np.pi * 0.02**2 * 1e-5, rtol=1e-3)


def test_every_control_export_loads_lazily_as_its_modules_object():
    import importlib

    import iabcli.control as control

    # the public names (a literal list, as the linter wants) are exactly the lazy ones
    assert sorted(control.__all__) == sorted(control._EXPORTS)
    for name in control.__all__:
        module = importlib.import_module(f"iabcli.control.{control._EXPORTS[name]}")
        assert getattr(control, name) is getattr(module, name), name
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = control.nothing


def _same_bits(got, want) -> bool:
    """The same shape and bytes (signed zeros included), not merely close."""
    g, w = np.asarray(got), np.asarray(want)
    return g.dtype == w.dtype and g.shape == w.shape and g.tobytes() == w.tobytes()


def test_combined_actuator_evaluation_is_the_three_calls_bit_for_bit(plant):
    from iabcli.control.plant import ActuatorEvaluator, ScaledActuator
    from iabcli.grasp.actuators import AnalyticDomeActuator, PassiveSupport

    dome, big = AnalyticDomeActuator(), AnalyticDomeActuator(disc_radius_m=0.035)
    support = PassiveSupport(0.02, (0.002, 0.005), (4.0, 34.0), 0.05)
    mixed = [dome, big, ScaledActuator(dome, 1.3), support, ThreeMethodsOnly(big), dome]
    evaluators = {
        "one model": plant.actuators_eval,
        "scaled per IAB": with_force_error(plant, np.linspace(0.8, 1.2, plant.n)).actuators_eval,
        "groups": ActuatorEvaluator(mixed),
    }
    rng = np.random.default_rng(5)
    for name, ev in evaluators.items():
        for k in (1, 3):  # one state of every IAB, and K = 3 poses' worth
            p = rng.uniform(2e4, 8e4, k * ev.n)
            s = rng.uniform(0.008, 0.02, k * ev.n)
            f, kn, g = ev.force_stiffness_gain(p, s)
            assert _same_bits(f, ev.normal_force_n(p, s)), name
            assert _same_bits(kn, ev.normal_stiffness_n_per_m(p, s)), name
            assert _same_bits(g, ev.force_gain_n_per_pa(p, s)), name
    scaled = ScaledActuator(big, 0.7)
    p, s = rng.uniform(2e4, 8e4, 4), rng.uniform(0.008, 0.02, 4)
    for got, want in zip(
        scaled.force_stiffness_gain(p, s),
        (
            scaled.normal_force_n(p, s),
            scaled.normal_stiffness_n_per_m(p, s),
            scaled.force_gain_n_per_pa(p, s),
        ),
        strict=True,
    ):
        assert _same_bits(got, want)


def test_hot_path_helpers_build_the_same_arrays_as_the_general_ones():
    from iabcli.control.plant import _rotation_and_left_jacobian, _skew_rows, _vee_skew_part
    from iabcli.grasp.matrix import skew

    rng = np.random.default_rng(9)
    v = rng.normal(size=(8, 3))
    v[0] = 0.0  # zeros keep their sign
    v[1, 1] = -0.0
    assert _same_bits(_skew_rows(v), skew(v))
    assert np.array_equal(np.signbit(_skew_rows(v)), np.signbit(skew(v)))
    # the rotation and its left Jacobian together, on each side of both series thresholds
    for size in (0.0, 1e-12, 5e-9, 2e-8, 5e-7, 3e-6, 1e-3, 0.4, 2.5):
        th = size * rng.normal(size=3) / np.sqrt(3)
        rot, jl = _rotation_and_left_jacobian(th)
        assert _same_bits(rot, _rotation_matrix(th)) and _same_bits(jl, left_jacobian(th))
        r = rot
        want = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        assert _same_bits(_vee_skew_part(r), want)


def test_linearisation_template_writes_l_as_before(plant):
    from iabcli.grasp.matrix import skew

    nrm_rows = np.random.default_rng(2).normal(size=(plant.n, 3))
    lmat0 = plant._linearise_constants[2]
    want = np.zeros((plant.n, 3, 6))
    want[:, :, :3] = np.eye(3)
    want[:, :, 3:] = -skew(nrm_rows)
    got = plant._lmat(lmat0, nrm_rows)
    assert _same_bits(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    assert got.flags.c_contiguous  # the same memory layout in the products that follow


def test_a_layouts_operating_point_is_solved_once_per_process(monkeypatch):
    from collections import OrderedDict

    import iabcli.control.plant as plant_module

    monkeypatch.setattr(plant_module, "_OPERATING_MEMO", OrderedDict())
    solves = []
    real = plant_module.operating_point

    def counted(*args, **kwargs):
        solves.append(kwargs["cone_margin"])
        return real(*args, **kwargs)

    monkeypatch.setattr(plant_module, "operating_point", counted)
    first = build_plant(ellipsoid_mechanism())
    n_first = len(solves)
    assert n_first >= 1
    # the same layout built again (new objects, equal values): no new solve, the same plant
    again = build_plant(ellipsoid_mechanism())
    assert len(solves) == n_first
    for name in ("operating_pressures_pa", "tangential_preload_n", "torsional_preload_nm"):
        assert _same_bits(getattr(again, name), getattr(first, name))
    assert again.damping_beta_s == first.damping_beta_s
    # each plant has its own arrays (the memo hands out copies)
    assert not np.shares_memory(again.operating_pressures_pa, first.operating_pressures_pa)
    # any change of an input is a new solve: a value, a mass of the same magnitude, a model
    build_plant(ellipsoid_mechanism(standoff_m=0.0125))
    n_changed = len(solves)
    assert n_changed > n_first
    build_plant(replace(ellipsoid_mechanism(), head_mass_kg=np.nextafter(5.0, 6.0)))
    assert len(solves) > n_changed


def test_memo_keys_tell_apart_what_could_change_a_result():
    from iabcli.control.plant import _memo_key
    from iabcli.grasp.actuators import AnalyticDomeActuator

    assert _memo_key(0.0) != _memo_key(-0.0)
    assert _memo_key(np.zeros(3)) != _memo_key(np.zeros((3, 1)))
    assert _memo_key(np.zeros(3)) != _memo_key(np.zeros(3, dtype=np.float32))
    assert _memo_key("soft-finger") == _memo_key("soft-finger")
    assert _memo_key(AnalyticDomeActuator()) == _memo_key(AnalyticDomeActuator())
    assert _memo_key(AnalyticDomeActuator()) != _memo_key(AnalyticDomeActuator(disc_radius_m=0.03))
    table = object()  # a model keyed by identity (a table): only the same object matches
    assert _memo_key(table) == _memo_key(table) != _memo_key(object())
