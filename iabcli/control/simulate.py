"""Time-domain simulation of the head on its IABs under a pressure schedule (scipy ``solve_ivp``).

State ``y = (d, θ, v_c, ω)`` (12): head translation [m], rotation vector [rad], velocity of the
inertial centre of mass (head + moving dome mass) [m/s] and spatial angular velocity [rad/s].
Newton–Euler about the inertial centre ``p_c = R c̃ + d`` (docs/model/dynamics.md):

    m̃ v̇_c = f,      Ĩ_w ω̇ = m_c − ω × Ĩ_w ω,     Ĩ_w = R Ĩ Rᵀ,
    ḋ = v_c − ω × R c̃,   θ̇ = J_l(θ)⁻¹ ω      (exponential coordinates: proper SO(3) kinematics)

with ``(f, m)`` the plant's wrench (non-linear contacts, dampers, gravity;
:class:`~iabcli.control.plant.ContactPlant`) and ``m_c = m_O − p_c × f``.

Valves: a first-order lag ``Ṗ = (z − P)/τ`` behind the commanded pressure ``z``, held between
schedule rows (the rig sets each row at its time). For a held command the lag has the closed form
``P(t) = z_k + (P_k − z_k) e^{−(t − t_k)/τ}``, so the pressures are exact functions of time and the
integrator sees only the mechanics; it is stopped at every row so no command edge is stepped over.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..grasp.contact_model import ContactModel
from .plant import ContactPlant, ControlFault, _cross, _rotation_matrix, left_jacobian_inverse
from .schedule_qp import pose_error

#: Default output rate of simulated trajectories [Hz].
OUTPUT_RATE_HZ = 100.0


class PressureHistory:
    """Actual valve pressures under held commands with a first-order lag (exact).

    Parameters
    ----------
    t_s : (N,) command times [s] (row ``k`` holds from ``t_k`` to ``t_k+1``; the last one forever)
    commands_pa : (N, n) commands [Pa]
    initial_pa : (n,) actual pressures before ``t_0`` (held) [Pa]
    time_constant_s : τ (0: no lag, the pressures follow the commands at once)
    """

    def __init__(self, t_s, commands_pa, initial_pa, time_constant_s: float):
        self.t = np.asarray(t_s, dtype=float)
        self.z = np.asarray(commands_pa, dtype=float)
        self.tau = float(time_constant_s)
        start = np.empty_like(self.z)
        p = np.asarray(initial_pa, dtype=float).copy()
        self.initial = p.copy()
        for k in range(self.t.size):
            start[k] = p
            if k + 1 < self.t.size:
                p = self._relax(p, self.z[k], self.t[k + 1] - self.t[k])
        self.start = start

    def _relax(self, p, z, dt):
        if self.tau <= 0:
            return np.array(z, dtype=float)
        return z + (p - z) * np.exp(-dt / self.tau)

    def at(self, t: float) -> np.ndarray:
        """Actual pressures (n,) at time ``t``."""
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        if k < 0:
            return self.initial.copy()
        return self._relax(self.start[k], self.z[k], t - self.t[k])

    def command_at(self, t: float) -> np.ndarray:
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        return self.initial.copy() if k < 0 else self.z[k].copy()


@dataclass(frozen=True)
class SimulationResult:
    """Simulated head motion.

    Attributes
    ----------
    t_s : (N,) output times [s]
    pose : (N, 6) head pose ``(d [m]; θ [rad])``
    twist : (N, 6) ``(v [m/s]; ω [rad/s])`` of the head origin point
    pressures_pa : (N, n) actual valve pressures [Pa]
    commands_pa : (N, n) commanded pressures in force [Pa]
    normal_force_n : (N, n) elastic normal contact forces [N]
    cone_utilisation : (N, n) ``max(‖f_t‖/(μ F_n), |m_n|/(γ F_n))`` (inf where F_n ≤ 0)
    nfev : right-hand-side evaluations
    """

    t_s: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    pressures_pa: np.ndarray
    commands_pa: np.ndarray
    normal_force_n: np.ndarray
    cone_utilisation: np.ndarray
    nfev: int


class HeadDynamics:
    """The equations of motion of the head on a :class:`ContactPlant` (module docs)."""

    def __init__(self, plant: ContactPlant):
        self.plant = plant
        self.mass = plant.inertial_mass_kg
        self.com = plant.inertial_com_m
        self.inertia = plant.inertia_about_com_kg_m2
        self.inertia_inv = np.linalg.inv(self.inertia)

    def initial_state(self, pose=None, twist=None) -> np.ndarray:
        """State (12,) for a pose ``(d; θ)`` and a twist ``(v_origin; ω)`` (default: at rest)."""
        u = np.zeros(6) if pose is None else np.asarray(pose, float)
        xi = np.zeros(6) if twist is None else np.asarray(twist, float)
        rot = _rotation_matrix(u[3:])
        vc = xi[:3] + np.cross(xi[3:], rot @ self.com)
        return np.concatenate([u, vc, xi[3:]])

    def split(self, y, rotation=None):
        """Pose (6,) and twist (6,) of the head origin from a state (12,); ``rotation`` is
        ``R(θ)`` (3, 3) of the state when the caller has it."""
        u = y[:6]
        rot = _rotation_matrix(u[3:]) if rotation is None else rotation
        return u, self._twist(y, rot @ self.com)

    def _twist(self, y, rc):
        """The head origin's twist ``(v_com − ω × R c_com; ω)`` (6,) of a state (12,), with
        ``R c_com`` (3,) [m] given."""
        w = y[9:12]
        return np.concatenate([y[6:9] - _cross(w, rc), w])

    def rhs(self, t, y, pressures_pa, external_wrench=None, rotation=None):
        """``ẏ`` (12,) at state ``y`` under IAB pressures (n,) and an optional external wrench
        ``(f [N]; m [N·m])`` about the head origin (the patient's own push); ``rotation`` is
        ``R(θ)`` (3, 3) of the state when the caller has it."""
        u = y[:6]
        rot = _rotation_matrix(u[3:]) if rotation is None else rotation
        w = y[9:12]
        rc = rot @ self.com
        xi = self._twist(y, rc)  # = split(y)[1], R c_com kept for the moment below
        wrench = self.plant.wrench(u, pressures_pa, xi, rot)
        if external_wrench is not None:
            wrench = wrench + external_wrench
        f = wrench[:3]
        pc = rc + u[:3]
        mc = wrench[3:] - _cross(pc, f)
        iw = rot @ self.inertia @ rot.T
        # Ĩ_w⁻¹ = R Ĩ⁻¹ Rᵀ: two products instead of a 3×3 solve (the hot path)
        wdot = rot @ (self.inertia_inv @ (rot.T @ (mc - _cross(w, iw @ w))))
        out = np.empty(12)
        out[0:3] = xi[:3]
        out[3:6] = left_jacobian_inverse(u[3:]) @ w
        out[6:9] = f / self.mass
        out[9:12] = wdot
        return out

    def kinetic_energy(self, y) -> float:
        rot = _rotation_matrix(y[3:6])
        w = y[9:12]
        return float(0.5 * self.mass * y[6:9] @ y[6:9] + 0.5 * w @ (rot @ self.inertia @ rot.T) @ w)

    def energy(self, y, pressures_pa) -> float:
        """Kinetic plus potential energy [J] (meaningful for constant pressures)."""
        return self.kinetic_energy(y) + self.plant.potential_energy(y[:6], pressures_pa)


def _atol(plant: ContactPlant) -> np.ndarray:
    lm = plant.length_m
    return np.concatenate(
        [np.full(3, 1e-9), np.full(3, 1e-9 / lm), np.full(3, 1e-8), np.full(3, 1e-8 / lm)]
    )


def integrate(
    dynamics: HeadDynamics,
    y0,
    t0: float,
    t1: float,
    pressure_at: Callable,
    t_eval=None,
    method: str = "RK45",
    rtol: float = 1e-7,
    max_step: float = np.inf,
):
    """Integrate the head from ``y0`` at ``t0`` to ``t1`` with pressures ``pressure_at(t)``.

    Returns the ``solve_ivp`` solution (dense output on); raises ControlFault if it fails.
    """
    sol = solve_ivp(
        lambda t, y: dynamics.rhs(t, y, pressure_at(t)),
        (t0, t1),
        y0,
        method=method,
        t_eval=t_eval,
        rtol=rtol,
        atol=_atol(dynamics.plant),
        max_step=max_step,
        dense_output=True,
    )
    if not sol.success:
        raise ControlFault(f"integration failed at t = {sol.t[-1]:.4g} s: {sol.message}")
    return sol


def contact_loads(plant: ContactPlant, pose, pressures_pa):
    """Normal forces and cone utilisations at poses (..., 6), pressures (..., n) -> (..., n)
    each (elastic forces; all poses in one batched evaluation)."""
    pose = np.asarray(pose, float)
    con = plant.contact_states(pose.reshape(-1, 6), np.reshape(pressures_pa, (-1, plant.n)))
    shape = (*pose.shape[:-1], plant.n)
    fn = con.normal_n.reshape(shape)
    pos = fn > 0
    safe = np.where(pos, fn, 1.0)
    tang = con.tangential_n.reshape((*shape, 2))
    torsion = con.torsion_nm.reshape(shape)
    if plant.model == ContactModel.FRICTIONLESS:
        util = np.zeros(shape)
    else:
        util = np.linalg.norm(tang, axis=-1) / (plant.friction * safe)
        if plant.model == ContactModel.SOFT_FINGER:
            util = np.maximum(util, np.abs(torsion) / (np.maximum(plant.gamma_m, 1e-300) * safe))
    return fn, np.where(pos, util, np.inf)


def simulate_schedule(
    plant: ContactPlant,
    t_s,
    commands_pa,
    *,
    initial_pressures_pa=None,
    t_end_s: float | None = None,
    output_rate_hz: float = OUTPUT_RATE_HZ,
    method: str = "RK45",
    rtol: float = 1e-7,
    progress: Callable[[float, float], None] | None = None,
) -> SimulationResult:
    """Simulate the head under a pressure schedule.

    Parameters
    ----------
    plant : ContactPlant
    t_s : (N,) schedule row times [s]
    commands_pa : (N, n) commanded pressures [Pa] (held from each row to the next)
    initial_pressures_pa : (n,), optional
        Actual pressures before the first row (default: the operating point); the head starts at
        rest in the static pose they hold.
    t_end_s : float, optional
        End of the simulation (default: the last row plus one row period).
    output_rate_hz : float
        Output sample rate (plus the row times' end points).
    method, rtol : solve_ivp settings
    progress : callable(t_done, t_total), optional

    Returns
    -------
    SimulationResult
    """
    t_s = np.asarray(t_s, dtype=float)
    z = np.asarray(commands_pa, dtype=float)
    p0 = (
        plant.operating_pressures_pa
        if initial_pressures_pa is None
        else np.asarray(initial_pressures_pa, float)
    )
    hist = PressureHistory(t_s, z, p0, plant.time_constant_s)
    dt_row = float(np.median(np.diff(t_s))) if t_s.size > 1 else 1.0 / output_rate_hz
    t_end = float(t_s[-1] + dt_row) if t_end_s is None else float(t_end_s)
    t_start = float(t_s[0])
    n_out = int(np.floor((t_end - t_start) * output_rate_hz + 1e-9)) + 1
    t_out = t_start + np.arange(n_out) / output_rate_hz
    dyn = HeadDynamics(plant)
    y = dyn.initial_state(plant.static_pose(p0))
    # integrate row by row: the pressures are smooth inside a row
    edges = np.concatenate([t_s[(t_s > t_start) & (t_s < t_end)], [t_end]])
    states = np.zeros((n_out, 12))
    states[0] = y
    nfev = 0
    t_prev = t_start
    for t_next in edges:
        if t_next <= t_prev:
            continue
        sel = (t_out > t_prev) & (t_out <= t_next)
        sol = integrate(dyn, y, t_prev, t_next, hist.at, method=method, rtol=rtol)
        nfev += sol.nfev
        if np.any(sel):
            states[sel] = sol.sol(t_out[sel]).T
        y = sol.y[:, -1]
        t_prev = t_next
        if progress is not None:
            progress(t_prev - t_start, t_end - t_start)
    return _result(plant, dyn, t_out, states, hist, nfev)


def _result(plant, dyn, t_out, states, hist, nfev) -> SimulationResult:
    n_out = t_out.size
    pose = np.zeros((n_out, 6))
    twist = np.zeros((n_out, 6))
    pres = np.zeros((n_out, plant.n))
    cmd = np.zeros((n_out, plant.n))
    for i, (t, y) in enumerate(zip(t_out, states, strict=False)):
        pose[i], twist[i] = dyn.split(y)
        pres[i] = hist.at(t)
        cmd[i] = hist.command_at(t)
    fn, util = contact_loads(plant, pose, pres)
    return SimulationResult(t_out, pose, twist, pres, cmd, fn, util, int(nfev))


@dataclass(frozen=True)
class TrackingMetrics:
    """Tracking error of a simulated pose history against a target trajectory.

    Errors are sampled on the simulation's uniform output grid, so fractions are fractions of time.

    Attributes
    ----------
    max_error_mm, p90_error_mm : translation error norm, max and 90th percentile [mm]
    max_error_deg, p90_error_deg : rotation error angle, max and 90th percentile [deg]
    rms_error_mm, rms_error_deg
    fraction_within : fraction of time within both tolerances
    fraction_within_mm, fraction_within_deg : fractions for each tolerance alone
    tolerance_mm, tolerance_deg : the tolerances (the rigid positioners' 0.5 mm / 0.5°)
    samples : number of samples
    """

    max_error_mm: float
    p90_error_mm: float
    max_error_deg: float
    p90_error_deg: float
    rms_error_mm: float
    rms_error_deg: float
    fraction_within: float
    fraction_within_mm: float
    fraction_within_deg: float
    tolerance_mm: float
    tolerance_deg: float
    samples: int

    def as_dict(self) -> dict:
        from dataclasses import asdict

        return asdict(self)


def tracking_errors(t_s, pose, t_traj, pose_traj):
    """Translation [mm] and rotation [deg] errors (N,) of poses at ``t_s`` against the target
    trajectory interpolated linearly (held beyond its ends)."""
    from .schedule_qp import interpolate_pose

    target = interpolate_pose(np.asarray(t_traj, float), np.asarray(pose_traj, float), t_s)
    return pose_error(pose, target)


def tracking_metrics(
    t_s, pose, t_traj, pose_traj, tolerance_mm: float = 0.5, tolerance_deg: float = 0.5
) -> TrackingMetrics:
    """:class:`TrackingMetrics` of poses (N, 6) at uniform times ``t_s`` against a trajectory."""
    e_mm, e_deg = tracking_errors(t_s, pose, t_traj, pose_traj)
    ok_mm, ok_deg = e_mm <= tolerance_mm, e_deg <= tolerance_deg
    return TrackingMetrics(
        max_error_mm=float(e_mm.max()),
        p90_error_mm=float(np.percentile(e_mm, 90)),
        max_error_deg=float(e_deg.max()),
        p90_error_deg=float(np.percentile(e_deg, 90)),
        rms_error_mm=float(np.sqrt(np.mean(e_mm**2))),
        rms_error_deg=float(np.sqrt(np.mean(e_deg**2))),
        fraction_within=float(np.mean(ok_mm & ok_deg)),
        fraction_within_mm=float(np.mean(ok_mm)),
        fraction_within_deg=float(np.mean(ok_deg)),
        tolerance_mm=float(tolerance_mm),
        tolerance_deg=float(tolerance_deg),
        samples=int(e_mm.size),
    )
