"""The true head for simulation: rigid-body mechanics coupled to each channel's pneumatic chain,
integrated with a fixed-step exponential integrator suited to the stiff plant.

State ``x = (y (12), p_r (m), line (m · 2N))``: the head state of
:class:`~iabcli.control.simulate.HeadDynamics`, the regulator output pressures of the ``m``
actuated channels and their lumped lines (:class:`~iabcli.control.pneumatics.PneumaticLine`;
the last node of each line is its bladder). Passive supports have no channel. The right-hand
side (docs/pneumatics.md):

    ẏ = head dynamics under the bladder pressures P and the external (patient) wrench,
    ṗ_r = clip((clip(z, 0, p_supply) − p_r)/τ, ±ṗ_max),
    ẋ_line = A_line x_line + b_in p_r − b_flow A ṡ        (A ṡ: the dome's own volume rate).

**Integrator.** Exponential Euler with a frozen Jacobian (Hochbruck & Ostermann 2010, exponential
Rosenbrock-type methods): ``x_{k+1} = x_k + h φ₁(hJ) f(x_k)``, ``φ₁(z) = (eᶻ − 1)/z``. The
linear part (line acoustics, trapped-gas stiffness, contact springs and dampers) is integrated
exactly whatever its stiffness, so the step ``h`` is set by the commands and outputs (the control
period), not by the 10–100 Hz line and head modes; only the non-linearity of the contacts is
first order in ``h``. ``J`` is the analytic linearisation of the coupled plant (the plant's
``∂w/∂u``, ``∂w/∂P``, the damper matrix and the rigid-body kinematics), refreshed every
``refresh_s`` or when the pressures or pose have moved since (fixed points are exact whatever
``J``: ``f(x) = 0`` is a fixed point of the step).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, lu_factor, lu_solve, matrix_balance

from ..grasp.matrix import skew
from .plant import ContactPlant, ControlFault, _cross, _rotation_matrix, left_jacobian_inverse
from .pneumatics import ATMOSPHERE_PA, PneumaticLine, PneumaticParameters
from .schedule_qp import interpolate_pose
from .simulate import HeadDynamics, SimulationResult, contact_loads

__all__ = [
    "CoupledHead",
    "ExponentialHead",
    "LinearChain",
    "bladder_gas",
    "coupled_modes_hz",
    "patient_wrench",
    "simulate_commands",
]

#: Re-linearise the coupled plant when a bladder pressure moved more than this since [Pa].
REFRESH_PRESSURE_PA = 5e3
#: ... or the head more than this [m] (rotations scaled by the contact distance).
REFRESH_POSE_M = 0.3e-3


def bladder_gas(plant: ContactPlant, pressures_pa, standoff_m=None):
    """Gas volume ``V`` [m³] and wall compliance ``∂V/∂P`` [m³/Pa] of each dome, (n,) each.

    From the actuator model's ``gas_volume(P, s)`` (the membrane model's volume and dV/dP) or
    ``volume_m3(P, s)`` (central differences in P) when it has one, else a paraboloid filling the
    standoff (``V = π a² s/2``, ``∂V/∂P = 0``: a rigid-walled dome).
    """
    p = np.asarray(pressures_pa, float)
    s = plant.standoff_m if standoff_m is None else np.asarray(standoff_m, float)
    vol, dvdp = np.empty(plant.n), np.zeros(plant.n)
    radius = np.asarray(plant.mechanism.disc_radius_m, float)
    for i, act in enumerate(plant.actuators):
        act = getattr(act, "base", act)  # a force-scaled model has its base's gas
        gas = getattr(act, "gas_volume", None)
        if gas is not None:
            g = gas(p[i : i + 1], s[i : i + 1])
            vol[i] = float(np.ravel(g.volume_m3)[0])
            dvdp[i] = max(float(np.ravel(g.dvolume_dpressure_m3_per_pa)[0]), 0.0)
            continue
        f = getattr(act, "volume_m3", None)
        if f is None:
            vol[i] = 0.5 * np.pi * radius[i] ** 2 * s[i]
            continue
        dp = max(1e-3 * p[i], 50.0)
        vol[i] = float(np.asarray(f(p[i : i + 1], s[i : i + 1])).ravel()[0])
        hi = float(np.asarray(f(p[i : i + 1] + dp, s[i : i + 1])).ravel()[0])
        lo = float(np.asarray(f(p[i : i + 1] - dp, s[i : i + 1])).ravel()[0])
        dvdp[i] = max((hi - lo) / (2 * dp), 0.0)
    return vol, dvdp


def coupled_modes_hz(plant: ContactPlant, params: PneumaticParameters) -> np.ndarray:
    """Frequencies [Hz] of the oscillatory modes of the coupled head (mechanics + chains) at the
    operating point, ascending: the imaginary eigenvalues of its Jacobian, as damped ``|λ|/2π``."""
    head = CoupledHead(plant, params, 0.01)
    ev = np.linalg.eigvals(head.jacobian(head.initial_state()))
    return np.sort(np.abs(ev[np.imag(ev) > 1e-6])) / (2 * np.pi)


def _phi1_h(jac: np.ndarray, h: float) -> np.ndarray:
    """``h φ1(hJ) = J⁻¹ (e^{hJ} − I)``; through the augmented exponential
    ``exp([[hJ, hI], [0, 0]])`` (top-right block) where ``J`` is singular (closed valves
    conserve the trapped gas: a zero eigenvalue)."""
    import warnings

    from scipy.linalg import LinAlgWarning

    dim = jac.shape[0]
    phi = expm(h * jac)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LinAlgWarning)  # singular J: handled below
        lu, piv = lu_factor(jac, check_finite=False)
    diag = np.abs(np.diag(lu))
    if diag.min() > 1e-10 * diag.max():
        return lu_solve((lu, piv), phi - np.eye(dim))
    aug = np.zeros((2 * dim, 2 * dim))
    aug[:dim, :dim] = h * jac
    aug[:dim, dim:] = h * np.eye(dim)
    return expm(aug)[:dim, dim:]


@dataclass
class _Jacobian:
    phi1_h: np.ndarray  # h φ1(hJ)
    pressures: np.ndarray
    pose: np.ndarray
    t: float


class CoupledHead:
    """The head on its contacts with a pneumatic chain per actuated channel (module docs).

    Parameters
    ----------
    plant : ContactPlant
        The true head (model errors already applied).
    params : PneumaticParameters
    step_s : fixed step h [s]
    hysteresis_pa : width of a play (backlash) between each bladder's pressure and the pressure
        its force model sees (0: none) [Pa]
    refresh_s : longest time between Jacobian refreshes [s]
    valves_closed : no flow through any valve: the gas in each line and bladder is trapped
    """

    def __init__(
        self,
        plant: ContactPlant,
        params: PneumaticParameters,
        step_s: float,
        *,
        hysteresis_pa: float = 0.0,
        refresh_s: float = 0.25,
        valves_closed: bool = False,
    ):
        self.plant, self.params, self.h = plant, params, float(step_s)
        self.dyn = HeadDynamics(plant)
        self.idx = np.flatnonzero(plant.actuated_mask)
        m = self.m = self.idx.size
        p_op = plant.operating_pressures_pa
        vol, dvdp = bladder_gas(plant, p_op)
        self.volume_m3, self.dvdp_m3_pa = vol, dvdp
        n_poly = params.polytropic_index
        p_abs = p_op + ATMOSPHERE_PA
        self.bladder_compliance = vol / (n_poly * p_abs) + dvdp
        self.nseg = params.segments if params.line_length_m > 0 else 0
        self.tau = max(plant.time_constant_s, 1e-4)
        area = np.pi * (0.5 * params.line_bore_m) ** 2
        v_down = vol[self.idx] + area * params.line_length_m
        self.rate_limit = n_poly * ATMOSPHERE_PA * params.regulator_flow_m3_s / v_down
        self.dim = 12 + m + 2 * m * self.nseg
        # the pneumatic block (constant): regulator lag, lines
        npn = m + 2 * m * self.nseg
        a_pn = np.zeros((npn, npn))
        a_pn[:m, :m] = -np.eye(m) / self.tau
        self.flow_in = np.zeros((npn, m))  # ∂(line)/∂(A ṡ)
        self.lines = []
        for k, i in enumerate(self.idx):
            if not self.nseg:
                continue
            line = PneumaticLine(params, p_abs[i], self.bladder_compliance[i])
            self.lines.append(line)
            a, b = line.state_space()
            if valves_closed:  # the first section carries no flow
                a[0, :] = 0.0
                b[0, 0] = 0.0
            sl = slice(m + 2 * self.nseg * k, m + 2 * self.nseg * (k + 1))
            a_pn[sl, sl] = a
            a_pn[sl, k] = b[:, 0]
            self.flow_in[sl, k] = b[:, 1]
        self.a_pn = a_pn
        self.bladder_rows = (
            12 + m + 2 * self.nseg * np.arange(m) + 2 * self.nseg - 1
            if self.nseg
            else 12 + np.arange(m)
        )
        self.gain = plant.actuators_eval.force_gain_n_per_pa(p_op, plant.standoff_m)[self.idx]
        self.hysteresis_pa = float(hysteresis_pa)
        self.play = p_op[self.idx].copy()
        self.damping = self._damping_matrix()
        self.refresh_s = float(refresh_s)
        self._jac: _Jacobian | None = None
        self._scale: np.ndarray | None = None
        self.refreshes = 0
        self.rhs_evaluations = 0

    # -- state ---------------------------------------------------------------------------------
    def initial_state(self, pressures_pa=None) -> np.ndarray:
        """At rest in the static pose of ``pressures_pa`` (default: the operating point), every
        channel settled at its pressure."""
        p = self.plant.operating_pressures_pa if pressures_pa is None else pressures_pa
        p = np.asarray(p, float)
        x = np.zeros(self.dim)
        x[:12] = self.dyn.initial_state(self.plant.static_pose(p))
        pa = p[self.idx]
        x[12 : 12 + self.m] = pa
        for k in range(self.m if self.nseg else 0):
            base = 12 + self.m + 2 * self.nseg * k
            x[base + self.nseg : base + 2 * self.nseg] = pa[k]
        self.play = pa.copy()
        return x

    def pressures(self, x) -> np.ndarray:
        """Bladder pressures (n,) [Pa] (passive supports: their operating value)."""
        p = self.plant.operating_pressures_pa.copy()
        p[self.idx] = x[self.bladder_rows]
        return p

    def _force_pressures(self, x) -> np.ndarray:
        p = self.pressures(x)
        if self.hysteresis_pa > 0:
            p[self.idx] = self.play
        return p

    def standoff_rate(self, y, rotation=None) -> np.ndarray:
        """``ṡ`` (n,) of every contact [m/s] (the dome's axis-wise approach rate); ``rotation``:
        ``R(θ)`` of ``y`` when the caller has it."""
        rot = _rotation_matrix(y[3:6]) if rotation is None else rotation
        _, xi = self.dyn.split(y, rot)
        ro = self.plant.rolling_centres_m @ rot.T
        vel = xi[None, :3] + _cross(xi[None, 3:], ro)
        return np.sum(vel * self.plant.normals, axis=1) / self.plant.axis_cos

    # -- right-hand side -----------------------------------------------------------------------
    def rhs(self, t, x, command_pa, external_wrench=None) -> np.ndarray:
        """``ẋ`` at ``x`` under valve commands (n,) [Pa] and an external wrench (6,)."""
        self.rhs_evaluations += 1
        m = self.m
        out = np.empty(self.dim)
        y = x[:12]
        rot = _rotation_matrix(y[3:6])  # once for the head and the domes' volume rates
        out[:12] = self.dyn.rhs(t, y, self._force_pressures(x), external_wrench, rot)
        target = np.clip(np.asarray(command_pa, float)[self.idx], 0.0, self.params.supply_pa)
        pr = x[12 : 12 + m]
        rate = np.clip((target - pr) / self.tau, -self.rate_limit, self.rate_limit)
        pn = self.a_pn @ x[12:]
        pn[:m] = rate
        if self.nseg and self.params.gas_stiffness:
            pn += self.flow_in @ (self.gain * self.standoff_rate(y, rot)[self.idx])
        out[12:] = pn
        return out

    def _damping_matrix(self) -> np.ndarray:
        """``∂w/∂ξ`` (6, 6) at the operating point (the dampers are linear in the twist)."""
        plant, p = self.plant, self.plant.operating_pressures_pa
        u = plant.static_pose(p)
        w0 = plant.wrench(u, p, np.zeros(6))
        out = np.zeros((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1e-3
            out[:, j] = (plant.wrench(u, p, e) - w0) / 1e-3
        return out

    def jacobian(self, x) -> np.ndarray:
        """Analytic linearisation ``∂ẋ/∂x`` of the coupled plant at ``x`` (module docs)."""
        plant, dyn = self.plant, self.dyn
        y = x[:12]
        u = y[:6]
        p = self._force_pressures(x)
        lin = plant.linearise(u, p)
        self.gain = lin.dcontact_dp[self.idx, 2]
        rot = _rotation_matrix(u[3:])
        rc = rot @ dyn.com
        pc = rc + u[:3]
        iw = rot @ dyn.inertia @ rot.T
        to_twist = np.eye(6)  # ξ = T (v_c, ω): v = v_c + rc × ω
        to_twist[:3, 3:] = skew(rc)
        acc = np.zeros((6, 6))  # (f, m_O) -> (v̇_c, ω̇)
        acc[:3, :3] = np.eye(3) / dyn.mass
        iwi = np.linalg.inv(iw)
        acc[3:, :3] = -iwi @ skew(pc)
        acc[3:, 3:] = iwi
        jac = np.zeros((self.dim, self.dim))
        jac[0:3, 6:9] = np.eye(3)
        jac[0:3, 9:12] = skew(rc)
        jac[3:6, 9:12] = left_jacobian_inverse(u[3:])
        jac[6:12, 0:6] = acc @ lin.dw_du
        jac[6:12, 6:12] = acc @ self.damping @ to_twist
        jac[6:12, self.bladder_rows] = (acc @ lin.dw_dp)[:, self.idx]
        jac[12:, 12:] = self.a_pn
        if self.nseg and self.params.gas_stiffness:
            ro = plant.rolling_centres_m @ rot.T
            nrm = plant.normals
            # ṡ_i = [n_i, (R o_i) × n_i]·ξ / (n·a)
            srow = np.hstack([nrm, _cross(ro, nrm)]) / plant.axis_cos[:, None]
            ds = srow[self.idx] @ to_twist
            jac[12:, 6:12] = self.flow_in @ (self.gain[:, None] * ds)
        return jac

    def _refresh(self, t, x) -> _Jacobian:
        jac = self.jacobian(x)
        if self._scale is None:
            # pressures [Pa], flows [m³/s] and poses differ by 10 orders of magnitude: a diagonal
            # similarity (found once; the pattern does not change) keeps expm's norm honest
            _, (self._scale, _perm) = matrix_balance(jac, permute=False, separate=True)
        d = self._scale
        jb = jac * (1.0 / d)[:, None] * d[None, :]
        phi1_h = _phi1_h(jb, self.h)
        self.refreshes += 1
        return _Jacobian(
            phi1_h * d[:, None] * (1.0 / d)[None, :], self.pressures(x), x[:6].copy(), float(t)
        )

    def _stale(self, t, x) -> bool:
        j = self._jac
        if j is None or t - j.t >= self.refresh_s - 1e-12:
            return True
        dp = np.max(np.abs(self.pressures(x) - j.pressures))
        du = x[:6] - j.pose
        move = np.max(np.abs(du[:3])) + self.plant.length_m * np.max(np.abs(du[3:]))
        return bool(dp > REFRESH_PRESSURE_PA or move > REFRESH_POSE_M)

    def step(self, t, x, command_pa, external_wrench=None) -> np.ndarray:
        """One exponential-Euler step of length ``h`` from ``(t, x)``."""
        if self._stale(t, x):
            self._jac = self._refresh(t, x)
        assert self._jac is not None
        xn = x + self._jac.phi1_h @ self.rhs(t, x, command_pa, external_wrench)
        if not np.all(np.isfinite(xn)):
            raise ControlFault(f"the coupled head diverged at t = {t + self.h:.4g} s")
        if self.hysteresis_pa > 0:
            half = 0.5 * self.hysteresis_pa
            pb = xn[self.bladder_rows]
            self.play = np.clip(self.play, pb - half, pb + half)
        return xn


@dataclass(frozen=True)
class LinearChain:
    """The valve channels' linear chain — regulator lag and lumped lines, without the gas
    coupling and the regulator's flow limit — discretised exactly at a step ``Δt`` with the
    command held (zero-order hold): ``s' = Φ s + Γ z`` (``z`` the actuated channels' commands).

    What the MPC predicts with and the pressure alarm compares the measured bladder pressures
    against. Build with :meth:`of`.

    Attributes
    ----------
    phi : (S, S) Φ
    gam : (S, m) Γ
    out_rows : (m,) rows of the bladder pressures in the chain state
    idx : (m,) the actuated contacts
    initial : (S,) settled at the operating pressures
    """

    phi: np.ndarray
    gam: np.ndarray
    out_rows: np.ndarray
    idx: np.ndarray
    initial: np.ndarray

    @classmethod
    def of(cls, plant: ContactPlant, params: PneumaticParameters, dt: float) -> LinearChain:
        """The chain of ``plant``'s channels with pneumatics ``params`` at step ``dt`` [s]."""
        chain = CoupledHead(plant, params, dt)
        m = chain.m
        a = chain.a_pn.copy()
        b = np.zeros((a.shape[0], m))
        b[:m, :m] = np.eye(m) / chain.tau
        aug = np.zeros((a.shape[0] + m, a.shape[0] + m))
        aug[: a.shape[0], : a.shape[0]] = a * dt
        aug[: a.shape[0], a.shape[0] :] = b * dt
        e = expm(aug)
        return cls(
            e[: a.shape[0], : a.shape[0]],
            e[: a.shape[0], a.shape[0] :],
            chain.bladder_rows - 12,
            chain.idx,
            chain.initial_state()[12:],
        )

    def bladder_pressures(self, commands_pa) -> np.ndarray:
        """Bladder pressures (N, m) [Pa] after each of the commands (N, n) [Pa], each held one
        step, from the settled initial state."""
        z = np.asarray(commands_pa, float)[:, self.idx]
        s = self.initial.copy()
        out = np.empty(z.shape)
        for i in range(z.shape[0]):
            s = self.phi @ s + self.gam @ z[i]
            out[i] = s[self.out_rows]
        return out


