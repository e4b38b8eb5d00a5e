"""Wrench capacity: the largest disturbance the layout resists along each ± axis.

The head is held at its nominal pose while the valves re-balance (quasi-static). Along a unit
direction ``d`` (a unit force [N] or a unit moment [N·m] about the head origin):

    maximise λ ≥ 0  over f, λ
    subject to G f + w_g + λ d = 0,
               F_i(P_min, s_i) ≤ f_n,i ≤ F_i(P_max, s_i),      (normal force set by the pressure)
               ‖f_t,i‖ ≤ μ f_n,i,  |m_n,i| ≤ γ_i f_n,i.

``F_i`` is monotone in ``P`` at fixed standoff, so the pressure box maps to the normal-force box
exactly (no linearisation). The problem is built once with the direction as a Parameter and
re-solved for the 12 directions, by handing Clarabel the conic data cvxpy builds for it
(:mod:`.conic`). Infeasible (the head cannot even be held): capacity 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from ..geometry.arrays import FloatArray
from .conic import ONE, SOLVER_ERROR, SOLVER_ERROR_MESSAGE, ConicProgram, Layout, Rows
from .matrix import WRENCH_NAMES, contact_dim, normal_index

#: The 12 directions: +x, −x, +y, −y, +z, −z forces, then the same moments.
DIRECTION_NAMES = tuple(f"{sign}{name}" for name in WRENCH_NAMES for sign in ("+", "−"))
#: The 12 unit wrenches in that order, one per row (12, 6).
DIRECTIONS = np.zeros((12, 6))
DIRECTIONS[np.arange(12), np.arange(12) // 2] = np.tile([1.0, -1.0], 6)
DIRECTIONS.flags.writeable = False


@dataclass(frozen=True)
class WrenchCapacity:
    """Disturbance capacity along the 12 ± axis directions.

    Attributes
    ----------
    direction_names : tuple of str, length 12
        ``"+force along x (left–right)"``, ``"−force along x …"``, …, moments last.
    capacity : ndarray, shape (12,)
        Forces [N] (first 6), moments [N·m] (last 6); 0 where the head cannot be held.
    head_weight_n : float
    force_to_weight : ndarray, shape (6,)
        Force capacities divided by the head weight.
    worst_force : tuple (str, float)
    worst_moment : tuple (str, float)
    worst_overall : tuple (str, float)
        Smallest of the force capacities / W and moment capacities / (W L) — the direction the
        layout is weakest in, relative to the head's own load scale.
    status : tuple of str, length 12
    """

    direction_names: tuple[str, ...]
    capacity: FloatArray
    head_weight_n: float
    force_to_weight: FloatArray
    worst_force: tuple[str, float]
    worst_moment: tuple[str, float]
    worst_overall: tuple[str, float]
    status: tuple[str, ...]


def wrench_program(g: FloatArray, model: str) -> tuple[ConicProgram, Layout]:
    """The conic data cvxpy 1.9 builds for :class:`WrenchCapacityProblem` with the constant
    ``G`` (see :mod:`.conic`), and the parameter-vector layout (its constant ``g`` set to ``G``).

    Variables ``x = (λ, f (column-major), a)`` (``a_i ≥ |m_n,i|``, soft finger); rows
    ``−λ d − G f − w_g = 0`` (cvxpy stores only ``G``'s nonzero entries); ``f_n − lo ≥ 0``,
    ``hi − f_n ≥ 0``, ``λ ≥ 0``, the torsion bounds; the SOCs ``(μ_i f_n,i, f_x,i, f_y,i)``;
    ``q = −e_λ``.
    """
    mc, ni = contact_dim(model), normal_index(model)
    n = int(g.shape[1]) // mc
    layout = Layout(
        {
            "g": (6, n * mc),
            "d": (6,),
            "wg": (6,),
            "flo": (n,),
            "fhi": (n,),
            "mu": (n,),
            "gamma": (n,),
        },
        nonneg=("mu", "gamma"),
        constant=("g",),
    )
    layout.set_constant("g", g)
    par = layout.slot

    def fcol(i: int, j: int) -> int:  # cvxpy stores the (n, mc) variable column-major
        return 1 + i + n * j

    rows = Rows()
    lam_d = [[(0, par("d", r), -1.0)] for r in range(6)]
    wg = [(par("wg", r), -1.0) for r in range(6)]
    rows.grasp_rows(fcol, n, mc, par("g"), lam_d, wg, constant=g)
    rows.close()
    fn = [fcol(i, ni) for i in range(n)]
    rows.normal_bounds(fn, [par("flo", i) for i in range(n)], [par("fhi", i) for i in range(n)])
    rows.add([(0, ONE, 1.0)])
    normal = [[(fcol(i, ni), 1.0)] for i in range(n)]
    nvar = rows.contact_cones(fcol, n, mc, normal, 1 + n * mc, par("gamma"), par("mu"))
    return rows.program(nvar, q=[(0, ONE, -1.0)]), layout


class WrenchCapacityProblem:
    """Reusable LP/SOCP for the capacity along a direction (Parameters: direction, bounds).

    Stated in cvxpy; solved by handing Clarabel the conic data cvxpy would build
    (:func:`wrench_program`, :mod:`.conic`: bit-identical results without cvxpy's per-solve
    cost) unless ``via_cvxpy`` (the reference).
    """

    def __init__(self, g: FloatArray, model: str, via_cvxpy: bool = False) -> None:
        mc, ni = contact_dim(model), normal_index(model)
        n = g.shape[1] // mc
        self.n, self.mc = n, mc
        self.direct = not via_cvxpy
        if self.direct:
            self.program, self.layout = wrench_program(np.asarray(g, dtype=float), model)
            return
        self.d = cp.Parameter(6)
        self.wg = cp.Parameter(6)
        self.flo = cp.Parameter(n)
        self.fhi = cp.Parameter(n)
        self.mu = cp.Parameter(n, nonneg=True)
        self.gamma = cp.Parameter(n, nonneg=True)
        self.f = cp.Variable((n, mc))
        self.lam = cp.Variable()
        fn = self.f[:, ni]
        cons = [
            g @ cp.reshape(self.f, (n * mc,), order="C") + self.wg + self.lam * self.d == 0,
            fn >= self.flo,
            fn <= self.fhi,
            self.lam >= 0,
        ]
        if mc > 1:
            cons.append(cp.SOC(cp.multiply(self.mu, fn), self.f[:, 0:2].T, axis=0))
        if mc == 4:
            cons.append(cp.abs(self.f[:, 3]) <= cp.multiply(self.gamma, fn))
        self.problem = cp.Problem(cp.Maximize(self.lam), cons)

    def _solve_direct(self, values: dict[str, FloatArray]) -> tuple[float, str]:
        status, x = self.program.solve(self.layout.vector(values))
        if status == SOLVER_ERROR:  # cvxpy raises: reported, not raised, in cvxpy's words
            return 0.0, f"solver-error: {SOLVER_ERROR_MESSAGE}"
        if x is not None and status in ("optimal", "optimal_inaccurate"):
            return max(float(x[0]), 0.0), status
        return 0.0, status

    def solve(
        self,
        direction: ArrayLike,
        wg: ArrayLike,
        f_lo: ArrayLike,
        f_hi: ArrayLike,
        mu: ArrayLike,
        gamma_m: ArrayLike | None,
    ) -> tuple[float, str]:
        values = {
            "d": np.asarray(direction, float),
            "wg": np.asarray(wg, float),
            "flo": np.asarray(f_lo, float),
            "fhi": np.asarray(f_hi, float),
            "mu": np.broadcast_to(np.asarray(mu, float), (self.n,)).copy(),
            "gamma": np.broadcast_to(
                np.asarray(0.0 if gamma_m is None else gamma_m, float), (self.n,)
            ).copy(),
        }
        if self.direct:
            return self._solve_direct(values)
        for name, value in values.items():
            getattr(self, name).value = value
        try:
            self.problem.solve(solver="CLARABEL")
        except cp.error.SolverError as exc:
            return 0.0, f"solver-error: {exc}"
        if self.problem.status in ("optimal", "optimal_inaccurate"):
            return max(float(self.lam.value), 0.0), self.problem.status
        return 0.0, self.problem.status


def wrench_capacity(
    g: FloatArray,
    model: str,
    normal_force_min_n: ArrayLike,
    normal_force_max_n: ArrayLike,
    mu: ArrayLike,
    gamma_m: ArrayLike | None,
    gravity_wrench: FloatArray,
    length_m: float,
) -> WrenchCapacity:
    """Capacities along the 12 ± axis directions.

    Parameters
    ----------
    g : ndarray, shape (6, N)
    model : str
    normal_force_min_n, normal_force_max_n : ndarray, shape (n,)
        Normal forces at ``P_min`` and ``P_max`` (nominal standoffs) [N].
    mu : float
    gamma_m : ndarray (n,) or None
    gravity_wrench : ndarray, shape (6,)
        The head weight's wrench about the origin (:func:`~.operating.gravity_wrench`).
    length_m : float
        For the overall worst-direction comparison.

    Returns
    -------
    WrenchCapacity
    """
    prob = WrenchCapacityProblem(g, model)
    lo = np.minimum(normal_force_min_n, normal_force_max_n)
    hi = np.maximum(normal_force_min_n, normal_force_max_n)
    cap = np.zeros(12)
    status = []
    for k, d in enumerate(DIRECTIONS):
        cap[k], st = prob.solve(d, gravity_wrench, lo, hi, mu, gamma_m)
        status.append(st)
    weight = float(np.linalg.norm(gravity_wrench[:3]))
    ratio = cap[:6] / max(weight, 1e-300)
    kf = int(np.argmin(cap[:6]))
    km = 6 + int(np.argmin(cap[6:]))
    rel = np.concatenate([cap[:6] / max(weight, 1e-300), cap[6:] / max(weight * length_m, 1e-300)])
    ko = int(np.argmin(rel))
    return WrenchCapacity(
        DIRECTION_NAMES,
        cap,
        weight,
        ratio,
        (DIRECTION_NAMES[kf], float(cap[kf])),
        (DIRECTION_NAMES[km], float(cap[km])),
        (DIRECTION_NAMES[ko], float(cap[ko])),
        tuple(status),
    )
