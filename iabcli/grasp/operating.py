"""Operating point under gravity (sequential convex programming) and nonlinear head statics.

Operating point (docs/model/grasp.md, "Operating point"). Unknowns: the pressures ``P`` (n) and
the contact forces ``f`` (contact frames). The normal forces are set by the pressures at the
nominal pose, ``f_n,i = F_i(P_i, s_i)``; the tangential forces and torsional moments are friction
reactions, free inside the cones. ``F_i`` is non-linear, so iteration ``k`` solves the convex
problem with ``F_i`` linearised at ``P^k``:

    minimise   Σ ((P_i − P_mid)/ΔP)² + ε Σ ‖f_t,i‖²/(μ W)² + ρ_e (‖r‖₁/W + Σ e_i/W)
    subject to f_n,i = F_i(P^k) + F_i'(P^k)(P_i − P_i^k),
               G f + w_g + r = 0,                       (head equilibrium, elastic slack r)
               ‖f_t,i‖ ≤ μ (1 − ρ) f_n,i,  |m_n,i| ≤ γ_i (1 − ρ) f_n,i,
               f_n,i ≥ F_min − e_i,  e ≥ 0,
               P_min ≤ P ≤ P_max,  |P − P^k| ≤ Δ_k,

(``W`` the head weight, ``ρ`` the required cone margin). Pressures near mid-range leave the most
authority in both directions. The slacks keep every sub-problem feasible; at convergence
(``max|P^{k+1} − P^k| < 1e-6 ΔP``) the point is feasible iff they vanish. The trust radius ``Δ_k``
halves whenever a pressure's step reverses sign (oscillation), which forces convergence.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any

import cvxpy as cp
import numpy as np
from scipy.spatial.transform import Rotation

from .actuators import ActuatorModel, contact_radii_m, force_gains_n_per_pa, normal_forces_n
from .contact_model import ContactModel, check_model
from .matrix import WRENCH_NAMES, contact_dim, grasp_matrix, normal_index
from .skin import skin_pressures_pa

GRAVITY_M_S2 = 9.80665
#: Head-frame direction of gravity for a supine patient (IEC 61217: −z).
GRAVITY_DIRECTION = np.array([0.0, 0.0, -1.0])


def gravity_wrench(head_mass_kg: float, com_m: Any = None) -> np.ndarray:
    """Wrench ``(f [N]; m [N·m])`` of the head's weight about the head origin, shape (6,)."""
    f = head_mass_kg * GRAVITY_M_S2 * GRAVITY_DIRECTION
    c = np.zeros(3) if com_m is None else np.asarray(com_m, dtype=float)
    return np.concatenate([f, np.cross(c, f)])


class HoldObjective(StrEnum):
    """What the operating point minimises among the pressures that hold the head.

    ``peak-skin-pressure`` (the gentlest hold: the largest skin pressure over the contacts),
    ``total-squeeze`` (``Σ F_n``), or ``mid-range`` (pressures nearest the middle of their
    ranges: the most authority both ways, but not gentle; the first version's objective).
    """

    PEAK_SKIN_PRESSURE = "peak-skin-pressure"
    TOTAL_SQUEEZE = "total-squeeze"
    MID_RANGE = "mid-range"


