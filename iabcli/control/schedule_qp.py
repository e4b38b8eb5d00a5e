"""Pressure schedules: one convex QP per step, built once (OSQP) and warm-started.

At step ``k`` (time ``t_k``, period ``Δt``) the controller knows the modelled actual pressures
``P_k`` and the quasi-static head pose ``ū_k`` they hold (the plant's equilibrium, refreshed by one
Newton step per control step: the relinearisation). It chooses the valve command ``z`` held over
``[t_k, t_k+1)``. The first-order valve lag (time constant ``τ``) gives, exactly for a held command,

    P_k+1 = P_k + α (z − P_k),    α = 1 − exp(−Δt/τ),

and the plant's tangent manipulation map ``M_k = −(∂w/∂u)⁻¹ ∂w/∂P`` predicts the pose
``u_k+1 = ū_k + α M_k (z − P_k)``. The QP (docs/control.md lists every term):

    minimise   ‖W (u_k+1 − u*_k+1)‖²                               tracking, W = diag(1/σ_t ·I, 1/σ_r ·I)
             + w_s ‖(z − z_k−1)/(ṗ_max Δt)‖²                      smoothness
             + w_r ‖(P_k+1 − P_op)/ΔP‖²                            stay near the operating point
             + ρ₁ σ + ρ₂ σ²                                        contact slack (σ ≥ 0, head weights)
    subject to max(P_min, z_k−1 − ṗ_max Δt) ≤ z ≤ min(P_max, z_k−1 + ṗ_max Δt)
               F_n,i(k+1) ≥ F_min − σ W_h                           normal-force floor
               c_jᵀ f_t,i(k+1) ≤ μ(1 − m) cos(π/N_f) F_n,i(k+1) + σ W_h  (N_f-facet inner pyramid)
               |m_n,i(k+1)| ≤ γ_i (1 − m) F_n,i(k+1) + σ W_h          (soft finger)
               z_i ≤ max(p_skin, P_op,i)                             skin pressure of an IAB
               F_n,j(k+1) ≤ max(p_skin A_j, F_n,j(P_op)) + σ W_h       skin pressure of a support
               σ ≥ 0

with every contact quantity linearised about ``(ū_k, P_k)`` through ``M_k`` (the plant's analytic
derivatives, :meth:`~iabcli.control.plant.ContactPlant.linearise`). The variable is scaled,
``x = (z − P_op)/ΔP`` (``ΔP`` half the pressure range) and forces by the head weight ``W_h``, so
the QP is well conditioned for OSQP. Only numbers change from step to step (``P``, ``q``, ``A``,
``l``, ``u`` with a fixed sparsity), so the OSQP workspace is set up once and every solve starts
from the previous solution.

The skin-pressure limit ``p_skin`` (the layout's requirements, docs/requirements.md) bounds what
every contact presses on the skin (:mod:`iabcli.grasp.skin`): an IAB's skin pressure is its gauge
pressure, so its command is capped (the modelled pressure, a convex combination of commands below
the cap, stays below it too); a passive support's is ``F_n / A``, its normal force follows the pose
through the same linear model as the cone rows. A contact whose hold already presses harder than
the limit (the gentlest hold the physics allows is harsher; the analysis verdict reports it) may
not press harder than at the hold: the schedule never lowers a pressure below its floor to meet the
limit, which would drop the head. This is the trusted workspace's convention
(:func:`iabcli.grasp.trusted_workspace.reachable_box`), so the two agree on what is reachable.

Unreachable targets are never clipped silently: each step records the model's pose error
against its target (mm, deg) and which constraints were active.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..grasp.contact_model import ContactModel
from ..grasp.operating import GRAVITY_M_S2
from .plant import ContactPlant, ControlFault

#: OSQP tolerance on the scaled problem (x in half pressure ranges: 1e-5 ≈ 0.4 Pa); solution
#: polishing then solves the active set exactly.
OSQP_EPS = 1e-5
OSQP_SETTINGS = {
    "verbose": False,
    "eps_abs": OSQP_EPS,
    "eps_rel": OSQP_EPS,
    "polishing": True,
    "scaling": 10,
    "warm_starting": True,
    "max_iter": 20000,
    "adaptive_rho": True,
    "check_termination": 10,
}

#: Bits of :attr:`ScheduleResult.limits` (which constraints bound a step).
LIMIT_PRESSURE = 1
LIMIT_RATE = 2
LIMIT_FORCE_FLOOR = 4
LIMIT_FRICTION = 8
LIMIT_TORSION = 16
LIMIT_SKIN = 32
LIMIT_NAMES = {
    LIMIT_PRESSURE: "pressure limit",
    LIMIT_RATE: "pressure-rate limit",
    LIMIT_FORCE_FLOOR: "normal-force floor",
    LIMIT_FRICTION: "friction cone",
    LIMIT_TORSION: "torsional friction",
    LIMIT_SKIN: "skin-pressure limit",
}


def limit_names(mask: int) -> tuple[str, ...]:
    """Names of the constraint bits set in ``mask``."""
    return tuple(name for bit, name in LIMIT_NAMES.items() if int(mask) & bit)


@dataclass(frozen=True)
class ScheduleOptions:
    """Weights and tolerances of the schedule QP (docs/control.md, "The QP").

    Attributes
    ----------
    rate_hz : control rate (schedule rows per second) [Hz]
    position_scale_m, angle_scale_rad : σ_t, σ_r — tracking errors of equal cost (0.5 mm, 0.5°)
    smoothness_weight : w_s, cost of a full-rate command step per IAB (in σ units²)
    regularisation_weight : w_r, cost of a half-range deviation from the operating pressures
    cone_margin : m, fraction of μ and γ kept in reserve
    cone_facets : N_f, facets of the inner friction pyramid
    slack_weight, slack_linear_weight : ρ₂, ρ₁ — cost ρ₁ σ + ρ₂ σ² of a contact-constraint
        violation σ (in head weights)
    report_position_m, report_angle_rad : a step whose model pose misses its target by more is
        reported as unreachable (with the constraints that bound it)
    newton_tolerance_m : re-linearise within a step when Newton moves the pose more than this
    relinearise_pa, relinearise_m : reuse the last evaluated linearisation (updated to first
        order in the pose and pressure changes) while the model's pressures moved less than
        ``relinearise_pa`` and its pose less than ``relinearise_m`` since (0: evaluate the plant
        every step, the schedule's default; the closed loop, corrected by measurements, reuses)
    skin_pressure_max_pa : sustained skin-pressure limit p_skin every row keeps [Pa] (module
        docs); None: no limit (the workflows pass the layout's requirements)
    """

    rate_hz: float = 100.0
    position_scale_m: float = 0.5e-3
    angle_scale_rad: float = np.radians(0.5)
    smoothness_weight: float = 1e-4
    regularisation_weight: float = 1e-5
    cone_margin: float = 0.1
    cone_facets: int = 8
    slack_weight: float = 1e4
    slack_linear_weight: float = 1e3
    report_position_m: float = 0.1e-3
    report_angle_rad: float = np.radians(0.1)
    newton_tolerance_m: float = 20e-6
    relinearise_pa: float = 0.0
    relinearise_m: float = 0.0
    skin_pressure_max_pa: float | None = None


@dataclass(frozen=True)
class StepData:
    """One step's QP in scaled form (what OSQP and the cvxpy baseline both solve).

    ``minimise ½ xᵀ H x + qᵀ x  s.t.  l ≤ A x ≤ u`` with ``x = (x_p (n); σ)``.

    Attributes
    ----------
    hessian : (n+1, n+1) dense H
    linear : (n+1,) q
    constraints : (m, n+1) dense A (rows: n boxes, σ ≥ 0, contact rows)
    lower, upper : (m,) bounds (−inf / +inf allowed)
    """

    hessian: np.ndarray
    linear: np.ndarray
    constraints: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class StepResult:
    """The outcome of one controller step.

    Attributes
    ----------
    command_pa : (n,) valve command z held until the next step [Pa]
    predicted_pose : (6,) linear prediction of the pose at the next step
    model_pose : (6,) quasi-static pose of the model at the start of the step (after Newton)
    next_pressures_pa : (n,) modelled actual pressures at the next step
    slack_n : contact-constraint violation σ W_h the QP needed [N] (0 when feasible)
    limits : bit mask of the active constraints (``LIMIT_*``)
    solve_time_s : OSQP solve time (its own timer) [s]
    step_time_s : whole step: relinearisation, update and solve [s]
    status : OSQP status text
    """

    command_pa: np.ndarray
    predicted_pose: np.ndarray
    model_pose: np.ndarray
    next_pressures_pa: np.ndarray
    slack_n: float
    limits: int
    solve_time_s: float
    step_time_s: float
    status: str


class ScheduleController:
    """The per-step schedule QP with its OSQP workspace (set up once, warm-started).

    Parameters
    ----------
    plant : ContactPlant
    options : ScheduleOptions
    initial_pressures_pa : (n,), optional
        Actual (and last commanded) pressures at the start; the operating point by default.
    """

    #: Solve in whitened coordinates (see __init__); False: pass the Hessian to OSQP as it is.
    whiten = True
    #: Set OSQP up with the first step's data (True) or with unit placeholders at construction.
    lazy_setup = False

    def __init__(
        self,
        plant: ContactPlant,
        options: ScheduleOptions = ScheduleOptions(),
        initial_pressures_pa=None,
    ):
        import osqp

        self.plant = plant
        self.opt = options
        n = plant.n
        self.n = n
        self.dt = 1.0 / float(options.rate_hz)
        tau = plant.time_constant_s
        self.alpha = 1.0 - np.exp(-self.dt / tau) if tau > 0 else 1.0
        self.p_op = plant.operating_pressures_pa.copy()
        self.p_scale = max(0.5 * (plant.p_max_pa - plant.p_min_pa), 1.0)
        rate = plant.max_rate_pa_s
        self.rate_step = rate * self.dt if np.isfinite(rate) and rate > 0 else np.inf
        self.smooth_scale = self.rate_step if np.isfinite(self.rate_step) else self.p_scale
        self.weight_n = max(plant.head_mass_kg * GRAVITY_M_S2, 1e-9)
        self.w = np.concatenate(
            [np.full(3, 1.0 / options.position_scale_m), np.full(3, 1.0 / options.angle_scale_rad)]
        )
        friction = plant.model != ContactModel.FRICTIONLESS
        torsion = plant.model == ContactModel.SOFT_FINGER
        nf = int(options.cone_facets) if friction else 0
        ang = (np.arange(nf) + 0.5) * 2 * np.pi / max(nf, 1)
        self.facets = np.column_stack([np.cos(ang), np.sin(ang)])
        self.mu_eff = plant.friction * (1 - options.cone_margin) * (np.cos(np.pi / nf) if nf else 1)
        self.gamma_eff = plant.gamma_m * (1 - options.cone_margin)
        # contact rows per IAB: floor, facets, ±torsion
        self.rows_per = 1 + nf + (2 if torsion else 0)
        self.nf, self.torsion = nf, torsion
        self.skin_cap_pa, self.skin_supports, self.skin_force_cap_n = _skin_caps(
            plant, options.skin_pressure_max_pa
        )
        m = n + 1 + n * self.rows_per + self.skin_supports.size
        self.m = m
        # per IAB: rows (floor, facets, ±torsion) acting on (f_x, f_y, F_n, m_n)
        cmap = np.zeros((n, self.rows_per, 4))
        cmap[:, 0, 2] = -1.0
        for j, c in enumerate(self.facets):
            cmap[:, 1 + j, :3] = (c[0], c[1], -self.mu_eff)
        if torsion:
            for k, sign in enumerate((1.0, -1.0)):
                cmap[:, 1 + nf + k, 2] = -self.gamma_eff
                cmap[:, 1 + nf + k, 3] = sign
        self.row_map = cmap
        self.row_offset = np.zeros(self.rows_per)
        self.row_offset[0] = -plant.min_normal_force_n
        # fixed sparsity: box rows (identity on x_p), σ row, contact rows dense in x_p and σ
        # OSQP solves in whitened coordinates y = Lᵀ x (H = L Lᵀ): its Hessian is then I and
        # ADMM's convergence no longer suffers from the tracking term's conditioning; the box
        # rows become dense (L⁻ᵀ is triangular), so the fixed pattern is dense in x.
        pattern = np.zeros((m, n + 1), dtype=bool)
        pattern[:n, :n] = True
        pattern[n, n] = True
        pattern[n + 1 :, :] = True
        self._a_rows, self._a_cols = _csc_order(pattern)
        if self.whiten:
            hpat = np.eye(n + 1, dtype=bool)
        else:
            hpat = np.triu(np.ones((n + 1, n + 1), dtype=bool))
            hpat[:n, n] = False
        self._h_rows, self._h_cols = _csc_order(hpat)
        # The QP is scaled by construction (x in half pressure ranges, forces in head weights,
        # whitened Hessian), so OSQP's own equilibration, computed once from the set-up data and
        # kept through updates, is computed from unit placeholders of the fixed pattern (nearly
        # neutral); measured faster than equilibrating on the first step's data (lazy_setup).
        self.solver = osqp.OSQP()
        self._setup_done = False
        if not self.lazy_setup:  # placeholders of the fixed structure, values set every step
            self._setup(
                np.eye(n + 1),
                np.zeros(n + 1),
                np.ones((m, n + 1)),
                np.concatenate([-np.ones(n), [0.0], np.full(m - n - 1, -np.inf)]),
                np.concatenate([np.ones(n), [np.inf], np.zeros(m - n - 1)]),
            )
        # the step's constant parts (read each step, never written)
        self._lo_p = np.full(n, plant.p_min_pa)
        self._hi_p = np.full(n, plant.p_max_pa)
        self._passive = ~plant.actuated_mask
        self._any_passive = bool(self._passive.any())
        # flat positions of the entries [i, c, i] of a C-ordered (n, 4, n): an IAB's own pressure
        self._own = (np.arange(n)[:, None] * (4 * n + 1) + np.arange(4)[None, :] * n).ravel()
        self._a_flat = self._a_rows * (n + 1) + self._a_cols  # into a C-ordered (m, n + 1)
        self._lower0 = np.concatenate([np.zeros(n + 1), np.full(m - n - 1, -np.inf)])
        self._reg_eye: tuple[float, np.ndarray] | None = None
        self._amat0 = np.zeros((m, n + 1))
        self._amat0[np.arange(n), np.arange(n)] = 1.0
        self._amat0[n, n] = 1.0
        self._amat0[n + 1 :, n] = -1.0
        p0 = self.p_op if initial_pressures_pa is None else np.asarray(initial_pressures_pa, float)
        self.reset(p0)

    # -- state ---------------------------------------------------------------------------------
    def reset(self, pressures_pa, pose=None) -> None:
        """Restart from actual = last commanded pressures ``pressures_pa``."""
        self.pressures = np.array(pressures_pa, dtype=float)
        self.command = self.pressures.copy()
        self._x_prev: np.ndarray | None = None
        self._y_prev: np.ndarray | None = None
        self._last_lin = None
        u0 = np.zeros(6) if pose is None else np.asarray(pose, float)
        self.pose = self.plant.static_pose(self.pressures, u0)

    def _setup(self, hy, qy, ay, lower, upper) -> None:
        n1 = self.n + 1
        self.solver.setup(
            _csc(hy, self._h_rows, self._h_cols, (n1, n1)),
            qy,
            _csc(ay, self._a_rows, self._a_cols, ay.shape),
            lower,
            upper,
            **OSQP_SETTINGS,
        )
        self._setup_done = True

    # -- one step ------------------------------------------------------------------------------
    def _linearisation(self):
        """The plant's linearisation at the model's (pose, pressures): evaluated, or the last
        evaluated one carried to first order while both moved less than the options allow."""
        opt, last = self.opt, getattr(self, "_last_lin", None)
        if last is not None and opt.relinearise_pa > 0:
            lin0, u0, p0 = last
            du, dp = self.pose - u0, self.pressures - p0
            move = np.max(np.abs(du[:3])) + self.plant.length_m * np.max(np.abs(du[3:]))
            if np.max(np.abs(dp)) < opt.relinearise_pa and move < opt.relinearise_m:
                return _carried(lin0, du, dp)
        lin = self.plant.linearise(self.pose, self.pressures)
        self._last_lin = (lin, self.pose.copy(), self.pressures.copy())
        return lin

    def relinearise(self):
        """Newton-correct the model pose at the current pressures and linearise there."""
        plant = self.plant
        lin = self._linearisation()
        for _ in range(4):
            step = -np.linalg.solve(lin.dw_du, lin.wrench)
            mag = np.abs(step)
            move_m, turn_rad = mag[:3].max(), mag[3:].max()
            big = max(move_m / 5e-3, turn_rad / 0.05, 1.0)
            self.pose = self.pose + step / big
            size = move_m + plant.length_m * turn_rad
            if size <= self.opt.newton_tolerance_m and big == 1.0:
                # the Jacobians at the old pose serve; the contact state moves to first order
                return lin, step
            lin = self._linearisation()
        return lin, np.zeros(6)

    def step_data(self, target_pose, lin=None, correction=None) -> tuple[StepData, dict]:
        """The scaled QP of the current step towards ``target_pose`` (6,) at the next step."""
        if lin is None:
            lin, correction = self.relinearise()
        n, a = self.n, self.alpha
        s = self.p_scale
        man = lin.manipulation()  # (6, n)
        dp0 = self.p_op - self.pressures  # z = s x + P_op
        at = a * (self.w[:, None] * man) * s
        bt = self.w * (np.asarray(target_pose, float) - self.pose - a * man @ dp0)
        ws = self.opt.smoothness_weight * (s / self.smooth_scale) ** 2
        wr = self.opt.regularisation_weight
        xprev = (self.command - self.p_op) / s
        creg = (1 - a) * (self.pressures - self.p_op) / s
        h = np.zeros((n + 1, n + 1))
        h[:n, :n] = 2 * (at.T @ at) + self._regularisation(2 * (ws + wr * a * a))
        h[n, n] = 2 * self.opt.slack_weight
        q = np.zeros(n + 1)
        q[:n] = 2 * (-at.T @ bt - ws * xprev + wr * a * creg)
        q[n] = self.opt.slack_linear_weight
        # box: pressure, skin-pressure and rate limits on z
        lo_p, hi_p = self._lo_p, self._hi_p
        lo_r = self.command - self.rate_step
        hi_r = self.command + self.rate_step
        lo = np.maximum(lo_p, lo_r)
        hi = np.minimum(np.minimum(hi_p, self.skin_cap_pa), hi_r)
        lo = np.minimum(lo, hi)  # a command outside the limits: step back towards them
        # a passive support has no pressure input: its "command" stays where it is
        passive = self._passive
        if self._any_passive:
            lo[passive] = hi[passive] = self.command[passive]
        # contact components at the next step: φ = φ0 + E x
        dcu = lin.dcontact_du  # (n, 4, 6)
        con = lin.contact
        phi_bar = np.empty((n, 4))  # the columns (f_x, f_y, F_n, m_n), as column_stack has them
        phi_bar[:, :2] = con.tangential_n
        phi_bar[:, 2] = con.normal_n
        phi_bar[:, 3] = con.torsion_nm
        if correction is not None:
            phi_bar = phi_bar + dcu @ correction
        dphi_dz = a * (dcu @ man)  # (n, 4, n)
        own = dphi_dz.reshape(-1)  # a view: dphi_dz[i, :, i] += a dcontact_dp[i], entry by entry
        own[self._own] += (a * lin.dcontact_dp).ravel()
        e = dphi_dz * s
        phi0 = phi_bar + dphi_dz @ dp0
        # all contact rows at once: C_i (f_x, f_y, F_n, m_n) ≤ offset + σ W, rows IAB by IAB
        wn = self.weight_n
        block = (self.row_map @ e).reshape(n * self.rows_per, n) / wn
        bound = (self.row_offset[None, :] - (self.row_map @ phi0[:, :, None])[:, :, 0]).reshape(
            n * self.rows_per
        ) / wn
        # supports' skin pressure: F_n,j ≤ cap_j + σ W (F_n through the same linear model)
        sup = self.skin_supports
        if sup.size:
            block = np.vstack([block, e[sup, 2, :] / wn])
            bound = np.concatenate([bound, (self.skin_force_cap_n - phi0[sup, 2]) / wn])
        amat = self._amat0.copy()  # boxes (identity), σ ≥ 0, the σ column of the contact rows
        amat[n + 1 :, :n] = block
        lower = self._lower0.copy()  # (boxes, 0 for σ, −inf for the contact rows)
        lower[:n] = (lo - self.p_op) / s
        upper = np.empty(self.m)
        upper[:n] = (hi - self.p_op) / s
        upper[n] = np.inf
        upper[n + 1 :] = bound
        info = {"lin": lin, "lo": lo, "hi": hi, "lo_p": lo_p, "hi_p": hi_p, "man": man, "dp0": dp0}
        info |= {"hi_r": hi_r}
        return StepData(h, q, amat, lower, upper), info

    def _regularisation(self, coef: float) -> np.ndarray:
        """``coef · I`` (n, n), kept while the coefficient stays the same (read, never written)."""
        if self._reg_eye is None or self._reg_eye[0] != coef:
            self._reg_eye = (coef, coef * np.eye(self.n))
        return self._reg_eye[1]

    def step(self, target_pose) -> StepResult:
        """Solve the step towards ``target_pose`` (6,) and advance the model by one period."""
        t0 = time.perf_counter()
        data, info = self.step_data(target_pose)
        self.last_data = data
        n1 = self.n + 1
        if self.whiten:
            chol = np.linalg.cholesky(data.hessian)
            inv_t = np.linalg.inv(chol).T  # L⁻ᵀ
            hy = None  # I: only the set-up passes it
        else:
            chol = inv_t = np.eye(n1)
            hy = data.hessian
        ay = data.constraints @ inv_t
        if not self._setup_done:
            self._setup(
                np.eye(n1) if hy is None else hy, inv_t.T @ data.linear, ay, data.lower, data.upper
            )
        elif self.whiten:
            self.solver.update(
                q=inv_t.T @ data.linear,
                l=data.lower,
                u=data.upper,
                Ax=ay.take(self._a_flat),  # = ay[rows, cols] (ay is C-ordered)
            )
        else:
            self.solver.update(
                q=data.linear,
                l=data.lower,
                u=data.upper,
                Px=data.hessian[self._h_rows, self._h_cols],
                Ax=ay[self._a_rows, self._a_cols],
            )
        if self._x_prev is not None:
            # the whitening changes every step: carry the previous solution into the new
            # coordinates (the duals belong to the same constraint rows and carry over as they are)
            self.solver.warm_start(x=chol.T @ self._x_prev, y=self._y_prev)
        res = self.solver.solve(raise_error=False)
        status = str(res.info.status)
        y = np.asarray(res.x, dtype=float)
        if y.size != self.n + 1 or not np.isfinite(y).all():
            raise ControlFault(f"schedule QP failed ({status})")
        x = inv_t @ y
        self._x_prev, self._y_prev = x, np.asarray(res.y, dtype=float)
        result = self._finish(
            x, data, info, float(res.info.solve_time), status, np.asarray(res.y, dtype=float)
        )
        z, predicted, model_pose, pressures, slack, mask, solve_time, _ = result
        return StepResult(
            z,
            predicted,
            model_pose,
            pressures,
            slack,
            mask,
            solve_time,
            time.perf_counter() - t0,
            status,
        )

    def _finish(self, x, data, info, solve_time, status, duals):
        n, s, a = self.n, self.p_scale, self.alpha
        z = np.clip(self.p_op + s * x[:n], info["lo"], info["hi"])
        slack = max(float(x[n]), 0.0) * self.weight_n
        model_pose = self.pose.copy()
        predicted = self.pose + a * info["man"] @ (z - self.pressures)
        tol = 1e-6 * s
        mask = 0
        at_lo, at_hi = z <= info["lo"] + tol, z >= info["hi"] - tol
        hi = info["hi"]
        if (
            (at_lo & (info["lo"] <= info["lo_p"] + tol)) | (at_hi & (info["hi_p"] <= hi + tol))
        ).any():
            mask |= LIMIT_PRESSURE
        rate_hi = at_hi & (hi < info["hi_p"] - tol) & (info["hi_r"] <= hi + tol)
        if ((at_lo & (info["lo"] > info["lo_p"] + tol)) | rate_hi).any():
            mask |= LIMIT_RATE
        if (at_hi & (self.skin_cap_pa <= hi + tol)).any():
            mask |= LIMIT_SKIN
        # contact rows: active when the dual is non-negligible or the row is at its bound
        arow = data.constraints[n + 1 :] @ x
        act = (arow >= data.upper[n + 1 :] - 1e-6) | (np.abs(duals[n + 1 :]) > 1e-6)
        if act[n * self.rows_per :].any():
            mask |= LIMIT_SKIN
        act = act[: n * self.rows_per].reshape(n, self.rows_per)
        if act[:, 0].any():
            mask |= LIMIT_FORCE_FLOOR
        if self.nf and act[:, 1 : 1 + self.nf].any():
            mask |= LIMIT_FRICTION
        if self.torsion and act[:, 1 + self.nf :].any():
            mask |= LIMIT_TORSION
        self.command = z
        self.pressures = self.pressures + a * (z - self.pressures)
        return (z, predicted, model_pose, self.pressures.copy(), slack, mask, solve_time, 0.0)


def _skin_caps(plant: ContactPlant, limit_pa: float | None):
    """The skin-pressure limit as bounds (module docs): per IAB the command cap (n,) [Pa] (inf
    for supports and without a limit), the supports it bounds (indices) and their normal-force
    caps [N]. A contact pressing harder than the limit at the hold is capped at its hold."""
    n, act = plant.n, plant.actuated_mask
    none = np.zeros(0, dtype=int)
    if limit_pa is None:
        return np.full(n, np.inf), none, np.zeros(0)
    p_op = plant.operating_pressures_pa
    cap = np.where(act, np.maximum(float(limit_pa), p_op), np.inf)
    area = np.asarray(plant.mechanism.support_area_m2, dtype=float)
    sup = np.flatnonzero(~act) if area.size else none
    if not sup.size:
        return cap, none, np.zeros(0)
    f_op = plant.contact_state(np.zeros(6), p_op).normal_n[sup]
    return cap, sup, np.maximum(float(limit_pa) * area[sup], f_op)


def _carried(lin, du, dp):
    """A linearisation moved to first order by a pose change ``du`` (6,) and pressure change
    ``dp`` (n,): wrench and contact state updated, derivatives kept."""
    from .plant import ContactState, PlantLinearisation

    con = lin.contact
    dphi = lin.dcontact_du @ du + lin.dcontact_dp * dp[:, None]  # (n, 4)
    state = ContactState(
        con.standoff_m,
        con.normal_n + dphi[:, 2],
        con.tangential_n + dphi[:, 0:2],
        con.torsion_nm + dphi[:, 3],
    )
    wrench = lin.wrench + lin.dw_du @ du + lin.dw_dp @ dp
    return PlantLinearisation(wrench, lin.dw_du, lin.dw_dp, state, lin.dcontact_du, lin.dcontact_dp)


def _csc_order(pattern: np.ndarray):
    """(rows, cols) of the true entries of ``pattern`` in CSC storage order."""
    cols, rows = np.nonzero(pattern.T)
    return rows, cols


def _csc(dense: np.ndarray, rows, cols, shape) -> sp.csc_matrix:
    """CSC matrix holding exactly the entries ``(rows, cols)`` of ``dense`` (zeros kept)."""
    indptr = np.zeros(shape[1] + 1, dtype=np.int64)
    np.add.at(indptr, cols + 1, 1)
    indptr = np.cumsum(indptr)
    return sp.csc_matrix(
        (dense[rows, cols].astype(float), rows.astype(np.int64), indptr), shape=shape
    )


def solve_step_cvxpy(data: StepData, solver: str = "CLARABEL") -> np.ndarray:
    """Build and solve one step's QP with cvxpy from scratch (baseline and second method)."""
    import cvxpy as cp

    n1 = data.linear.size
    x = cp.Variable(n1)
    h = 0.5 * (data.hessian + data.hessian.T)
    a = data.constraints
    cons = []
    lo_f, hi_f = np.isfinite(data.lower), np.isfinite(data.upper)
    if lo_f.any():
        cons.append(a[lo_f] @ x >= data.lower[lo_f])
    if hi_f.any():
        cons.append(a[hi_f] @ x <= data.upper[hi_f])
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(h)) + data.linear @ x), cons)
    prob.solve(solver=solver)
    if x.value is None:
        raise ControlFault(f"cvxpy baseline failed ({prob.status})")
    return np.asarray(x.value, dtype=float)


