"""A model-predictive controller over the pneumatic chain's delay (closed loop, ``controller=mpc``).

Per control step (period ``Δt``) it chooses the next ``H`` valve commands ``z_0 … z_{H−1}``; it
applies ``z_0`` and starts again from the new state (receding horizon). The model:

* the chain of every channel (regulator lag, lumped line, bladder; docs/pneumatics.md) is linear
  and known, so the bladder pressures ``H`` steps ahead are ``P_j = P_free,j + Σ_{i<j} h_{j−1−i}
  ⊙ z_i`` with the chain's step-response increments ``h`` (per channel) and ``P_free`` the chain's
  own evolution from its current (modelled) state; the controller runs that model on the
  commands it sent (an open-loop observer of the chain; the tracker corrects the pose);
* the head is quasi-static about the model's equilibrium ``ū`` at the modelled pressures
  ``P̄``: ``u_j = ū + M (P_j − P̄)``, ``M = −(∂w/∂u)⁻¹ ∂w/∂P`` relinearised every step (the
  schedule controller's Newton update).

The QP, in ``x = (z − P_op)/ΔP`` stacked over the horizon (``H n`` variables):

    minimise   Σ_j ‖W (u_j − u*_j)‖² + w_s Σ_j ‖(z_j − z_{j−1})/(ṗ_max Δt)‖² + w_r Σ_j ‖x_j‖²
    subject to P_min ≤ z_j ≤ P_max,   |z_j − z_{j−1}| ≤ ṗ_max Δt     (z_{−1}: the last command)

with fixed sparsity (the Hessian dense, the constraint matrix the identity and the first
differences), set up once in OSQP and warm-started from the previous solution shifted by one
step. Contact constraints (force floor, friction cones) are not in this QP: they are the per-step
schedule QP's (:mod:`iabcli.control.schedule_qp`), which stays the default controller.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .plant import ContactPlant, ControlFault
from .pneumatics import PneumaticParameters
from .schedule_qp import (
    LIMIT_PRESSURE,
    LIMIT_RATE,
    LIMIT_SKIN,
    OSQP_SETTINGS,
    ScheduleController,
    ScheduleOptions,
    StepResult,
)

__all__ = ["DelayMpc", "MpcOptions"]


@dataclass(frozen=True)
class MpcOptions:
    """Horizon and weights of :class:`DelayMpc` (the tracking scales are the schedule QP's).

    Attributes
    ----------
    horizon : steps H (default 10: 0.2 s at 50 Hz, beyond the 5 m line's delay and first mode)
    smoothness_weight, regularisation_weight : w_s, w_r as in :class:`ScheduleOptions`
    """

    horizon: int = 10
    smoothness_weight: float = 1e-4
    regularisation_weight: float = 1e-5


class DelayMpc:
    """The receding-horizon controller (module docs); same ``step`` interface as
    :class:`~iabcli.control.schedule_qp.ScheduleController`, but ``step`` takes the targets of
    the next ``H`` steps, (H, 6).

    Parameters
    ----------
    plant : ContactPlant (the controller's model)
    params : PneumaticParameters of the model's chain
    options : ScheduleOptions (rate, tracking scales, relinearisation)
    mpc : MpcOptions
    """

    def __init__(
        self,
        plant: ContactPlant,
        params: PneumaticParameters,
        options: ScheduleOptions = ScheduleOptions(),
        mpc: MpcOptions = MpcOptions(),
    ):
        import osqp

        from .coupled import LinearChain

        self.plant, self.opt, self.mpc = plant, options, mpc
        self.dt = 1.0 / float(options.rate_hz)
        self.quasi = ScheduleController(plant, options)  # Newton updates of ū, M
        chain = LinearChain.of(plant, params, self.dt)
        self.idx = chain.idx
        n, m, hz = plant.n, chain.idx.size, int(mpc.horizon)
        self.n, self.m, self.h = n, m, hz
        # the linear chain (regulator without its flow limit) discretised exactly at Δt with
        # the command held (zero-order hold): s' = Φ s + Γ z
        self.phi, self.gam = chain.phi, chain.gam
        self.out_rows = chain.out_rows  # bladder pressures within the chain state
        # impulse responses of a unit command step held one period, per channel: h_d (hz, m)
        self.resp = np.zeros((hz, m))
        s = self.gam.copy()
        for d in range(hz):
            self.resp[d] = np.diag(s[self.out_rows])
            s = self.phi @ s
        p_op = plant.operating_pressures_pa
        self.p_op = p_op.copy()
        self.scale = max(0.5 * (plant.p_max_pa - plant.p_min_pa), 1.0)
        rate = plant.max_rate_pa_s
        self.rate_step = rate * self.dt if np.isfinite(rate) and rate > 0 else np.inf
        self.w = np.concatenate(
            [np.full(3, 1.0 / options.position_scale_m), np.full(3, 1.0 / options.angle_scale_rad)]
        )
        self.state = chain.initial.copy()
        self.command = p_op.copy()
        nv = hz * m
        # constraints: boxes (identity) and first differences (z_j − z_{j−1})
        diff = sp.eye(nv, format="csc") - sp.eye(nv, k=-m, format="csc")
        self.amat = sp.vstack([sp.eye(nv, format="csc"), diff], format="csc")
        pattern = np.triu(np.ones((nv, nv), dtype=bool))
        cols, rows = np.nonzero(pattern.T)
        self._p_rows, self._p_cols = rows, cols
        self.solver = osqp.OSQP()
        self._setup = False
        self._x_prev: np.ndarray | None = None
        self.osqp_mod = osqp

    def _predict_free(self) -> np.ndarray:
        """Bladder pressures (H, m) of the chain if the last command were held."""
        s = self.state.copy()
        out = np.zeros((self.h, self.m))
        zc = self.command[self.idx]
        for j in range(self.h):
            s = self.phi @ s + self.gam @ zc
            out[j] = s[self.out_rows]
        return out

    def step(self, targets) -> StepResult:
        """One step towards the targets (H, 6) of the next H steps [m, rad]."""
        t0 = time.perf_counter()
        targets = np.asarray(targets, float).reshape(-1, 6)
        hz, m, idx = self.h, self.m, self.idx
        if targets.shape[0] < hz:
            targets = np.vstack([targets, np.repeat(targets[-1:], hz - targets.shape[0], 0)])
        # the model head at the modelled bladder pressures: Newton update and M
        p_now = self.p_op.copy()
        p_now[idx] = self.state[self.out_rows]
        self.quasi.pressures = p_now
        lin, _ = self.quasi.relinearise()
        ubar = self.quasi.pose.copy()
        man = lin.manipulation()[:, idx]  # (6, m)
        # P_(j+1) = free_j + Σ_{i≤j} r_{j−i} ⊙ (z_i − z_last): free_j with the last command
        # held, r the chain's pulse responses
        free = self._predict_free()  # (H, m)
        cum = np.cumsum(self.resp, axis=0)
        s = self.scale
        zlast = self.command[idx]
        nv = hz * m
        wm = self.w[:, None] * man
        big = np.zeros((hz * 6, nv))
        const = np.zeros(hz * 6)
        for j in range(hz):
            for i in range(j + 1):  # z_i − z_last = s x_i + (P_op − z_last)
                big[6 * j : 6 * j + 6, m * i : m * i + m] = wm * (self.resp[j - i] * s)[None, :]
            dp = free[j] - p_now[idx] + cum[j] * (self.p_op[idx] - zlast)
            const[6 * j : 6 * j + 6] = self.w * (ubar + man @ dp - targets[j])
        ws = (
            self.mpc.smoothness_weight
            * (s / (self.rate_step if np.isfinite(self.rate_step) else s)) ** 2
        )
        diff = (sp.eye(nv) - sp.eye(nv, k=-m)).toarray()
        hess = (
            2 * big.T @ big
            + 2 * ws * diff.T @ diff
            + 2 * self.mpc.regularisation_weight * np.eye(nv)
        )
        xlast = (zlast - self.p_op[idx]) / s
        first = np.zeros(nv)
        first[:m] = xlast
        q = 2 * big.T @ const - 2 * ws * diff.T @ first
        lo_box = np.tile((self.plant.p_min_pa - self.p_op[idx]) / s, hz)
        # the skin-pressure cap of each IAB (the schedule QP's: docs/control.md)
        hi_abs = np.minimum(self.plant.p_max_pa, self.quasi.skin_cap_pa[idx])
        hi_box = np.tile((hi_abs - self.p_op[idx]) / s, hz)
        r = self.rate_step / s
        lo_d = np.full(nv, -r)
        hi_d = np.full(nv, r)
        lo_d[:m] += xlast
        hi_d[:m] += xlast
        lower, upper = np.concatenate([lo_box, lo_d]), np.concatenate([hi_box, hi_d])
        px = hess[self._p_rows, self._p_cols]
        if not self._setup:
            pmat = sp.csc_matrix((px, (self._p_rows, self._p_cols)), shape=(nv, nv))
            # no polishing: the horizon's active set is rarely exact and polishing only talks
            self.solver.setup(
                pmat, q, self.amat, lower, upper, **(OSQP_SETTINGS | {"polishing": False})
            )
            self._setup = True
        else:
            self.solver.update(q=q, l=lower, u=upper, Px=px)
        if self._x_prev is not None:  # shift the previous plan by one step
            self.solver.warm_start(x=np.concatenate([self._x_prev[m:], self._x_prev[-m:]]))
        res = self.solver.solve(raise_error=False)
        x = np.asarray(res.x, float)
        if x.size != nv or not np.all(np.isfinite(x)):
            raise ControlFault(f"MPC QP failed ({res.info.status})")
        self._x_prev = x
        z = self.command.copy()
        z[idx] = np.clip(self.p_op[idx] + s * x[:m], self.plant.p_min_pa, hi_abs)
        mask = 0
        if np.any(
            (z[idx] <= self.plant.p_min_pa + 1e-6 * s) | (z[idx] >= self.plant.p_max_pa - 1e-6 * s)
        ):
            mask |= LIMIT_PRESSURE
        if np.any((z[idx] >= hi_abs - 1e-6 * s) & (hi_abs < self.plant.p_max_pa)):
            mask |= LIMIT_SKIN
        if np.any(np.abs(z[idx] - zlast) >= self.rate_step - 1e-6 * s):
            mask |= LIMIT_RATE
        # advance the chain model with the command sent
        self.state = self.phi @ self.state + self.gam @ z[idx]
        self.command = z
        p_next = self.p_op.copy()
        p_next[idx] = self.state[self.out_rows]
        predicted = ubar + man @ (p_next[idx] - p_now[idx])
        return StepResult(
            z,
            predicted,
            ubar.copy(),
            p_next,
            0.0,
            mask,
            float(res.info.solve_time),
            time.perf_counter() - t0,
            str(res.info.status),
        )