@dataclass(frozen=True)
class OperatingPoint:
    """Pressures and contact forces that hold the head (or why none do).

    Attributes
    ----------
    feasible : bool
    reason : str
        Empty when feasible; otherwise why no pressures in range hold the head.
    pressures_pa : ndarray, shape (n,)
    contact_forces : ndarray, shape (n, m_c)
        Contact-frame components (f_x, f_y, f_n, m_n) [N, N·m] (per model).
    normal_forces_n : ndarray, shape (n,)
        ``F_i(P_i, s_i)`` from the actuator model (exact, not linearised).
    cone_utilisation : ndarray, shape (n,)
        ``max(‖f_t‖/(μ f_n), |m_n|/(γ f_n))``; 0 for frictionless contacts.
    cone_margin : float
        ``1 − max(cone_utilisation)``.
    gamma_m : ndarray, shape (n,)
        Torsional friction lengths used [m].
    residual_wrench : ndarray, shape (6,)
        ``G f + w_g`` with the exact normal forces [N; N·m].
    iterations : int
    status : str
    pose_contact_forces : ndarray (K, n, m_c) or None
        Contact forces in every required pose (the first is ``contact_forces``).
    skin_pressure_pa : ndarray (n,) or None
        Skin pressure at every contact (:func:`~iabcli.grasp.skin.skin_pressures_pa`) [Pa].
    objective : HoldObjective
    """

    feasible: bool
    reason: str
    pressures_pa: np.ndarray
    contact_forces: np.ndarray
    normal_forces_n: np.ndarray
    cone_utilisation: np.ndarray
    cone_margin: float
    gamma_m: np.ndarray
    residual_wrench: np.ndarray
    iterations: int
    status: str
    pose_contact_forces: np.ndarray | None = None
    skin_pressure_pa: np.ndarray | None = None
    objective: HoldObjective = HoldObjective.MID_RANGE

    @property
    def squeeze_n(self) -> float:
        """``Σ F_n`` over the contacts [N]."""
        return float(np.sum(self.normal_forces_n))

    @property
    def pressures_kpa(self) -> np.ndarray:
        return self.pressures_pa / 1e3


class _OperatingProblem:
    """The linearised sub-problem, built once with Parameters (DPP).

    One set of pressures (and so of normal forces) holds the head in every pose ``k``; each pose
    has its own friction reactions ``f_k`` and elastic slack ``r_k``.
    """

    def __init__(
        self,
        g: np.ndarray,
        model: str,
        weight_n: float,
        p_mid: np.ndarray,
        p_scale: np.ndarray,
        n_poses: int = 1,
        objective: str = HoldObjective.MID_RANGE,
        skin_area_m2: np.ndarray | None = None,
        p_low: np.ndarray | None = None,
    ):
        n = g.shape[1] // contact_dim(model)
        mc, ni = contact_dim(model), normal_index(model)
        self.n, self.mc, self.ni = n, mc, ni
        self.objective = HoldObjective(objective)
        self.c0 = cp.Parameter(n)  # F(P^k) − F'(P^k) P^k
        self.g0 = cp.Parameter(n)
        self.pk = cp.Parameter(n)
        self.plo = cp.Parameter(n)
        self.phi = cp.Parameter(n)
        self.trust = cp.Parameter(n, nonneg=True)
        self.mu_eff = cp.Parameter(n, nonneg=True)
        self.gam_eff = cp.Parameter(n, nonneg=True)
        self.fmin = cp.Parameter(n)
        self.wgs = [cp.Parameter(6) for _ in range(n_poses)]
        # pressures enter scaled to O(1) (P = P_mid + ΔP x): in pascals the sub-problem is
        # badly conditioned and the interior-point solver stops "inaccurate", which made the
        # sequential iteration wander and crawl
        self.x = cp.Variable(n)
        self.p = p_mid + cp.multiply(p_scale, self.x)
        self.fs = [cp.Variable((n, mc)) for _ in range(n_poses)]
        self.rs = [cp.Variable(6) for _ in range(n_poses)]
        self.f, self.r, self.wg = self.fs[0], self.rs[0], self.wgs[0]
        self.e = cp.Variable(n, nonneg=True)
        # The first pose's normal forces are the variables the linearisation pins (the other
        # poses share them: one set of pressures holds the head in every pose).
        fn = self.f[:, ni]
        w = max(weight_n, 1e-9)
        cons = [fn == self.c0 + cp.multiply(self.g0, self.p)]
        cons_p = [
            self.p >= self.plo,
            self.p <= self.phi,
            cp.abs(self.p - self.pk) <= self.trust,
            fn >= self.fmin - self.e,
        ]
        obj = self._objective(objective, fn, w, p_mid, p_scale, skin_area_m2, p_low)
        more = self.skin_cons
        cone = []
        for k, (f, r, wg) in enumerate(zip(self.fs, self.rs, self.wgs, strict=True)):
            if k:
                cons.append(f[:, ni] == fn)
            cons.append(g @ cp.reshape(f, (n * mc,), order="C") + wg + r == 0)
            if mc > 1:
                cone.append(cp.SOC(cp.multiply(self.mu_eff, fn), f[:, 0:2].T, axis=0))
                obj += 1e-2 * cp.sum_squares(f[:, 0:2]) / (w * w) / n_poses
            if mc == 4:
                cone.append(cp.abs(f[:, 3]) <= cp.multiply(self.gam_eff, fn))
        cons = cons + cons_p + cone
        slack = sum(cp.norm1(r) for r in self.rs[1:]) + cp.norm1(self.r) + cp.sum(self.e)
        obj += 1e3 * slack / w
        self.problem = cp.Problem(cp.Minimize(obj), cons + more)

    def _objective(
        self,
        objective: str,
        fn: Any,
        w: float,
        p_mid: np.ndarray,
        p_scale: np.ndarray,
        area: np.ndarray | None,
        p_low: np.ndarray | None,
    ) -> Any:
        n = self.n
        self.skin_cons = []
        if objective == HoldObjective.MID_RANGE:
            return cp.sum_squares(cp.multiply(self.p - p_mid, 1.0 / p_scale)) * (1.0 / n)
        lo = p_mid - p_scale if p_low is None else p_low
        # A small pull towards the floor makes the optimum unique (many pressure sets share
        # the same peak) without trading any of the objective for it.
        reg = 1e-3 * cp.sum_squares(cp.multiply(self.p - lo, 1.0 / p_scale)) * (1.0 / n)
        if objective == HoldObjective.TOTAL_SQUEEZE:
            return cp.sum(fn) / w + reg
        iab = np.ones(n, bool) if area is None else ~np.isfinite(area)
        ref = float(np.max(np.where(iab, p_mid + p_scale, 1.0)))
        t = cp.Variable()  # peak skin pressure / ref (O(1) for the solver)
        # skin pressure: the gauge pressure for an IAB, F_n / area for a passive support
        cons = [t >= self.p[i] / ref for i in np.flatnonzero(iab)]
        if area is not None:
            cons += [t >= fn[i] / (area[i] * ref) for i in np.flatnonzero(~iab)]
        self.skin_cons = cons
        return t + reg

    def solve(self) -> str:
        with warnings.catch_warnings():
            # "optimal_inaccurate" is reported through the status, not as a warning
            warnings.simplefilter("ignore", UserWarning)
            try:
                self.problem.solve(solver="CLARABEL")
            except cp.error.SolverError:
                self.problem.solve(solver="SCS", eps=1e-9, max_iters=20000)
        return str(self.problem.status)