@dataclass(frozen=True)
class UnreachableSpan:
    """A run of consecutive steps whose targets the model could not reach.

    Attributes
    ----------
    t_start_s, t_end_s : first and last step time [s]
    max_error_mm, max_error_deg : worst translation / rotation miss in the span
    limited_by : names of the constraints active in the span (empty: the smoothness trade-off)
    """

    t_start_s: float
    t_end_s: float
    max_error_mm: float
    max_error_deg: float
    limited_by: tuple[str, ...]


@dataclass(frozen=True)
class ScheduleResult:
    """A pressure schedule and what the model predicts for it.

    Attributes
    ----------
    t_s : (N,) row times [s]
    commands_pa : (N, n) valve commands (the schedule) [Pa]
    model_pressures_pa : (N, n) modelled actual pressures at ``t_s`` [Pa]
    model_pose : (N, 6) quasi-static head pose of the model at ``t_s``
    target_pose : (N, 6) trajectory interpolated at ``t_s``
    error_mm, error_deg : (N,) model pose miss (translation norm, rotation angle)
    limits : (N,) bit masks of the constraints active in each step's QP
    slack_n : (N,) contact-constraint violation the QP needed [N]
    solve_time_s, step_time_s : (N,) OSQP solve and whole-step times [s]
    unreachable : tuple of UnreachableSpan
    statuses : dict status -> count
    options : ScheduleOptions
    """

    t_s: np.ndarray
    commands_pa: np.ndarray
    model_pressures_pa: np.ndarray
    model_pose: np.ndarray
    target_pose: np.ndarray
    error_mm: np.ndarray
    error_deg: np.ndarray
    limits: np.ndarray
    slack_n: np.ndarray
    solve_time_s: np.ndarray
    step_time_s: np.ndarray
    unreachable: tuple
    statuses: dict
    options: ScheduleOptions


