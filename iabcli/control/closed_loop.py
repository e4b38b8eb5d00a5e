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
from enum import StrEnum
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from .coupled import ExponentialHead
from .mpc import DelayMpc
from .plant import ContactPlant
from .pneumatics import PneumaticParameters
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
class PressureGate:
    """A beam interlock on the bladder pressures: a fast push by the patient (a cough) compresses
    the domes' gas long before the tracker can report it (docs/pneumatics.md, "Beam gate").

    Each bladder's pressure is measured at the dome (a transducer there or on a sensing tap;
    sampled at the control rate, white noise ``noise_pa``) and compared with what the
    controller's own commands predict through the linear chain
    (:class:`~iabcli.control.coupled.LinearChain`); where any residual exceeds ``threshold_pa``
    the beam is held at once, and stays held until the tracker delivers a measurement sampled
    after the last alarm that is within the gate's tolerances.

    Attributes
    ----------
    threshold_pa : alarm threshold on the residual [Pa] (default 1.5 kPa; the residual of
        breathing and drift stays below 0.5 kPa on paper-8iab, a cough's reaches 3.5 kPa)
    noise_pa : standard deviation of the pressure measurement [Pa] (default 50 Pa)
    """

    threshold_pa: float = 1.5e3
    noise_pa: float = 50.0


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
    beam_on : (N,) bool on the simulation's output grid: the beam gate (on while the latest
        delivered measurement is within the gate tolerances of its target)
    gate_mm, gate_deg : the gate's tolerances
    integrator : "exponential" (the coupled plant, fixed step) or "rk45" (the reference)
    pressure_gate : PressureGate or None (the beam gated on the tracker alone)
    pressure_residual_pa : (K,) largest |measured − predicted| bladder pressure at each step
        [Pa] (None without a pressure gate)
    pressure_alarm_t_s : (A,) the steps whose residual exceeded the threshold [s]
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
    beam_on: np.ndarray | None = None
    gate_mm: float = 0.5
    gate_deg: float = 0.5
    integrator: str = "rk45"
    pressure_gate: PressureGate | None = None
    pressure_residual_pa: np.ndarray | None = None
    pressure_alarm_t_s: np.ndarray | None = None

    def limited_by(self) -> tuple[str, ...]:
        return limit_names(int(np.bitwise_or.reduce(self.limits)) if self.limits.size else 0)


def _noisy(pose: np.ndarray, rng, tracker: TrackerModel) -> np.ndarray:
    out = pose.copy()
    out[:3] += rng.normal(0.0, tracker.noise_m, 3)
    noise = Rotation.from_rotvec(rng.normal(0.0, tracker.noise_rad, 3))
    out[3:] = (noise * Rotation.from_rotvec(pose[3:])).as_rotvec()
    return out


class Integrator(StrEnum):
    """How the true head is integrated in closed loop."""

    EXPONENTIAL = "exponential"  # the coupled plant with its pneumatic chain, fixed step
    RK45 = "rk45"  # the reference: solve_ivp on the first-order valve plant


class Controller(StrEnum):
    """Which controller closes the loop."""

    QP = "qp"  # the per-step schedule QP (contact constraints, first-order valve model)
    MPC = "mpc"  # the receding-horizon MPC over the pneumatic chain (iabcli.control.mpc)


def _model_at(ts, model_pose, count: int, t: float) -> np.ndarray:
    """The model pose (6,) at time ``t`` interpolated in the first ``count`` steps (held beyond
    them): :func:`interpolate_pose` on the bracketing steps only (the history grows each step)."""
    j = int(np.searchsorted(ts[:count], t))
    lo, hi = max(j - 2, 0), min(j + 2, count)
    return interpolate_pose(ts[lo:hi], model_pose[lo:hi], [t])[0]


def beam_gate(
    measurement_t_s,
    measurements,
    latency_s,
    t_traj,
    pose_traj,
    t_out,
    gate_mm,
    gate_deg,
    alarm_t_s=None,
) -> np.ndarray:
    """The beam gate (N,) bool at times ``t_out``: on while the latest measurement delivered
    (sampled at ``t_j``, delivered ``latency_s`` later) is within ``gate_mm`` and ``gate_deg`` of
    the target at ``t_j``; held before the first delivery. With pressure alarms at times
    ``alarm_t_s`` (:class:`PressureGate`) also held from each alarm until a measurement sampled
    after it is delivered."""
    tj = np.asarray(measurement_t_s, float)
    t_out = np.asarray(t_out, float)
    if tj.size == 0:
        return np.zeros(t_out.size, bool)
    target = interpolate_pose(np.asarray(t_traj, float), np.asarray(pose_traj, float), tj)
    e_mm, e_deg = pose_error(np.asarray(measurements, float).reshape(-1, 6), target)
    ok = (e_mm <= gate_mm) & (e_deg <= gate_deg)
    k = np.searchsorted(tj + latency_s, t_out + 1e-12, side="right") - 1
    on = np.where(k >= 0, ok[np.maximum(k, 0)], False)
    alarms = np.sort(np.asarray([] if alarm_t_s is None else alarm_t_s, float))
    if alarms.size:
        ia = np.searchsorted(alarms, t_out + 1e-12, side="right") - 1
        last_alarm = np.where(ia >= 0, alarms[np.maximum(ia, 0)], -np.inf)
        sampled = np.where(k >= 0, tj[np.maximum(k, 0)], -np.inf)
        on &= sampled > last_alarm + 1e-12
    return on