def _utilisation(f: np.ndarray, model: str, mu: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    if model == ContactModel.FRICTIONLESS:
        return np.zeros(f.shape[0])
    fn = np.maximum(f[:, 2], 1e-300)
    u = np.linalg.norm(f[:, 0:2], axis=1) / np.maximum(mu * fn, 1e-300)
    if model == ContactModel.SOFT_FINGER:
        u = np.maximum(u, np.abs(f[:, 3]) / np.maximum(gamma * fn, 1e-300))
    return np.where(f[:, 2] > 0, u, np.inf)


@dataclass(frozen=True)
class _ScpSetup:
    """What one sequential-convex solve of the hold needs besides the sub-problem (the
    diagnosis re-runs it with one requirement relaxed: ``dataclasses.replace``)."""

    actuators: Sequence[ActuatorModel]
    standoff_m: np.ndarray
    mu: np.ndarray
    gamma_m: np.ndarray | None
    p_lo: np.ndarray
    p_hi: np.ndarray
    p_mid: np.ndarray
    p_scale: np.ndarray
    rho: float
    fmin: np.ndarray
    wg: np.ndarray
    max_iter: int


def _scp(prob: _OperatingProblem, setup: _ScpSetup) -> tuple[np.ndarray, Any, str, int]:
    actuators, standoff_m, mu, gamma_m = setup.actuators, setup.standoff_m, setup.mu, setup.gamma_m
    p_lo, p_hi, p_mid, p_scale = setup.p_lo, setup.p_hi, setup.p_mid, setup.p_scale
    rho, fmin, wg, max_iter = setup.rho, setup.fmin, setup.wg, setup.max_iter
    n = prob.n
    p = np.clip(p_mid, p_lo, p_hi)
    trust = 0.5 * (p_hi - p_lo) + 1e-9
    trust0 = trust.copy()
    last_step = np.zeros(n)
    status = "not-run"
    it = 0
    gam = gamma_m
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
        f0 = normal_forces_n(actuators, p, standoff_m)
        g0 = force_gains_n_per_pa(actuators, p, standoff_m)
        # Below the touch pressure the gain vanishes; a secant over the trust region lets the
        # linearisation see that more pressure eventually makes contact.
        p_up = np.minimum(p + trust, p_hi)
        sec = (normal_forces_n(actuators, p_up, standoff_m) - f0) / np.maximum(p_up - p, 1e-9)
        g0 = np.where(g0 > 1e-3 * np.maximum(sec, 0), g0, np.maximum(sec, 0.0))
        if gamma_m is None:
            gam = 2.0 * mu * contact_radii_m(actuators, p, standoff_m) / 3.0
        prob.c0.value, prob.g0.value, prob.pk.value = f0 - g0 * p, g0, p
        prob.plo.value, prob.phi.value, prob.trust.value = p_lo, p_hi, trust
        prob.mu_eff.value = mu * (1.0 - rho)
        prob.gam_eff.value = np.asarray(gam) * (1.0 - rho)
        prob.fmin.value = fmin
        for par, w in zip(prob.wgs, np.atleast_2d(wg), strict=True):
            par.value = w
        status = prob.solve()
        if prob.p.value is None:
            break
        p_new = np.clip(np.asarray(prob.p.value), p_lo, p_hi)
        step = p_new - p
        flip = (step * last_step) < 0
        # halve on a reversal (oscillation), grow back after a steady step: a solver hiccup
        # early on must not leave the trust region too small to reach the optimum
        # (the first version's mid-range hold keeps its shrink-only rule, so its points stay)
        grow = 1.0 if prob.objective == HoldObjective.MID_RANGE else 1.5
        trust = np.where(flip, 0.5 * trust, np.minimum(grow * trust, trust0))
        last_step = step
        p = p_new
        if np.max(np.abs(step) / p_scale) < 1e-6:
            break
    return p, gam, status, it


def operating_point(
    points_m: np.ndarray,
    frames: np.ndarray,
    standoff_m: np.ndarray,
    model: str,
    mu: float,
    gamma_m: Any,
    actuators: Sequence[ActuatorModel],
    p_min_pa: Any,
    p_max_pa: Any,
    head_mass_kg: float,
    com_m: Any = None,
    cone_margin: float = 0.2,
    min_normal_force_n: float = 0.1,
    max_iter: int | None = None,
    ids: Any = None,
    objective: str = HoldObjective.MID_RANGE,
    gravity_wrenches: np.ndarray | None = None,
    skin_area_m2: np.ndarray | None = None,
) -> OperatingPoint:
    """Pressures in ``[P_min, P_max]`` that hold the head at its nominal pose.

    Parameters
    ----------
    points_m : ndarray, shape (n, 3)
        Contact points (head frame) [m].
    frames : ndarray, shape (n, 3, 3)
        Contact frames (columns x, y, inward normal).
    standoff_m : ndarray, shape (n,)
        Mount-to-contact distances along the IAB axes at the nominal pose [m].
    model : str
    mu : float
    gamma_m : float, ndarray (n,) or None
        Torsional friction length [m]; ``None``: ``γ = 2μc/3`` from each patch radius.
    actuators : sequence of ActuatorModel, length n
    p_min_pa, p_max_pa : float or ndarray (n,)
        Pressure limits [Pa] (gauge).
    head_mass_kg : float
    com_m : ndarray (3,), optional
        Centre of mass in the head frame [m] (default: the origin).
    cone_margin : float
        Required ``ρ``: every contact's cone utilisation ≤ 1 − ρ.
    min_normal_force_n : float
        Every IAB must keep at least this normal force (stay in contact) [N].
    max_iter : int, optional
        Sequential-convex iterations at most (default 60 for the mid-range hold, 150 for the
        gentlest ones, whose trust region regrows and needs more steps to settle).
    ids : sequence of str, optional
        IAB names for the infeasibility reason (indices otherwise).
    objective : HoldObjective
        What to minimise among the holding pressures (default: mid-range, for callers that
        need the first version's point; the analysis asks for the gentlest hold).
    gravity_wrenches : ndarray (K, 6), optional
        The weight's wrench in every pose the same pressures must hold (default: supine, from
        ``head_mass_kg`` and ``com_m``); the first is the nominal pose reported.
    skin_area_m2 : ndarray (n,), optional
        Contact area of each passive support (NaN for an IAB, whose skin pressure is its gauge
        pressure); used by the peak-skin-pressure objective.

    Returns
    -------
    OperatingPoint
    """
    check_model(model)
    if max_iter is None:
        max_iter = 60 if HoldObjective(objective) == HoldObjective.MID_RANGE else 150
    c = np.asarray(points_m, dtype=float)
    n = c.shape[0]
    s = np.asarray(standoff_m, dtype=float)
    g = grasp_matrix(c, frames, model)
    p_lo = np.broadcast_to(np.asarray(p_min_pa, dtype=float), (n,)).copy()
    p_hi = np.broadcast_to(np.asarray(p_max_pa, dtype=float), (n,)).copy()
    mu_v = np.full(n, float(mu))
    weight = head_mass_kg * GRAVITY_M_S2
    wgs = (
        np.atleast_2d(gravity_wrench(head_mass_kg, com_m))
        if gravity_wrenches is None
        else np.atleast_2d(np.asarray(gravity_wrenches, dtype=float))
    )
    fmin = np.full(n, min_normal_force_n)
    p_mid = 0.5 * (p_lo + p_hi)
    p_scale = np.maximum(0.5 * (p_hi - p_lo), 1.0)
    area = None if skin_area_m2 is None else np.asarray(skin_area_m2, dtype=float)
    prob = _OperatingProblem(g, model, weight, p_mid, p_scale, len(wgs), objective, area, p_lo)
    gam_in = None if gamma_m is None else np.broadcast_to(np.asarray(gamma_m, float), (n,))
    setup = _ScpSetup(
        actuators, s, mu_v, gam_in, p_lo, p_hi, p_mid, p_scale, cone_margin, fmin,
        wgs, max_iter,
    )  # fmt: skip
    p, gam, status, it = _scp(prob, setup)
    fn_true = normal_forces_n(actuators, p, s)
    mc, ni = contact_dim(model), normal_index(model)
    if prob.f.value is None:
        f = np.zeros((n, mc))
        f[:, ni] = fn_true
        return OperatingPoint(
            False,
            f"solver failed ({status})",
            p,
            f,
            fn_true,
            np.full(n, np.nan),
            float("nan"),
            np.asarray(gam, float),
            np.full(6, np.nan),
            it,
            status,
        )
    fk = np.array([np.array(v.value) for v in prob.fs])
    fk[:, :, ni] = fn_true
    f = fk[0]
    gam = np.asarray(gam, dtype=float) if gam is not None else np.zeros(n)
    util = np.max([_utilisation(x, model, mu_v, gam) for x in fk], axis=0)
    resids = np.einsum("ij,kj->ki", g, fk.reshape(len(fk), -1)) + wgs
    resid = resids[0]
    tol_f = 1e-4 * max(weight, 1.0)
    tol_m = tol_f * max(np.sqrt(np.mean(np.sum(c * c, 1))), 1e-3)
    ok_eq = bool(
        np.all(np.linalg.norm(resids[:, :3], axis=1) <= tol_f)
        and np.all(np.linalg.norm(resids[:, 3:], axis=1) <= tol_m)
    )
    ok_contact = bool(np.all(fn_true >= min_normal_force_n * (1 - 1e-3)))
    ok_cone = bool(np.all(util <= (1.0 - cone_margin) + 1e-4))
    feasible = ok_eq and ok_contact and ok_cone
    reason = ""
    if not feasible:
        worst = resids[int(np.argmax(np.abs(resids).max(axis=1)))]
        reason = _diagnose(prob, setup, worst, fn_true, min_normal_force_n, ok_eq, ok_contact, ids)
        # restore the sub-problem to the reported point
    margin = float(1.0 - np.max(util)) if util.size else float("nan")
    return OperatingPoint(
        bool(feasible),
        reason,
        p,
        f,
        fn_true,
        util,
        margin,
        gam,
        resid,
        it,
        status,
        pose_contact_forces=fk,
        skin_pressure_pa=skin_pressures_pa(p, fn_true, area),
        objective=HoldObjective(objective),
    )


def _diagnose(
    prob: _OperatingProblem,
    setup: _ScpSetup,
    resid: np.ndarray,
    fn_true: np.ndarray,
    fmin_value: float,
    ok_eq: bool,
    ok_contact: bool,
    ids: Any = None,
) -> str:
    rho, wg, p_lo, p_hi = setup.rho, setup.wg, setup.p_lo, setup.p_hi
    parts = []
    if not ok_contact:
        low = np.flatnonzero(fn_true < fmin_value * (1 - 1e-3))
        names = [repr(ids[i]) if ids is not None else str(i) for i in low]
        parts.append(
            "IAB(s) "
            + ", ".join(names)
            + f" cannot keep a normal force of {fmin_value:g} N within the pressure limits"
        )
    if not ok_eq:
        k = int(np.argmax(np.abs(resid)))
        parts.append(
            f"the contacts cannot balance the head weight within the pressure limits "
            f"and friction cones (unbalanced {WRENCH_NAMES[k]}: {resid[k]:.3g})"
        )
    # Which relaxation would help? Re-run the SCP with a looser requirement each time.
    hints = []
    if rho > 0:
        _scp(prob, replace(setup, rho=0.0))
        if _slack_free(prob, wg):
            hints.append(f"holding is possible only with a cone margin below the required {rho:g}")
    if not hints:
        try:
            relaxed = replace(setup, p_lo=np.zeros_like(p_lo), p_hi=4.0 * p_hi)
            p, _gam, _, _ = _scp(prob, relaxed)
            relaxed_ok = _slack_free(prob, wg)
        except ValueError:
            # the actuator model refuses pressures outside its tabulated domain
            relaxed_ok = None
        if relaxed_ok is None:
            hints.append(
                "relaxing the pressure limits leaves the actuator model's domain, so "
                "it was not tried"
            )
        elif relaxed_ok:
            hints.append(
                f"pressures up to {np.max(p) / 1e3:.1f} kPa (outside "
                f"[{np.min(p_lo) / 1e3:.1f}, {np.max(p_hi) / 1e3:.1f}] kPa) would hold it"
            )
        else:
            hints.append(
                f"no pressures hold it even with the limits relaxed to "
                f"[0, {4.0 * np.max(p_hi) / 1e3:.1f}] kPa: the layout cannot support the "
                f"head this way"
            )
    return "; ".join(parts + hints)


def _slack_free(prob: _OperatingProblem, wg: Any) -> bool:
    if any(r.value is None for r in prob.rs):
        return False
    w = max(float(np.linalg.norm(np.atleast_2d(wg)[0, :3])), 1.0)
    slack = sum(float(np.sum(np.abs(r.value))) for r in prob.rs)
    return bool(slack <= 1e-4 * w and np.sum(prob.e.value) <= 1e-4 * w)


@dataclass(frozen=True)
class NonlinearStatics:
    """Static equilibrium of the rigid head on non-linear IAB contacts (for checking ``M``).

    The head pose is ``u = (d; θ)`` (translation [m], rotation vector [rad]) from the nominal
    pose. Contact ``i`` moves to ``c_i' = R c_i + d`` with normal ``n_i' = R n_i``; its IAB (mount
    ``c_i − s_i a_i`` fixed, axis ``a_i``) meets the head's tangent plane at the standoff
    ``s_i' = n_i'·(c_i' − m_i)/(n_i'·a_i)``. The contact transmits ``F_i(P_i, s_i') n_i'`` plus
    stuck tangential springs ``R f_t0,i − k_t,i Π_i (c_i' − c_i)`` (``Π_i`` the projector on the new
    tangent plane) and a torsional spring ``(m_n0,i − k_τ,i n_i·θ) n_i'``; the weight acts at
    ``R c_com + d``.

    Attributes
    ----------
    points_m : ndarray (n, 3)
    frames : ndarray (n, 3, 3)
    standoff_m : ndarray (n,)
    axes : ndarray (n, 3)
    actuators : sequence of ActuatorModel
    tangential_stiffness_n_per_m : ndarray (n,)
    torsional_stiffness_nm_per_rad : ndarray (n,)
    tangential_preload_n : ndarray (n, 3)
        Head-frame tangential forces at ``u = 0``.
    torsional_preload_nm : ndarray (n,)
    head_mass_kg : float
    com_m : ndarray (3,)
    """

    points_m: np.ndarray
    frames: np.ndarray
    standoff_m: np.ndarray
    axes: np.ndarray
    actuators: tuple[Any, ...]
    tangential_stiffness_n_per_m: np.ndarray
    torsional_stiffness_nm_per_rad: np.ndarray
    tangential_preload_n: np.ndarray
    torsional_preload_nm: np.ndarray
    head_mass_kg: float
    com_m: np.ndarray

    def contact_loads(
        self, u: np.ndarray, pressures_pa: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Contact loads at pose ``u``: normal forces (n,) [N], tangential forces (n, 3) [N],
        torsional moments (n,) [N·m], the moved contact points (n, 3) and normals (n, 3)."""
        d, th = u[:3], u[3:]
        rot = Rotation.from_rotvec(th).as_matrix()
        c = self.points_m
        nrm = self.frames[:, :, 2]
        c1 = c @ rot.T + d
        n1 = nrm @ rot.T
        mount = c - self.standoff_m[:, None] * self.axes
        s1 = np.sum(n1 * (c1 - mount), 1) / np.sum(n1 * self.axes, 1)
        fn = normal_forces_n(self.actuators, pressures_pa, s1)
        disp = c1 - c
        disp_t = disp - np.sum(disp * n1, 1)[:, None] * n1
        ft = self.tangential_preload_n @ rot.T - self.tangential_stiffness_n_per_m[:, None] * disp_t
        mn = self.torsional_preload_nm - self.torsional_stiffness_nm_per_rad * (nrm @ th)
        return fn, ft, mn, c1, n1

    def pressure_jacobian(self, u: np.ndarray, pressures_pa: np.ndarray) -> np.ndarray:
        """``∂w/∂P`` (6, n) at pose ``u``: each pressure adds ``F_i'(P_i, s_i') (n_i'; c_i' × n_i')``
        (the stuck tangential springs do not depend on pressure)."""
        d, th = u[:3], u[3:]
        rot = Rotation.from_rotvec(th).as_matrix()
        c1 = self.points_m @ rot.T + d
        n1 = self.frames[:, :, 2] @ rot.T
        mount = self.points_m - self.standoff_m[:, None] * self.axes
        s1 = np.sum(n1 * (c1 - mount), 1) / np.sum(n1 * self.axes, 1)
        gain = force_gains_n_per_pa(self.actuators, pressures_pa, s1)
        return np.concatenate([n1.T, np.cross(c1, n1).T], axis=0) * gain[None, :]

    def wrench(self, u: np.ndarray, pressures_pa: np.ndarray) -> np.ndarray:
        """Net wrench on the head at pose ``u`` (6,) and pressures (n,): ``(f [N]; m [N·m])``."""
        fn, ft, mn, c1, n1 = self.contact_loads(u, pressures_pa)
        rot = Rotation.from_rotvec(u[3:]).as_matrix()
        d = u[:3]
        force = fn[:, None] * n1 + ft
        wg_f = self.head_mass_kg * GRAVITY_M_S2 * GRAVITY_DIRECTION
        com1 = rot @ self.com_m + d
        f_tot = force.sum(0) + wg_f
        m_tot = np.cross(c1, force).sum(0) + (mn[:, None] * n1).sum(0) + np.cross(com1, wg_f)
        return np.concatenate([f_tot, m_tot])

    def _length(self) -> float:
        return float(np.sqrt(np.mean(np.sum(self.points_m**2, 1))))

    def solve(
        self, pressures_pa: np.ndarray, u0: np.ndarray | None = None, max_iter: int = 30
    ) -> np.ndarray:
        """Head pose ``u`` (6,) with zero net wrench (Newton on the numerical tangent stiffness).

        Raises
        ------
        RuntimeError
            If the residual does not fall below ``1e-10`` of the contact-force scale.
        """
        u = np.zeros(6) if u0 is None else np.array(u0, dtype=float)
        length = self._length()
        scale = np.array([1, 1, 1, 1 / length, 1 / length, 1 / length])
        fscale = max(
            self.head_mass_kg * GRAVITY_M_S2,
            float(np.sum(np.abs(normal_forces_n(self.actuators, pressures_pa, self.standoff_m)))),
            1e-9,
        )
        w = self.wrench(u, pressures_pa)
        for _ in range(max_iter):
            if np.max(np.abs(scale * w)) <= 1e-10 * fscale:
                return u
            k = self.tangent_stiffness(u, pressures_pa)
            step = np.linalg.lstsq(k, w, rcond=1e-12)[0]
            # backtrack so the residual decreases (Newton from far away can overshoot)
            for _ls in range(30):
                w_new = self.wrench(u + step, pressures_pa)
                if np.linalg.norm(scale * w_new) < np.linalg.norm(scale * w):
                    break
                step = 0.5 * step
            u, w = u + step, w_new
        if np.max(np.abs(scale * w)) <= 1e-8 * fscale:
            return u
        raise RuntimeError(
            f"head equilibrium did not converge (residual {np.max(np.abs(scale * w)):.3g} N)"
        )

    def tangent_stiffness(
        self, u: np.ndarray, pressures_pa: np.ndarray, h: float = 1e-7
    ) -> np.ndarray:
        """``−∂w/∂u`` (6, 6) by central differences: the head stiffness including the
        geometric terms of the preloads, which ``G K Gᵀ`` omits."""
        length = self._length()
        steps = np.array([h, h, h, h / length, h / length, h / length])
        k = np.zeros((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = steps[j]
            k[:, j] = -(self.wrench(u + e, pressures_pa) - self.wrench(u - e, pressures_pa)) / (
                2 * steps[j]
            )
        return k


def nonlinear_statics(
    points_m: Any,
    frames: Any,
    standoff_m: Any,
    actuators: Any,
    model: str,
    contact_forces: np.ndarray,
    stiffness_diag: np.ndarray,
    head_mass_kg: float,
    com_m: Any = None,
    axes: Any = None,
) -> NonlinearStatics:
    """Build :class:`NonlinearStatics` from an operating point and the linear model's ``K``.

    Parameters
    ----------
    contact_forces : ndarray, shape (n, m_c)
        Operating-point contact forces (contact frames); the tangential / torsional parts become
        the spring preloads.
    stiffness_diag : ndarray, shape (n·m_c,)
        ``K`` of :func:`~iabcli.grasp.linear_model.contact_stiffness`.
    axes : ndarray (n, 3), optional
        IAB axes (default: the inward normals).
    """
    c = np.asarray(points_m, dtype=float)
    r = np.asarray(frames, dtype=float)
    n = c.shape[0]
    mc = contact_dim(model)
    kb = np.asarray(stiffness_diag, dtype=float).reshape(n, mc)
    f = np.asarray(contact_forces, dtype=float).reshape(n, mc)
    if mc > 1:
        kt, ft_local = kb[:, 0], np.concatenate([f[:, 0:2], np.zeros((n, 1))], 1)
    else:
        kt, ft_local = np.zeros(n), np.zeros((n, 3))
    ktau = kb[:, 3] if mc == 4 else np.zeros(n)
    mn = f[:, 3] if mc == 4 else np.zeros(n)
    ft = np.einsum("nij,nj->ni", r, ft_local)
    ax = r[:, :, 2] if axes is None else np.asarray(axes, dtype=float)
    return NonlinearStatics(
        c,
        r,
        np.asarray(standoff_m, float),
        ax,
        tuple(actuators),
        kt,
        ktau,
        ft,
        mn,
        float(head_mass_kg),
        np.zeros(3) if com_m is None else np.asarray(com_m, float),
    )