def pose_error(pose, target):
    """Translation [mm] and rotation [deg] misses of poses (..., 6) against targets (..., 6).

    The rotation miss is the angle of ``R(target)ᵀ R(pose)`` (geodesic on SO(3)).
    """
    from scipy.spatial.transform import Rotation

    pose = np.atleast_2d(np.asarray(pose, float))
    target = np.atleast_2d(np.asarray(target, float))
    t_mm = 1e3 * np.linalg.norm(pose[:, :3] - target[:, :3], axis=1)
    rel = Rotation.from_rotvec(target[:, 3:]).inv() * Rotation.from_rotvec(pose[:, 3:])
    r_deg = np.degrees(np.linalg.norm(rel.as_rotvec(), axis=1))
    return t_mm, r_deg


def interpolate_pose(t_traj, pose_traj, t):
    """Piecewise-linear interpolation of trajectory poses (N, 6) at times ``t``; held at the ends."""
    t = np.asarray(t, dtype=float)
    return np.column_stack([np.interp(t, t_traj, pose_traj[:, j]) for j in range(6)])


def schedule_times(t_traj, rate_hz: float) -> np.ndarray:
    """Row times from the trajectory's start to its end at ``rate_hz`` (the end included)."""
    t0, t1 = float(t_traj[0]), float(t_traj[-1])
    dt = 1.0 / rate_hz
    k = int(np.floor((t1 - t0) / dt + 1e-9))
    return t0 + dt * np.arange(k + 1)