def pressure_alarms(
    sim: SimulationResult, chain, step_rows: np.ndarray, gate: PressureGate, rng
) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (K,) [Pa] and alarm flags (K,) of the :class:`PressureGate` at the control
    steps: the true bladder pressures at output rows ``step_rows`` (plus measurement noise)
    against the linear chain (``chain``, discretised at the output step) run on the commands in
    force over each output step."""
    pred = np.vstack(
        [chain.initial[chain.out_rows][None, :], chain.bladder_pressures(sim.commands_pa[1:])]
    )
    true = sim.pressures_pa[:, chain.idx]
    meas = true[step_rows] + rng.normal(0.0, gate.noise_pa, (step_rows.size, chain.idx.size))
    resid = np.max(np.abs(meas - pred[step_rows]), axis=1)
    return resid, resid > gate.threshold_pa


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
    *,
    pneumatics: PneumaticParameters | None = None,
    patient_motion: tuple | None = None,
    hysteresis_pa: float = 0.0,
    gate_mm: float = 0.5,
    gate_deg: float = 0.5,
    integrator: Integrator = Integrator.EXPONENTIAL,
    controller: Controller = Controller.QP,
    pressure_gate: PressureGate | None = None,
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
    output_rate_hz, rtol : simulation output rate and (RK45) integrator tolerance
    lead_in_s : float
        Run the loop this long on the first target before the trajectory starts (the loop then
        starts the trajectory settled, e.g. after removing a model error); the results include
        the lead-in (times before ``t_traj[0]``).
    progress : callable(t_done, t_total), optional
    pneumatics : PneumaticParameters, optional
        The true head's pneumatic chain (default: the first-order valve lag alone).
    patient_motion : (t (M,), pose (M, 6)), optional
        The head's own motion, unknown to the controller (:func:`patient_wrench`).
    hysteresis_pa : float
        Play between each bladder's pressure and the pressure its force follows [Pa].
    gate_mm, gate_deg : beam-gate tolerances on the delivered measurements
    integrator : Integrator
        EXPONENTIAL (the coupled plant, :class:`~iabcli.control.coupled.CoupledHead`) or RK45
        (the reference: first-order valves only, no patient motion, no hysteresis).
    controller : Controller
        QP (the per-step schedule QP) or MPC (:class:`~iabcli.control.mpc.DelayMpc` over the
        chain ``pneumatics``, which it knows).
    pressure_gate : PressureGate, optional
        Also hold the beam on the bladder pressures (EXPONENTIAL only).
    """
    t_traj = np.asarray(t_traj, float)
    pose_traj = np.asarray(pose_traj, float)
    if lead_in_s > 0:
        t_traj = np.concatenate([[t_traj[0] - lead_in_s], t_traj])
        pose_traj = np.vstack([pose_traj[:1], pose_traj])
    truth = plant if true_plant is None else true_plant
    use_mpc = Controller(controller) is Controller.MPC
    ctrl: ScheduleController | DelayMpc
    if use_mpc:
        ctrl = DelayMpc(plant, pneumatics or PneumaticParameters.first_order(), options)
    else:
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
    true_head: _Rk45Head | ExponentialHead
    if Integrator(integrator) is Integrator.RK45:
        if patient_motion is not None or hysteresis_pa > 0 or pressure_gate is not None:
            raise ValueError(
                "the RK45 reference has no patient motion, no hysteresis and no pressure gate"
            )
        true_head = _Rk45Head(truth, rtol, output_rate_hz, ts[0])
    else:
        true_head = ExponentialHead(
            truth,
            pneumatics or PneumaticParameters.first_order(),
            dt,
            output_rate_hz,
            hysteresis_pa,
            patient_motion,
            ts[0],
            t_end,
        )
    nt = ts.size
    cmds = np.zeros((nt, plant.n))
    dist = np.zeros((nt, 6))
    limits = np.zeros(nt, dtype=int)
    solve_t, step_t = np.zeros(nt), np.zeros(nt)
    targets_now = interpolate_pose(t_traj, pose_traj, ts)
    # the controller's model pose at each step (for û(t_j)), and the delivered measurements
    model_pose = np.zeros((nt, 6))
    meas_t: list[float] = []
    meas: list[np.ndarray] = []
    pending: list[tuple[float, float, np.ndarray]] = []  # (deliver at, sampled at, value)
    b = np.zeros(6)
    j_meas = 0
    for k in range(nt):
        tk = ts[k]
        # deliver the measurements that have arrived by t_k
        while pending and pending[0][0] <= tk + 1e-12:
            _, tj, yj = pending.pop(0)
            if k:
                b = b + feedback_gain * ((yj - _model_at(ts, model_pose, k, tj)) - b)
        dist[k] = b
        if isinstance(ctrl, DelayMpc):
            ahead = tk + dt * np.arange(1, ctrl.h + 1)
            r = ctrl.step(interpolate_pose(t_traj, pose_traj, ahead) - b)
        else:
            r = ctrl.step(targets_next[k] - b)
        model_pose[k] = r.model_pose
        cmds[k], limits[k] = r.command_pa, r.limits
        solve_t[k], step_t[k] = r.solve_time_s, r.step_time_s
        t1 = float(ts[k + 1]) if k + 1 < nt else t_end
        true_head.advance(tk, t1, r.command_pa)
        while j_meas < t_meas_all.size and t_meas_all[j_meas] <= t1 + 1e-12:
            tj = float(t_meas_all[j_meas])
            if tj >= tk - 1e-12:
                yj = _noisy(true_head.pose_at(tj), rng, tracker)
                meas_t.append(tj)
                meas.append(yj)
                pending.append((tj + tracker.latency_s, tj, yj))
            j_meas += 1
        if progress is not None and (k % 25 == 0 or k == nt - 1):
            progress(t1 - ts[0], t_end - ts[0])
    # the model's miss of its corrected target at every step (one batched evaluation)
    merr_mm, merr_deg = pose_error(model_pose, targets_now - dist)
    sim = true_head.result(ts, cmds)
    resid = alarm_t = None
    if pressure_gate is not None and isinstance(true_head, ExponentialHead):
        from .coupled import LinearChain

        chain = LinearChain.of(plant, pneumatics or PneumaticParameters.first_order(), true_head.h)
        rows = true_head.nsub * np.arange(nt)  # the output rows at the control steps
        gate_rng = np.random.default_rng([tracker.seed, 1])  # a stream of its own
        resid, alarm = pressure_alarms(sim, chain, rows, pressure_gate, gate_rng)
        alarm_t = ts[alarm]
    beam_on = beam_gate(
        meas_t, meas, tracker.latency_s, t_traj, pose_traj, sim.t_s, gate_mm, gate_deg, alarm_t
    )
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
        beam_on,
        float(gate_mm),
        float(gate_deg),
        str(Integrator(integrator)),
        pressure_gate,
        resid,
        alarm_t,
    )


