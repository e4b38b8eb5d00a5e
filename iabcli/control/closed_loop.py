"""Closed loop: the schedule QP as a feedback controller on simulated tracker measurements.

The controller runs at its own rate (the schedule's ``rate_hz``). A tracker (an optical surface
or marker system) samples the *true* head pose at ``rate_hz`` of its own, adds white noise, and
delivers each sample ``latency_s`` later. The controller keeps the quasi-static model of
:class:`~iabcli.control.schedule_qp.ScheduleController` and an output-disturbance estimate ``b``
(the offset between what the tracker sees and what the model predicted for the same instant):

    b ← b + κ ((y_j − û(t_j)) − b)      on each delivered measurement y_j of time t_j,
    target of the QP at step k:  u*(t_k+1) − b,

so the model's own pose is steered to where the measured head must be; at steady state the
measured pose meets the target whatever the model's static error (integral action through ``b``;
the internal-model / offset-free MPC construction). ``κ`` trades noise rejection against the speed
at which model errors are corrected. The true head is the full dynamic simulation
(:mod:`iabcli.control.simulate`), integrated command period by command period.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .plant import ContactPlant
from .schedule_qp import (
    ScheduleController,
    ScheduleOptions,
    interpolate_pose,
    limit_names,
    pose_error,
    schedule_times,
)
from .simulate import (
    OUTPUT_RATE_HZ,
    HeadDynamics,
    PressureHistory,
    SimulationResult,
    _result,
    integrate,
)


@dataclass(frozen=True)
class TrackerModel:
    """A simulated pose tracker.

    Attributes
    ----------
    rate_hz : sample rate [Hz] (default 30)
    latency_s : delay from sampling to delivery [s] (default 30 ms)
    noise_m : standard deviation of each translation component [m] (default 0.1 mm)
    noise_rad : standard deviation of each rotation-vector component [rad] (default 0.05°)
    seed : random seed of the noise
    """

    rate_hz: float = 30.0
    latency_s: float = 0.030
    noise_m: float = 0.1e-3
    noise_rad: float = np.radians(0.05)
    seed: int = 0


@dataclass(frozen=True)
class ClosedLoopResult:
    """A closed-loop run.

    Attributes
    ----------
    simulation : SimulationResult
        The true head (output grid) with the pressures actually commanded.
    command_t_s : (K,) controller step times [s]
    commands_pa : (K, n) commands sent [Pa]
    measurement_t_s : (J,) tracker sample times [s]
    measurements : (J, 6) delivered measurements (with noise)
    disturbance : (K, 6) the controller's offset estimate b at each step
    model_error_mm, model_error_deg : (K,) the model's miss of its (corrected) target per step
    limits : (K,) active-constraint masks of each step
    solve_time_s, step_time_s : (K,)
    tracker : TrackerModel
    feedback_gain : κ
    """

    simulation: SimulationResult
    command_t_s: np.ndarray
    commands_pa: np.ndarray
    measurement_t_s: np.ndarray
    measurements: np.ndarray
    disturbance: np.ndarray
    model_error_mm: np.ndarray
    model_error_deg: np.ndarray
    limits: np.ndarray
    solve_time_s: np.ndarray
    step_time_s: np.ndarray
    tracker: TrackerModel
    feedback_gain: float

    def limited_by(self) -> tuple[str, ...]:
        return limit_names(int(np.bitwise_or.reduce(self.limits)) if self.limits.size else 0)


def _noisy(pose: np.ndarray, rng, tracker: TrackerModel) -> np.ndarray:
    out = pose.copy()
    out[:3] += rng.normal(0.0, tracker.noise_m, 3)
    noise = Rotation.from_rotvec(rng.normal(0.0, tracker.noise_rad, 3))
    out[3:] = (noise * Rotation.from_rotvec(pose[3:])).as_rotvec()
    return out


def simulate_closed_loop(
    plant: ContactPlant,
    t_traj,
    pose_traj,
    options: ScheduleOptions = ScheduleOptions(),
    tracker: TrackerModel = TrackerModel(),
    feedback_gain: float = 0.3,
    true_plant: ContactPlant | None = None,
    output_rate_hz: float = OUTPUT_RATE_HZ,
    rtol: float = 1e-7,
    lead_in_s: float = 0.0,
    progress: Callable[[float, float], None] | None = None,
) -> ClosedLoopResult:
    """Run the schedule QP in closed loop on the simulated head with a simulated tracker.

    Parameters
    ----------
    plant : ContactPlant
        The controller's model.
    t_traj, pose_traj : (N,), (N, 6)
        Target trajectory (s; m, rad).
    options : ScheduleOptions
        The QP (its ``rate_hz`` is the control rate).
    tracker : TrackerModel
    feedback_gain : float
        κ in (0, 1] of the disturbance estimate (0: open loop on the model).
    true_plant : ContactPlant, optional
        The simulated "real" head (default: ``plant``; pass a perturbed one to see how the
        loop copes with model error).
    output_rate_hz, rtol : simulation output rate and integrator tolerance
    lead_in_s : float
        Run the loop this long on the first target before the trajectory starts (the loop then
        starts the trajectory settled, e.g. after removing a model error); the results include
        the lead-in (times before ``t_traj[0]``).
    progress : callable(t_done, t_total), optional
    """
    t_traj = np.asarray(t_traj, float)
    pose_traj = np.asarray(pose_traj, float)
    if lead_in_s > 0:
        t_traj = np.concatenate([[t_traj[0] - lead_in_s], t_traj])
        pose_traj = np.vstack([pose_traj[:1], pose_traj])
    truth = plant if true_plant is None else true_plant
    ctrl = ScheduleController(plant, options)
    ts = schedule_times(t_traj, options.rate_hz)
    dt = ctrl.dt
    t_end = float(ts[-1] + dt)
    targets_next = interpolate_pose(t_traj, pose_traj, ts + dt)
    rng = np.random.default_rng(tracker.seed)
    t_meas_all = (
        ts[0]
        + np.arange(int(np.floor((t_end - ts[0]) * tracker.rate_hz + 1e-9)) + 1) / tracker.rate_hz
    )
    dyn = HeadDynamics(truth)
    p_true = truth.operating_pressures_pa.copy()
    y = dyn.initial_state(truth.static_pose(p_true))
    n_out = int(np.floor((t_end - ts[0]) * output_rate_hz + 1e-9)) + 1
    t_out = ts[0] + np.arange(n_out) / output_rate_hz
    states = np.zeros((n_out, 12))
    states[0] = y
    nt = ts.size
    cmds = np.zeros((nt, plant.n))
    dist = np.zeros((nt, 6))
    merr_mm, merr_deg = np.zeros(nt), np.zeros(nt)
    limits = np.zeros(nt, dtype=int)
    solve_t, step_t = np.zeros(nt), np.zeros(nt)
    model_t, model_pose = [], []  # the controller's model pose history (for û(t_j))
    meas_t, meas = [], []
    pending: list[tuple[float, float, np.ndarray]] = []  # (deliver at, sampled at, value)
    b = np.zeros(6)
    j_meas = 0
    nfev = 0
    for k in range(nt):
        tk = ts[k]
        # deliver the measurements that have arrived by t_k
        while pending and pending[0][0] <= tk + 1e-12:
            _, tj, yj = pending.pop(0)
            if model_t:
                uhat = interpolate_pose(np.array(model_t), np.array(model_pose), [tj])[0]
                b = b + feedback_gain * ((yj - uhat) - b)
        dist[k] = b
        model_t.append(tk)
        r = ctrl.step(targets_next[k] - b)
        model_pose.append(r.model_pose)
        err = pose_error(r.model_pose, interpolate_pose(t_traj, pose_traj, [tk])[0] - b)
        merr_mm[k], merr_deg[k] = err[0][0], err[1][0]
        cmds[k], limits[k] = r.command_pa, r.limits
        solve_t[k], step_t[k] = r.solve_time_s, r.step_time_s
        # the true head over [t_k, t_k+1) under the held command
        t1 = float(ts[k + 1]) if k + 1 < nt else t_end
        hist = PressureHistory([tk], r.command_pa[None, :], p_true, truth.time_constant_s)
        sol = integrate(dyn, y, tk, t1, hist.at, rtol=rtol)
        nfev += sol.nfev
        sel = (t_out > tk) & (t_out <= t1)
        if np.any(sel):
            states[sel] = sol.sol(t_out[sel]).T
        while j_meas < t_meas_all.size and t_meas_all[j_meas] <= t1 + 1e-12:
            tj = float(t_meas_all[j_meas])
            if tj >= tk - 1e-12:
                uj, _ = dyn.split(sol.sol(tj) if tj > tk else y)
                yj = _noisy(uj, rng, tracker)
                meas_t.append(tj)
                meas.append(yj)
                pending.append((tj + tracker.latency_s, tj, yj))
            j_meas += 1
        y = sol.y[:, -1]
        p_true = hist.at(t1)
        if progress is not None and (k % 25 == 0 or k == nt - 1):
            progress(t1 - ts[0], t_end - ts[0])
    full = PressureHistory(ts, cmds, truth.operating_pressures_pa, truth.time_constant_s)
    sim = _result(truth, dyn, t_out, states, full, nfev)
    return ClosedLoopResult(
        sim,
        ts,
        cmds,
        np.array(meas_t),
        np.array(meas).reshape(-1, 6),
        dist,
        merr_mm,
        merr_deg,
        limits,
        solve_t,
        step_t,
        tracker,
        float(feedback_gain),
    )
