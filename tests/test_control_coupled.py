"""The coupled head (mechanics + pneumatic chain) and its exponential integrator."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_control_fixtures import ellipsoid_mechanism

from iabcli.control.coupled import CoupledHead, bladder_gas, simulate_commands
from iabcli.control.plant import build_plant
from iabcli.control.pneumatics import (
    ATMOSPHERE_PA,
    PneumaticParameters,
    trapped_gas_stiffness_n_per_m,
)
from iabcli.control.schedule_qp import ScheduleOptions, plan_schedule
from iabcli.control.simulate import simulate_schedule


@pytest.fixture(scope="module")
def plant():
    return build_plant(ellipsoid_mechanism())


@pytest.fixture(scope="module")
def schedule(plant):
    t = np.array([0.0, 0.1, 0.6])
    target = np.r_[0.5e-3, 0.0, -0.3e-3, 0.0, np.radians(0.3), 0.0]
    res = plan_schedule(plant, t, np.vstack([np.zeros(6), target, target]), ScheduleOptions())
    return res.t_s, res.commands_pa


def test_no_line_and_no_gas_reproduces_the_first_order_plant(plant, schedule):
    """Line length 0, gas stiffness off: the exponential integrator on the coupled head and
    solve_ivp (RK45, rtol 1e-7) on the first-order valve plant give the same motion."""
    t, z = schedule
    ref = simulate_schedule(plant, t, z)
    new = simulate_commands(plant, t, z, PneumaticParameters.first_order())
    assert np.allclose(new.t_s, ref.t_s)
    peak = np.abs(ref.pose[:, :3]).max()
    assert peak > 0.3e-3
    assert np.abs(new.pose[:, :3] - ref.pose[:, :3]).max() < 2e-3 * peak
    assert np.abs(new.pose[:, 3:] - ref.pose[:, 3:]).max() < 2e-3 * np.abs(ref.pose[:, 3:]).max()
    assert np.allclose(new.pressures_pa, ref.pressures_pa, rtol=0, atol=1.0)


def test_exponential_step_agrees_with_radau_on_the_default_chain(plant, schedule):
    """5 m lines, trapped gas: 10 ms exponential steps against Radau (rtol 1e-8) on the same
    right-hand side, 0.3 s of a correction."""
    t, z = schedule
    head = CoupledHead(plant, PneumaticParameters(), 0.01)
    x0 = head.initial_state()
    k_of = lambda tt: min(int(np.searchsorted(t, tt + 1e-12, side="right")) - 1, t.size - 1)  # noqa: E731
    xs, x = [x0], x0.copy()
    for k in range(30):
        x = head.step(0.01 * k, x, z[k_of(0.01 * k)])
        xs.append(x)
    sol = solve_ivp(
        lambda tt, xx: head.rhs(tt, xx, z[k_of(tt)]),
        (0.0, 0.3),
        x0,
        method="Radau",
        rtol=1e-8,
        atol=1e-12 + 1e-9 * np.abs(x0),
        t_eval=0.01 * np.arange(31),
        jac=lambda tt, xx: head.jacobian(xx),
        max_step=0.01,
    )
    assert sol.success
    ref = sol.y.T
    peak = np.abs(ref[:, :3]).max()
    assert peak > 0.2e-3
    assert np.abs(np.array(xs)[:, :3] - ref[:, :3]).max() < 0.01 * peak
    rows = head.bladder_rows
    assert np.abs(np.array(xs)[:, rows] - ref[:, rows]).max() < 100.0  # Pa


def test_closed_valves_trap_gas_and_stiffen_the_contacts_by_n_p_a2_over_v(plant):
    """Valves closed, a constant external wrench: the head settles where the contact stiffness
    plus Σ n P_abs A_i² / V_i (g_i s_iᵀ) balances it (V: dome + line gas; the analytic dome's
    wall is rigid), several times stiffer than with the pressures held."""
    params = PneumaticParameters(line_length_m=0.02, resistance="steady", segments=1)
    wext = np.r_[3.0, -2.0, 4.0, 0.05, 0.0, -0.03]
    p = plant.operating_pressures_pa
    u0 = plant.static_pose(p)
    lin = plant.linearise(u0, p)
    k_open = -lin.dw_du
    vol, dvdp = bladder_gas(plant, p)
    assert np.all(dvdp == 0)
    gas = vol + np.pi * (0.5 * params.line_bore_m) ** 2 * params.line_length_m
    gain = lin.dcontact_dp[:, 2]
    k_gas = trapped_gas_stiffness_n_per_m(gain, gas, 0.0, p + ATMOSPHERE_PA, 1.4)
    nrm, o = plant.normals, plant.rolling_centres_m
    g = np.hstack([nrm, np.cross(o, nrm)])  # wrench of a unit normal force at o_i
    k_trapped = k_open + (g.T * k_gas) @ (g / plant.axis_cos[:, None])
    head = CoupledHead(plant, params, 0.005, valves_closed=True)
    x = head.initial_state()
    poses = []
    for k in range(400):
        x = head.step(0.005 * k, x, p, wext)
        poses.append(x[:6].copy())
    settled = np.mean(poses[-60:], axis=0) - u0
    want = np.linalg.solve(k_trapped, wext)
    assert np.allclose(settled, want, rtol=0, atol=0.02 * np.abs(want).max())
    held = np.linalg.solve(k_open, wext)
    assert np.linalg.norm(held[:3]) > 3 * np.linalg.norm(want[:3])


def test_regulator_follows_its_lag_clamped_to_the_supply_and_limited_by_its_flow(plant):
    """ṗ_r = clip((clip(z, 0, p_supply) − p_r)/τ, ±n P_atm Q_max/V_down), V_down the dome's gas
    plus the line's (docs/pneumatics.md), evaluated on the right-hand side directly."""
    params = PneumaticParameters(supply_pa=80e3, regulator_flow_m3_s=5e-3 / 60.0)
    head = CoupledHead(plant, params, 0.01)
    x = head.initial_state()
    m, tau = head.m, plant.time_constant_s
    pr = x[12 : 12 + m]
    vol, _ = bladder_gas(plant, plant.operating_pressures_pa)
    v_down = vol[head.idx] + np.pi * (0.5 * params.line_bore_m) ** 2 * params.line_length_m
    limit = params.polytropic_index * ATMOSPHERE_PA * params.regulator_flow_m3_s / v_down
    z = plant.operating_pressures_pa.copy()
    z[head.idx] = pr + 1.0  # a small step: the lag alone
    assert np.allclose(head.rhs(0.0, x, z)[12 : 12 + m], 1.0 / tau, rtol=1e-12)
    z[head.idx] = pr + 1e4  # a large one: the flow limit
    assert np.allclose(head.rhs(0.0, x, z)[12 : 12 + m], limit, rtol=1e-12)
    assert np.all(1e4 / tau > limit)  # (the limit binds there)
    z[head.idx] = pr - 1e4
    assert np.allclose(head.rhs(0.0, x, z)[12 : 12 + m], -limit, rtol=1e-12)
    # a command above the supply aims at the supply; below zero gauge at zero
    xs = x.copy()
    xs[12 : 12 + m] = params.supply_pa - 2.0
    z[head.idx] = 5 * params.supply_pa
    assert np.allclose(head.rhs(0.0, xs, z)[12 : 12 + m], 2.0 / tau, rtol=1e-9)
    xs[12 : 12 + m] = 1.0
    z[head.idx] = -1e4
    assert np.allclose(head.rhs(0.0, xs, z)[12 : 12 + m], -1.0 / tau, rtol=1e-9)