def plan_schedule(
    plant: ContactPlant,
    t_traj,
    pose_traj,
    options: ScheduleOptions = ScheduleOptions(),
    progress: Callable[[int, int], None] | None = None,
) -> ScheduleResult:
    """The pressure schedule that makes the model head follow a trajectory.

    Parameters
    ----------
    plant : ContactPlant
    t_traj : (N,) trajectory times [s] (strictly increasing)
    pose_traj : (N, 6) desired pose corrections (m, rad)
    options : ScheduleOptions
    progress : callable(done, total), optional

    Returns
    -------
    ScheduleResult
        Row ``k`` holds the command applied from ``t_k`` to ``t_k+1``; it is chosen so the model
        pose at ``t_k+1`` meets the target there. The model starts at the operating point.
    """
    t_traj = np.asarray(t_traj, float)
    pose_traj = np.asarray(pose_traj, float)
    ctrl = ScheduleController(plant, options)
    ts = schedule_times(t_traj, options.rate_hz)
    targets = interpolate_pose(t_traj, pose_traj, ts)
    next_targets = interpolate_pose(t_traj, pose_traj, ts + ctrl.dt)
    n, nt = plant.n, ts.size
    cmd = np.zeros((nt, n))
    pres = np.zeros((nt, n))
    mpose = np.zeros((nt, 6))
    limits = np.zeros(nt, dtype=int)
    slack = np.zeros(nt)
    solve_t = np.zeros(nt)
    step_t = np.zeros(nt)
    statuses: dict[str, int] = {}
    for k in range(nt):
        pres[k] = ctrl.pressures
        r = ctrl.step(next_targets[k])
        cmd[k], mpose[k] = r.command_pa, r.model_pose
        limits[k], slack[k] = r.limits, r.slack_n
        solve_t[k], step_t[k] = r.solve_time_s, r.step_time_s
        statuses[r.status] = statuses.get(r.status, 0) + 1
        if progress is not None and (k % 50 == 0 or k == nt - 1):
            progress(k + 1, nt)
    err_mm, err_deg = pose_error(mpose, targets)
    # a step's miss is caused by the QP of the step before it
    cause = np.concatenate([[0], limits[:-1]])
    spans = unreachable_spans(
        ts,
        err_mm,
        err_deg,
        cause,
        1e3 * options.report_position_m,
        np.degrees(options.report_angle_rad),
    )
    return ScheduleResult(
        ts,
        cmd,
        pres,
        mpose,
        targets,
        err_mm,
        err_deg,
        limits,
        slack,
        solve_t,
        step_t,
        spans,
        statuses,
        options,
    )


def unreachable_spans(t, err_mm, err_deg, limits, tol_mm, tol_deg) -> tuple:
    """Group the steps that miss their target by more than the tolerances into spans."""
    bad = (err_mm > tol_mm) | (err_deg > tol_deg)
    spans = []
    k = 0
    nt = len(t)
    while k < nt:
        if not bad[k]:
            k += 1
            continue
        j = k
        while j + 1 < nt and bad[j + 1]:
            j += 1
        mask = int(np.bitwise_or.reduce(limits[k : j + 1])) if j >= k else 0
        spans.append(
            UnreachableSpan(
                float(t[k]),
                float(t[j]),
                float(err_mm[k : j + 1].max()),
                float(err_deg[k : j + 1].max()),
                limit_names(mask),
            )
        )
        k = j + 1
    return tuple(spans)
