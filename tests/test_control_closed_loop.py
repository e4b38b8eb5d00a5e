"""Closed loop: the schedule QP fed back from a simulated tracker."""

from __future__ import annotations

import numpy as np
import pytest
from test_control_fixtures import ellipsoid_mechanism

from iabcli.control.closed_loop import TrackerModel, simulate_closed_loop
from iabcli.control.plant import build_plant, with_force_error
from iabcli.control.schedule_qp import ScheduleOptions, plan_schedule
from iabcli.control.simulate import simulate_schedule, tracking_metrics

TARGET = np.r_[0.6e-3, 0.0, -0.4e-3, 0.0, np.radians(0.3), 0.0]


@pytest.fixture(scope="module")
def plant():
    return build_plant(ellipsoid_mechanism())


def _trajectory(duration=1.5):
    t = np.array([0.0, 0.1, duration])
    return t, np.vstack([np.zeros(6), TARGET, TARGET])


def test_feedback_removes_the_offset_of_a_wrong_model(plant):
    """The simulated IABs push 15 % harder than the model: open loop misses, closed loop not."""
    truth = with_force_error(plant, 1.15)
    t, pose = _trajectory()
    opts = ScheduleOptions(rate_hz=50.0)
    res = plan_schedule(plant, t, pose, opts)
    open_loop = simulate_schedule(
        truth, res.t_s, res.commands_pa, initial_pressures_pa=plant.operating_pressures_pa
    )
    quiet = TrackerModel(rate_hz=50.0, latency_s=0.0, noise_m=0.0, noise_rad=0.0)
    cl = simulate_closed_loop(plant, t, pose, opts, quiet, feedback_gain=0.5, true_plant=truth)
    end_ol = open_loop.t_s >= 1.2
    end_cl = cl.simulation.t_s >= 1.2
    m_ol = tracking_metrics(open_loop.t_s[end_ol], open_loop.pose[end_ol], t, pose)
    m_cl = tracking_metrics(cl.simulation.t_s[end_cl], cl.simulation.pose[end_cl], t, pose)
    assert m_ol.max_error_mm > 0.05  # the model error shows open loop
    assert m_cl.max_error_mm < 0.2 * m_ol.max_error_mm  # and feedback removes most of it
    assert m_cl.max_error_deg < 0.02


def test_tracker_rate_latency_and_seeded_noise(plant):
    t, pose = _trajectory(0.4)
    tr = TrackerModel(
        rate_hz=20.0, latency_s=0.05, noise_m=0.1e-3, noise_rad=np.radians(0.05), seed=3
    )
    opts = ScheduleOptions(rate_hz=50.0)
    a = simulate_closed_loop(plant, t, pose, opts, tr)
    b = simulate_closed_loop(plant, t, pose, opts, tr)
    assert np.array_equal(a.measurements, b.measurements)
    assert np.allclose(np.diff(a.measurement_t_s), 1 / 20.0)
    # no measurement can act before it is delivered: the estimate is zero until t = latency
    early = a.command_t_s < 0.05 - 1e-9
    assert np.all(a.disturbance[early] == 0) and np.any(a.disturbance[~early] != 0)
    # measured minus true pose is the noise, of the requested size
    truth = np.array(
        [np.interp(a.measurement_t_s, a.simulation.t_s, a.simulation.pose[:, j]) for j in range(3)]
    ).T
    resid = a.measurements[:, :3] - truth
    assert 0.03e-3 < resid.std() < 0.3e-3
    c = simulate_closed_loop(
        plant, t, pose, opts, TrackerModel(seed=4, rate_hz=20.0, latency_s=0.05)
    )
    assert not np.array_equal(a.measurements, c.measurements)