def test_bladder_hysteresis_is_a_play_of_its_width(plant):
    """The pressure the dome's force follows stays within ±H/2 of the bladder's and moves only
    when pushed by it (a backlash): up by 3 kPa with H = 4 kPa leaves it H/2 below the highest
    bladder pressure reached; back down by 1 kPa leaves it where it was."""
    width = 4e3
    head = CoupledHead(plant, PneumaticParameters(), 0.01, hysteresis_pa=width)
    x = head.initial_state()
    p0 = x[head.bladder_rows].copy()
    z = plant.operating_pressures_pa.copy()
    z[head.idx] = p0 + 3e3
    peak = p0.copy()
    for k in range(100):  # settle at the higher command (the line overshoots a little)
        x = head.step(0.01 * k, x, z)
        peak = np.maximum(peak, x[head.bladder_rows])
    pb = x[head.bladder_rows]
    assert np.allclose(pb, p0 + 3e3, atol=20.0)
    assert np.all(peak - pb < 0.5 * width)  # the overshoot came back inside the band
    assert np.allclose(head.play, peak - 0.5 * width, rtol=0, atol=1e-6)
    assert np.allclose(head._force_pressures(x)[head.idx], head.play)
    play = head.play.copy()
    z[head.idx] = p0 + 2e3
    for k in range(100):
        x = head.step(1.0 + 0.01 * k, x, z)
    assert np.allclose(x[head.bladder_rows], p0 + 2e3, atol=20.0)
    assert np.array_equal(head.play, play)  # inside the band: the force does not move


def test_dome_gas_comes_from_the_actuator_models_gas_volume(plant):
    """bladder_gas takes V and dV/dP from an actuator's gas_volume(P, s) where it has one (the
    membrane model), else the rigid paraboloid V = π a² s / 2 filling the standoff."""
    from dataclasses import dataclass, replace
    from types import SimpleNamespace

    p, s = plant.operating_pressures_pa, plant.standoff_m
    vol, dvdp = bladder_gas(plant, p)
    radius = np.asarray(plant.mechanism.disc_radius_m, float)
    assert np.allclose(vol, 0.5 * np.pi * radius**2 * s) and np.all(dvdp == 0)

    @dataclass(frozen=True)
    class WithGas:
        inner: object  # (not "base": bladder_gas unwraps a force-scaled model's base)

        def gas_volume(self, pressure_pa, standoff_m):
            pp, ss = np.asarray(pressure_pa, float), np.asarray(standoff_m, float)
            return SimpleNamespace(
                volume_m3=1e-6 * (20.0 + pp / 1e4 + 1e3 * ss),
                dvolume_dpressure_m3_per_pa=1e-10 * (1.0 + ss),
            )

    mech = replace(plant.mechanism, actuators=tuple(WithGas(a) for a in plant.actuators))
    vol2, dvdp2 = bladder_gas(replace(plant, mechanism=mech), p)
    assert np.allclose(vol2, 1e-6 * (20.0 + p / 1e4 + 1e3 * s), rtol=1e-12)
    assert np.allclose(dvdp2, 1e-10 * (1.0 + s), rtol=1e-12)