def patient_wrench(plant: ContactPlant, t_s, pose, t_eval):
    """The wrench (K, 6) the patient must exert so that the head held at the operating pressures
    would move along ``pose(t)``: ``M ü − K u − D u̇`` with the plant's static stiffness
    ``K = ∂w/∂u`` and damper matrix ``D = ∂w/∂ξ`` at the operating point (docs/pneumatics.md,
    "Patient motion"). Sampled at ``t_eval`` (uniform) from the motion interpolated there."""
    t_eval = np.asarray(t_eval, float)
    motion = interpolate_pose(np.asarray(t_s, float), np.asarray(pose, float), t_eval)
    h = float(t_eval[1] - t_eval[0]) if t_eval.size > 1 else 1.0
    vel = np.gradient(motion, h, axis=0)
    accel = np.gradient(vel, h, axis=0)
    p = plant.operating_pressures_pa
    u0 = plant.static_pose(p)
    k = plant.linearise(u0, p).dw_du
    w0 = plant.wrench(u0, p, np.zeros(6))
    d = np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1e-3
        d[:, j] = (plant.wrench(u0, p, e) - w0) / 1e-3
    return accel @ plant.mass_matrix().T - motion @ k.T - vel @ d.T


class ExponentialHead:
    """The coupled true head driven command period by command period: fixed steps of the period
    ``dt`` split to the output rate, an output at every step (the simulators' common driver).

    Parameters
    ----------
    truth : ContactPlant
    params : PneumaticParameters
    dt : command period [s]
    output_rate_hz : least output rate [Hz]
    hysteresis_pa : bladder play [Pa]
    patient : (t (M,), pose (M, 6)) or None, the patient's own motion (:func:`patient_wrench`)
    t0, t_end : simulated span [s]
    """

    def __init__(self, truth, params, dt, output_rate_hz, hysteresis_pa, patient, t0, t_end):
        self.nsub = max(1, int(np.ceil(dt * output_rate_hz - 1e-9)))
        self.h = dt / self.nsub
        self.head = CoupledHead(truth, params, self.h, hysteresis_pa=hysteresis_pa)
        self.truth = truth
        self.x = self.head.initial_state()
        self.t_out: list[float] = [t0]
        self.states: list[np.ndarray] = [self.x]
        self.commands: list[np.ndarray] = [truth.operating_pressures_pa.copy()]
        self.t0 = t0
        self.wrench = None
        if patient is not None:
            grid = t0 + self.h * np.arange(int(np.ceil((t_end - t0) / self.h)) + 2)
            self.wrench = patient_wrench(truth, patient[0], patient[1], grid)

    def advance(self, tk: float, t1: float, command_pa) -> None:
        t = tk
        for _ in range(self.nsub):
            if t >= t1 - 1e-12:
                break
            w = None
            if self.wrench is not None:
                w = self.wrench[min(round((t - self.t0) / self.h), len(self.wrench) - 1)]
            self.x = self.head.step(t, self.x, command_pa, w)
            t = t + self.h
            self.t_out.append(t)
            self.states.append(self.x)
            self.commands.append(np.asarray(command_pa, float).copy())

    def pose_at(self, t: float) -> np.ndarray:
        k = bisect.bisect_right(self.t_out, t) - 1  # = np.searchsorted(side="right") on a list
        k = min(max(k, 0), len(self.t_out) - 2) if len(self.t_out) > 1 else 0
        if len(self.t_out) == 1:
            return self.head.dyn.split(self.states[0][:12])[0]
        ta, tb = self.t_out[k], self.t_out[k + 1]
        a = (t - ta) / (tb - ta)
        y = (1 - a) * self.states[k][:12] + a * self.states[k + 1][:12]
        return self.head.dyn.split(y)[0]

    def result(self, ts, cmds) -> SimulationResult:
        t_out = np.array(self.t_out)
        x = np.array(self.states)
        m = len(t_out)
        pose, twist = np.zeros((m, 6)), np.zeros((m, 6))
        for i in range(m):
            pose[i], twist[i] = self.head.dyn.split(x[i, :12])
        pres = np.tile(self.truth.operating_pressures_pa, (m, 1))
        pres[:, self.head.idx] = x[:, self.head.bladder_rows]
        fn, util = contact_loads(self.truth, pose, pres)
        evals = self.head.rhs_evaluations
        return SimulationResult(t_out, pose, twist, pres, np.array(self.commands), fn, util, evals)


def simulate_commands(
    truth: ContactPlant,
    t_s,
    commands_pa,
    params: PneumaticParameters,
    *,
    t_end_s: float | None = None,
    output_rate_hz: float = 100.0,
    progress=None,
) -> SimulationResult:
    """Open-loop replay of a schedule (rows held, (N,), (N, n) [s, Pa]) on the coupled head
    from rest at the operating point; outputs at every step."""
    t_s = np.asarray(t_s, float)
    z = np.asarray(commands_pa, float)
    dt = float(np.median(np.diff(t_s))) if t_s.size > 1 else 1.0 / output_rate_hz
    t_end = float(t_s[-1] + dt) if t_end_s is None else float(t_end_s)
    head = ExponentialHead(truth, params, dt, output_rate_hz, 0.0, None, float(t_s[0]), t_end)
    edges = np.append(t_s, t_end)
    for k in range(t_s.size):
        if edges[k + 1] > edges[k]:
            head.advance(float(edges[k]), float(edges[k + 1]), z[k])
        if progress is not None and (k % 50 == 0 or k == t_s.size - 1):
            progress(edges[k + 1] - t_s[0], t_end - t_s[0])
    return head.result(t_s, z)