class _Rk45Head:
    """The reference true head: solve_ivp (RK45) period by period on first-order valves."""

    def __init__(self, truth: ContactPlant, rtol: float, output_rate_hz: float, t0: float):
        self.truth, self.rtol, self.rate, self.t0 = truth, rtol, output_rate_hz, t0
        self.dyn = HeadDynamics(truth)
        self.p = truth.operating_pressures_pa.copy()
        self.y = self.dyn.initial_state(truth.static_pose(self.p))
        self.t_out: list[float] = [t0]
        self.states: list[np.ndarray] = [self.y]
        self.nfev = 0
        self.sol: Any = None  # the last period's solve_ivp solution (dense output)
        self.t_start = t0

    def advance(self, tk: float, t1: float, command_pa) -> None:
        hist = PressureHistory([tk], command_pa[None, :], self.p, self.truth.time_constant_s)
        sol = integrate(self.dyn, self.y, tk, t1, hist.at, rtol=self.rtol)
        self.nfev += sol.nfev
        k0 = int(np.floor((tk - self.t0) * self.rate + 1e-9)) + 1
        k1 = int(np.floor((t1 - self.t0) * self.rate + 1e-9))
        for kk in range(k0, k1 + 1):
            tt = self.t0 + kk / self.rate
            if tk < tt <= t1:
                self.t_out.append(tt)
                self.states.append(sol.sol(tt))
        self.sol, self.t_start, self.y0 = sol, tk, self.y
        self.y = sol.y[:, -1]
        self.p = hist.at(t1)

    def pose_at(self, t: float) -> np.ndarray:
        y = self.sol.sol(t) if t > self.t_start else self.y0
        return self.dyn.split(y)[0]

    def result(self, ts, cmds) -> SimulationResult:
        full = PressureHistory(
            ts, cmds, self.truth.operating_pressures_pa, self.truth.time_constant_s
        )
        t_out = np.array(self.t_out)
        return _result(self.truth, self.dyn, t_out, np.array(self.states), full, self.nfev)
