"""The gravity-hold SOCP of the exact tests (:mod:`.exact`), solved by Clarabel directly.

The program (docs/synthesis.md, "Exact tests"), for ``k`` contacts of ``m_c`` force components
(1 frictionless, 3 hard finger, 4 soft finger; ``n = 2`` is the normal component, ``0`` when
``m_c = 1``):

    min  Σ_i (f_n,i / s_i − c_i / s_i)²  +  w_t Σ_i ‖f_t,i‖²
    s.t. G f + w_g = 0,   lo_i ≤ f_n,i ≤ hi_i,
         ‖f_t,i‖ ≤ μ_i f_n,i   (m_c > 1),    |m_n,i| ≤ γ_i f_n,i   (m_c = 4).

:class:`CvxpyHoldProblem` states it in cvxpy (DPP Parameters): it is the reference.
:class:`HoldProblem` hands Clarabel the conic data cvxpy 1.9 builds for it (variable order, rows,
signs, cones, settings: see :mod:`iabcli.grasp.conic`), built by a gather from the parameter
values, so the two return bit-identical forces and the same status
(tests/test_synthesis_hold_socp.py checks both on seeded instances) at a fraction of cvxpy's
per-solve cost.

cvxpy's conic form of the program (``s = A x + b`` in the cone; ``x`` = ``t`` (k) — the
residuals of the first sum of squares —, ``u`` (2k, if ``m_c > 1``) — copies of ``f_t`` for the
second —, ``f`` (k·m_c, column-major), ``a`` (k, if ``m_c = 4``) — the bound on ``|m_n|``):

    zero cone:  t_i − s_i⁻¹ f_n,i + c_i/s_i;   u − f_t;   −G f − w_g
    nonneg:     f_n,i − lo_i;   hi_i − f_n,i;   a_i − m_n,i;   a_i + m_n,i;   γ_i f_n,i − a_i
    SOC_i:      (μ_i f_n,i, f_x,i, f_y,i)
    P = diag(2·1_k, 2 w_t·1_2k, 0),   q = 0.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..grasp.conic import ONE, SOLVER_ERROR, ConicProgram, Entries, Layout, Rows
from ..grasp.matrix import contact_dim, normal_index


def hold_program(k: int, model: str) -> tuple[ConicProgram, Layout]:
    """The conic program of :class:`HoldProblem` and its parameter-vector layout (``g``
    column-major, ``wg``, ``lo``, ``hi``, ``centre_scaled``, ``inv_span``, ``mu``, ``gamma``,
    ``tan_weight``; the last four nonnegative)."""
    mc, ni = contact_dim(model), normal_index(model)
    nf = k * mc
    layout = Layout(
        {
            "g": (6, nf),
            "wg": (6,),
            "lo": (k,),
            "hi": (k,),
            "centre_scaled": (k,),
            "inv_span": (k,),
            "mu": (k,),
            "gamma": (k,),
            "tan_weight": (),
        },
        nonneg=("inv_span", "mu", "gamma", "tan_weight"),
    )
    par = layout.slot
    nu = 2 * k if mc > 1 else 0
    off_f = k + nu

    def fcol(i: int, j: int) -> int:  # cvxpy stores the (k, mc) variable column-major
        return off_f + i + k * j

    rows = Rows()
    normal = [[(fcol(i, ni), 1.0)] for i in range(k)]
    for i in range(k):  # t_i = s_i⁻¹ f_n,i − c_i/s_i
        rows.add(
            [(i, ONE, 1.0), (fcol(i, ni), par("inv_span", i), -1.0)], (par("centre_scaled", i), 1.0)
        )
    for m in range(nu):  # u = f_t (column-major over (k, 2))
        rows.add([(k + m, ONE, 1.0), (fcol(m % k, m // k), ONE, -1.0)])
    wg = [(par("wg", r), -1.0) for r in range(6)]
    rows.grasp_rows(fcol, k, mc, par("g"), rhs=wg)  # G f + w_g = 0
    rows.close()
    fn = [fcol(i, ni) for i in range(k)]
    rows.normal_bounds(fn, [par("lo", i) for i in range(k)], [par("hi", i) for i in range(k)])
    n = rows.contact_cones(fcol, k, mc, normal, off_f + nf, par("gamma"), par("mu"))
    p = [(i, i, ONE, 2.0) for i in range(k)]
    p += [(k + m, k + m, par("tan_weight"), 2.0) for m in range(nu)]
    return rows.program(n, Entries.of(p)), layout


def _values(g, wg, lo, hi, centre, mu, gamma, weight_n) -> dict[str, np.ndarray | float]:
    """The Parameter values :class:`CvxpyHoldProblem` assigns (name → value), computed once."""
    inv_span = 1.0 / np.maximum(hi - lo, 1e-6)
    return {
        "g": g,
        "wg": wg,
        "lo": lo,
        "hi": np.maximum(hi, lo),
        "inv_span": inv_span,
        "centre_scaled": centre * inv_span,
        "mu": mu,
        "gamma": gamma,
        "tan_weight": 1e-2 / max(weight_n, 1e-9) ** 2,
    }


class HoldProblem:
    """Reusable gravity-hold SOCP for ``k`` contacts of one contact model (see module docs).

    ``solve(g (6, k·m_c), wg (6,), lo (k,), hi (k,), centre (k,), mu (k,), gamma (k,),
    weight_n)`` returns ``(status, forces (k, m_c) or None)`` with cvxpy's status names, or
    ``("solver-error", None)``; forces in contact frames [N, N·m].
    """

    def __init__(self, k: int, model: str):
        self.k, self.mc = k, contact_dim(model)
        self.program, self.layout = hold_program(k, model)

    def parameter_vector(self, g, wg, lo, hi, centre, mu, gamma, weight_n) -> np.ndarray:
        """The parameter vector (validated as cvxpy validates Parameter values)."""
        return self.layout.vector(_values(g, wg, lo, hi, centre, mu, gamma, weight_n))

    def solve(self, g, wg, lo, hi, centre, mu, gamma, weight_n):
        values = self.parameter_vector(g, wg, lo, hi, centre, mu, gamma, weight_n)
        status, x = self.program.solve(values)
        if status == SOLVER_ERROR:  # cvxpy raises SolverError: the callers' "solver-error"
            return "solver-error", None
        if status in ("optimal", "optimal_inaccurate") and x is not None:
            off = self.k + (2 * self.k if self.mc > 1 else 0)
            f = x[off : off + self.k * self.mc].reshape((self.k, self.mc), order="F")
            return status, np.array(f)
        return status, None


class CvxpyHoldProblem:
    """The same SOCP stated in cvxpy (DPP Parameters, solved by Clarabel through cvxpy): the
    reference :class:`HoldProblem` reproduces."""

    def __init__(self, k: int, model: str):
        import cvxpy as cp

        mc = contact_dim(model)
        self.k, self.mc = k, mc
        ni = normal_index(model)
        self.g = cp.Parameter((6, k * mc))
        self.wg = cp.Parameter(6)
        self.lo = cp.Parameter(k)
        self.hi = cp.Parameter(k)
        self.centre_scaled = cp.Parameter(k)  # centre / span (keeps the problem DPP)
        self.inv_span = cp.Parameter(k, nonneg=True)
        self.mu = cp.Parameter(k, nonneg=True)
        self.gamma = cp.Parameter(k, nonneg=True)
        self.tan_weight = cp.Parameter(nonneg=True)
        self.f = cp.Variable((k, mc))
        fn = self.f[:, ni]
        cons = [
            self.g @ cp.reshape(self.f, (k * mc,), order="C") + self.wg == 0,
            fn >= self.lo,
            fn <= self.hi,
        ]
        obj = cp.sum_squares(cp.multiply(self.inv_span, fn) - self.centre_scaled)
        if mc > 1:
            cons.append(cp.SOC(cp.multiply(self.mu, fn), self.f[:, 0:2].T, axis=0))
            obj = obj + self.tan_weight * cp.sum_squares(self.f[:, 0:2])
        if mc == 4:
            cons.append(cp.abs(self.f[:, 3]) <= cp.multiply(self.gamma, fn))
        self.problem = cp.Problem(cp.Minimize(obj), cons)

    def set_values(self, g, wg, lo, hi, centre, mu, gamma, weight_n) -> None:
        """Assign the Parameters (as :meth:`solve` does)."""
        for name, value in _values(g, wg, lo, hi, centre, mu, gamma, weight_n).items():
            getattr(self, name).value = value

    def solve(self, g, wg, lo, hi, centre, mu, gamma, weight_n):
        import cvxpy as cp

        self.set_values(g, wg, lo, hi, centre, mu, gamma, weight_n)
        try:
            with warnings.catch_warnings():  # inaccurate solutions are verified by the caller
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver="CLARABEL")
        except cp.error.SolverError:
            return "solver-error", None
        if self.problem.status in ("optimal", "optimal_inaccurate") and self.f.value is not None:
            return self.problem.status, np.array(self.f.value)
        return self.problem.status, None


__all__ = ["CvxpyHoldProblem", "HoldProblem", "hold_program"]
