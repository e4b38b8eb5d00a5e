"""Internal forces: 𝒩(G), the controllable internal forces and the best squeeze.

The internal-force map ``E = (I − K Gᵀ (G K Gᵀ)⁻¹ G) S`` (:mod:`.linear_model`) gives the contact
force change produced by a pressure change after the head has re-settled; ``G E = 0``, so its
range is the set of *controllable* internal forces (a subspace of 𝒩(G)).

Best squeeze (docs/model/grasp.md, "Internal forces"): around the operating point ``(P⁰, f⁰)``,

    maximise t [N]  over δP, t
    subject to f = f⁰ + E δP,   P_min ≤ P⁰ + δP ≤ P_max,
               f_n,i − t ≥ 0,  ‖f_t,i‖ ≤ μ (f_n,i − t),  |m_n,i| ≤ γ_i (f_n,i − t).

``t`` is the normal force every contact could lose while keeping its tangential load inside its
cone; the squeeze is feasible iff ``t > 0``. The *controllable closure margin* is the closure
SOCP of :mod:`.closure` restricted to ``f ∈ range(E)`` (normalised Σ f_n = n, dimensionless): > 0
iff the valves alone can produce a strictly interior internal force.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from ..geometry.arrays import FloatArray
from .matrix import contact_dim, normal_index, null_space


@dataclass(frozen=True)
class InternalForces:
    """Internal-force analysis of one layout.

    Attributes
    ----------
    null_space_basis : ndarray, shape (N, d)
        Orthonormal basis of 𝒩(G) (contact-frame components).
    null_space_dim : int
    controllable_basis : ndarray, shape (N, r)
        Orthonormal basis of range(E).
    controllable_dim : int
    squeeze_feasible : bool
    squeeze_margin_n : float
        Optimal ``t`` [N] (``-inf`` if infeasible).
    squeeze_pressures_pa : ndarray, shape (n,)
    squeeze_forces : ndarray, shape (n, m_c)
    controllable_closure_margin : float
        Dimensionless, see module docs (``-inf`` if no such force).
    status : str
    """

    null_space_basis: FloatArray
    null_space_dim: int
    controllable_basis: FloatArray
    controllable_dim: int
    squeeze_feasible: bool
    squeeze_margin_n: float
    squeeze_pressures_pa: FloatArray
    squeeze_forces: FloatArray
    controllable_closure_margin: float
    status: str


def _cone_constraints(
    f: cp.Expression,
    fn: cp.Expression,
    t: cp.Expression,
    mu: float,
    gamma: FloatArray,
    mc: int,
) -> list[cp.Constraint]:
    cons = [fn - t >= 0]
    if mc > 1:
        cons.append(cp.SOC(mu * (fn - t), f[:, 0:2].T, axis=0))
    if mc == 4:
        cons.append(cp.abs(f[:, 3]) <= cp.multiply(gamma, fn - t))
    return cons


def controllable_internal_forces(
    internal_force_map: ArrayLike, rtol: float = 1e-9
) -> tuple[FloatArray, int]:
    """Orthonormal basis (N, r) of range(E) and its dimension ``r``."""
    e = np.asarray(internal_force_map, dtype=float)
    u, s, _ = np.linalg.svd(e, full_matrices=False)
    r = int(np.sum(s > rtol * (s[0] if s.size and s[0] > 0 else np.inf)))
    return u[:, :r].copy(), r


def internal_forces(
    g: FloatArray,
    model: str,
    internal_force_map: FloatArray,
    operating_forces: FloatArray,
    operating_pressures_pa: FloatArray,
    p_min_pa: ArrayLike,
    p_max_pa: ArrayLike,
    mu: float,
    gamma_m: ArrayLike | None,
    length_m: float,
) -> InternalForces:
    """Null space, controllable internal forces, best squeeze and controllable closure.

    Parameters
    ----------
    g : ndarray, shape (6, N)
    model : str
    internal_force_map : ndarray, shape (N, n)
        ``E`` [N/Pa].
    operating_forces : ndarray, shape (n, m_c)
        ``f⁰`` (contact frames).
    operating_pressures_pa : ndarray, shape (n,)
    p_min_pa, p_max_pa : float or ndarray (n,)
    mu : float
    gamma_m : ndarray (n,)
        Torsional friction lengths [m] (ignored unless soft finger).
    length_m : float
        Characteristic length for the null-space rank cut-off.

    Returns
    -------
    InternalForces
    """
    mc, ni = contact_dim(model), normal_index(model)
    e = np.asarray(internal_force_map, dtype=float)
    _big_n, n = e.shape
    scale = np.ones(6)
    scale[3:] = 1.0 / length_m
    ns = null_space(g * scale[:, None])
    cb, cdim = controllable_internal_forces(e)
    p0 = np.asarray(operating_pressures_pa, dtype=float)
    lo = np.broadcast_to(np.asarray(p_min_pa, float), (n,)) - p0
    hi = np.broadcast_to(np.asarray(p_max_pa, float), (n,)) - p0
    gam = np.broadcast_to(np.asarray(0.0 if gamma_m is None else gamma_m, float), (n,))
    f0 = np.asarray(operating_forces, dtype=float).reshape(n, mc)

    dp = cp.Variable(n)
    t = cp.Variable()
    f = cp.reshape(f0.reshape(-1) + e @ dp, (n, mc), order="C")
    fn = f[:, ni]
    prob = cp.Problem(
        cp.Maximize(t), [dp >= lo, dp <= hi, *_cone_constraints(f, fn, t, mu, gam, mc)]
    )
    _solve(prob)
    if prob.status in ("optimal", "optimal_inaccurate"):
        margin = float(t.value)
        dpv = np.asarray(dp.value)
        fv = (f0.reshape(-1) + e @ dpv).reshape(n, mc)
    else:
        margin, dpv, fv = float("-inf"), np.zeros(n), f0.copy()
    status = prob.status

    x = cp.Variable(n)
    t2 = cp.Variable()
    f2 = cp.reshape(e @ x, (n, mc), order="C")
    fn2 = f2[:, ni]
    prob2 = cp.Problem(
        cp.Maximize(t2), [cp.sum(fn2) == n, t2 >= -1, *_cone_constraints(f2, fn2, t2, mu, gam, mc)]
    )
    _solve(prob2)
    cmargin = (
        float(t2.value) if prob2.status in ("optimal", "optimal_inaccurate") else float("-inf")
    )
    return InternalForces(
        ns, ns.shape[1], cb, cdim, bool(margin > 1e-9), margin, p0 + dpv, fv, cmargin, status
    )


def _solve(prob: cp.Problem) -> None:
    try:
        prob.solve(solver="CLARABEL")
    except cp.error.SolverError:
        prob.solve(solver="SCS", eps=1e-8, max_iters=20000)
