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


def _ramp(t, t0, width):
    u = np.clip((t - t0) / width, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def test_observer_removes_a_constant_unknown_offset_to_the_tracker_noise(plant):
    """The patient pushes the head 0.3 mm / 0.2° off and stays there (unknown to the
    controller, through 5 m lines, 15 Hz / 150 ms tracker): the disturbance estimate brings the
    head back to within the tracker noise, where holding the pressures would leave the offset."""
    from iabcli.control.pneumatics import PneumaticParameters

    t = np.linspace(0.0, 4.0, 401)
    motion = np.zeros((t.size, 6))
    motion[:, 0] = 0.3e-3 * _ramp(t, 0.2, 0.3)
    motion[:, 4] = np.radians(0.2) * _ramp(t, 0.2, 0.3)
    tr = TrackerModel(rate_hz=15.0, latency_s=0.15, noise_m=0.1e-3, noise_rad=np.radians(0.05))
    hold = np.array([0.0, 4.0]), np.zeros((2, 6))
    cl = simulate_closed_loop(
        plant,
        *hold,
        ScheduleOptions(rate_hz=50.0),
        tr,
        0.15,
        pneumatics=PneumaticParameters(),
        patient_motion=(t, motion),
    )
    sim = cl.simulation
    late = sim.t_s >= 3.0
    mean_offset = np.abs(sim.pose[late].mean(axis=0))
    assert np.all(mean_offset[:3] < tr.noise_m)
    assert np.all(mean_offset[3:] < tr.noise_rad)
    # the same push with the controller blind (no feedback) leaves the head off by the offset
    blind = simulate_closed_loop(
        plant,
        *hold,
        ScheduleOptions(rate_hz=50.0),
        tr,
        1e-9,
        pneumatics=PneumaticParameters(),
        patient_motion=(t, motion),
    )
    off = blind.simulation.pose[blind.simulation.t_s >= 3.0].mean(axis=0)
    assert off[0] > 0.2e-3


def test_a_cough_triggers_a_beam_hold_within_the_latency_plus_one_step(plant):
    """A fast 5 mm excursion: the beam gate (0.5 mm / 0.5° on the delivered measurements) holds
    the beam no later than the tracker latency plus one tracker sample plus one control step
    after the true error first leaves the tolerance; with the pressure gate (the domes' gas
    compressed by the push) no later than one control step after it, with no alarm before."""
    from iabcli.control.closed_loop import PressureGate, beam_gate
    from iabcli.control.pneumatics import PneumaticParameters

    t = np.linspace(0.0, 3.0, 301)
    motion = np.zeros((t.size, 6))
    shape = np.where(t < 1.5, 0.0, np.exp(-np.maximum(t - 1.6, 0.0) / 0.4))
    shape = np.minimum(shape, _ramp(t, 1.5, 0.1))
    motion[:, 1] = 3e-3 * shape
    motion[:, 2] = 4e-3 * shape
    tr = TrackerModel(rate_hz=15.0, latency_s=0.15, noise_m=0.05e-3, noise_rad=np.radians(0.02))
    rate = 50.0
    cl = simulate_closed_loop(
        plant,
        np.array([0.0, 3.0]),
        np.zeros((2, 6)),
        ScheduleOptions(rate_hz=rate),
        tr,
        0.15,
        pneumatics=PneumaticParameters(),
        patient_motion=(t, motion),
        pressure_gate=PressureGate(),
    )
    sim = cl.simulation
    e_mm = 1e3 * np.linalg.norm(sim.pose[:, :3], axis=1)
    e_deg = np.degrees(np.linalg.norm(sim.pose[:, 3:], axis=1))
    out = (e_mm > 0.5) | (e_deg > 0.5)
    # the gate on the tracker alone (the pressure gate does not act on the loop: same run)
    on = beam_gate(
        cl.measurement_t_s,
        cl.measurements,
        tr.latency_s,
        [0.0, 3.0],
        np.zeros((2, 6)),
        sim.t_s,
        0.5,
        0.5,
    )
    before = (sim.t_s > 0.5) & (sim.t_s < 1.5)
    assert on[before].all() and cl.beam_on[before].all() and not out[before].any()
    t_out = sim.t_s[np.flatnonzero(out & (sim.t_s >= 1.5))[0]]
    t_hold = sim.t_s[np.flatnonzero(~on & (sim.t_s >= 1.5))[0]]
    assert tr.latency_s - 0.02 <= t_hold - t_out <= tr.latency_s + 1 / tr.rate_hz + 1 / rate
    # the pressure alarm: residuals of the quiet part within a few noise widths, then the push
    t_p = sim.t_s[np.flatnonzero(~cl.beam_on & (sim.t_s >= 1.5))[0]]
    assert t_p - t_out <= 1 / rate + 1e-9
    quiet = (cl.command_t_s > 0.1) & (cl.command_t_s < 1.5)
    assert cl.pressure_residual_pa[quiet].max() < 5 * PressureGate().noise_pa
    assert cl.pressure_alarm_t_s.min() >= 1.5 and cl.pressure_residual_pa.max() > 1.5e3
    # held until a measurement sampled after the last alarm is delivered
    last = cl.pressure_alarm_t_s.max()
    assert not cl.beam_on[(sim.t_s >= last) & (sim.t_s < last + tr.latency_s)].any()
    late = sim.t_s >= last + tr.latency_s + 1 / tr.rate_hz + 1e-9
    assert np.array_equal(cl.beam_on[late], on[late])  # then the tracker's gate alone
    assert not (cl.beam_on & ~on).any()  # the pressure gate only ever adds holds
    assert 1e3 * np.abs(sim.pose[:, 1:3]).max() > 2.0  # the excursion happened
