"""The time-domain simulator: energy, equilibrium, valve lag, replaying schedules, metrics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_control_fixtures import ellipsoid_mechanism, sphere_plant_and_statics

from iabcli.control.plant import build_plant, with_damping
from iabcli.control.schedule_qp import plan_schedule
from iabcli.control.simulate import (
    HeadDynamics,
    PressureHistory,
    integrate,
    simulate_schedule,
    tracking_metrics,
)


@pytest.fixture(scope="module")
def plant():
    return build_plant(ellipsoid_mechanism())


def test_undamped_head_conserves_energy(plant):
    free = with_damping(plant, 0.0)
    dyn = HeadDynamics(free)
    p = free.operating_pressures_pa
    y0 = dyn.initial_state(
        np.r_[0.5e-3, -0.3e-3, 0.2e-3, 0.01, -0.005, 0.008], np.r_[1e-3, 0, 0, 0, 0.01, 0]
    )
    sol = integrate(dyn, y0, 0.0, 0.5, lambda t: p, method="DOP853", rtol=1e-11)
    energy = np.array([dyn.energy(y, p) for y in sol.y.T[::10]])
    swing = max(np.ptp([dyn.kinetic_energy(y) for y in sol.y.T[::10]]), 1e-300)
    assert np.ptp(energy) < 1e-5 * swing
    # and the motion is a real oscillation, not a head at rest
    assert swing > 0.5 * energy[0]


def test_damped_head_settles_to_the_static_equilibrium(plant):
    dp = np.array([1, -1, 0.5, 0, -0.5, 1, 0, 0.3]) * 1e3
    p = plant.operating_pressures_pa + dp
    sim = simulate_schedule(plant, np.array([0.0]), p[None, :], t_end_s=2.0)
    u_static = plant.static_pose(p)
    assert np.allclose(sim.pose[-1, :3], u_static[:3], rtol=0, atol=1e-8)
    assert np.allclose(sim.pose[-1, 3:], u_static[3:], rtol=0, atol=1e-7)
    assert np.max(np.abs(sim.twist[-1, :3])) < 1e-6
    # and it did move: the step is well above the tolerances used
    assert np.linalg.norm(u_static[:3]) > 1e-5


def test_steady_state_matches_the_grasp_analysis_equilibrium():
    """On a spherical head the simulator settles where the grasp core's non-linear statics and, to
    first order, its compliant map M δP put the head."""
    op, plant, ns = sphere_plant_and_statics()
    dp = np.array([1, -1, 0.5, 0, -0.5, 1, 0, 0.3]) * 1e3
    sim = simulate_schedule(plant, np.array([0.0]), (op.pressures_pa + dp)[None, :], t_end_s=1.5)
    scale = np.r_[1, 1, 1, [plant.length_m] * 3]
    u_grasp = ns.solve(op.pressures_pa + dp)
    assert np.linalg.norm((sim.pose[-1] - u_grasp) * scale) < 0.01 * np.linalg.norm(u_grasp * scale)
    m = plant.linearise(np.zeros(6), op.pressures_pa).manipulation()
    assert np.linalg.norm((sim.pose[-1] - m @ dp) * scale) < 0.05 * np.linalg.norm(u_grasp * scale)


def test_pressure_history_is_the_exact_first_order_lag():
    t = np.array([0.0, 0.1, 0.25])
    z = np.array([[10.0, 0.0], [2.0, 5.0], [7.0, 7.0]]) * 1e3
    hist = PressureHistory(t, z, np.array([0.0, 1e3]), 0.05)

    def rhs(tt, p):
        k = int(np.searchsorted(t, tt, side="right")) - 1
        return (z[k] - p) / 0.05

    ref = solve_ivp(
        rhs, (0.0, 0.4), [0.0, 1e3], rtol=1e-10, atol=1e-6, max_step=1e-3, dense_output=True
    )
    for tt in (0.0, 0.05, 0.1, 0.17, 0.25, 0.33, 0.4):
        assert np.allclose(hist.at(tt), ref.sol(tt), rtol=0, atol=1e-2)
    assert np.allclose(hist.at(-1.0), [0.0, 1e3])
    assert np.allclose(hist.command_at(0.2), z[1])
    instant = PressureHistory(t, z, np.zeros(2), 0.0)
    assert np.allclose(instant.at(0.1), z[1])


def test_replayed_schedule_tracks_its_trajectory(plant):
    t = np.array([0.0, 0.2, 0.4, 1.2])
    target = np.r_[0.5e-3, 0, -0.3e-3, 0, np.radians(0.2), 0]
    pose = np.vstack([np.zeros(6), np.zeros(6), target, target])
    res = plan_schedule(plant, t, pose)
    sim = simulate_schedule(plant, res.t_s, res.commands_pa)
    met = tracking_metrics(sim.t_s, sim.pose, t, pose)
    assert met.fraction_within == 1.0
    assert met.max_error_mm < 0.5 and met.max_error_deg < 0.5
    end = sim.t_s >= 1.0
    met_end = tracking_metrics(sim.t_s[end], sim.pose[end], t, pose)
    assert met_end.max_error_mm < 5e-3 and met_end.max_error_deg < 5e-3
    assert np.all(sim.normal_force_n > 0) and np.all(np.isfinite(sim.cone_utilisation))


def test_tracking_metrics_on_known_errors():
    t = np.linspace(0, 1, 11)
    pose = np.zeros((11, 6))
    pose[:, 0] = np.linspace(0, 1e-3, 11)  # 0 ... 1 mm translation error
    pose[:, 5] = np.radians(0.2)  # 0.2 deg rotation error everywhere
    met = tracking_metrics(t, pose, t, np.zeros((11, 6)))
    assert np.isclose(met.max_error_mm, 1.0) and np.isclose(met.p90_error_mm, 0.9)
    assert np.isclose(met.max_error_deg, 0.2)
    assert np.isclose(met.fraction_within_mm, 6 / 11) and met.fraction_within_deg == 1.0
    assert np.isclose(met.fraction_within, 6 / 11)
