"""Force closure as a second-order cone program with a margin (paper eqs 32–33, 67).

Normalisation (docs/model/grasp.md, "Force closure"): with ``k`` contacts,

    maximise t  over  f ∈ R^{k·m_c}, t
    subject to  G f = 0,                         (f is an internal force, f ∈ 𝒩(G))
                Σ_i f_n,i = k,                   (mean normal force 1: fixes the scale)
                f_n,i − t ≥ 0,
                ‖(f_x,i, f_y,i)‖ ≤ μ (f_n,i − t)     (frictional models)
                |m_n,i| ≤ γ_i (f_n,i − t)            (soft finger)
                t ≥ −1.

``t`` is dimensionless (a fraction of the mean normal force): every contact could lose the normal
force ``t`` and keep its tangential load inside its cone. The grasp is force closure iff
rank G = 6 and ``t > 0`` (the internal force lies strictly inside all cones).
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from ..geometry.arrays import BoolArray, FloatArray, IntArray
from .conic import ONE, SOLVER_ERROR, SOLVER_ERROR_MESSAGE, ConicProgram, Layout, Rows
from .matrix import check_model, contact_dim, grasp_rank, normal_index

#: Margins at or below this count as "on the cone boundary" (not closure).
CLOSURE_TOL = 1e-7


@dataclass(frozen=True)
class ClosureResult:
    """Outcome of the force-closure test.

    Attributes
    ----------
    force_closure : bool
    margin : float
        Optimal ``t`` (dimensionless, see module docs); ``-inf`` when no internal force with a
        positive mean normal force exists (``status`` says why), ``nan`` if not solved.
    rank_g : int
    internal_force : ndarray, shape (k·m_c,)
        The maximising internal force (contact frames, mean normal force 1); zeros if none.
    status : str
        ``"rank-deficient"`` (SOCP skipped), or the solver status (``"optimal"``,
        ``"infeasible"``, …).
    """

    force_closure: bool
    margin: float
    rank_g: int
    internal_force: FloatArray
    status: str


def closure_program(n: int, model: str) -> tuple[ConicProgram, Layout]:
    """The conic data cvxpy 1.9 builds for the closure SOCP of :class:`ClosureProblem` (see
    :mod:`.conic`), and the parameter-vector layout of ``g`` (column-major), ``mu``, ``gamma``.

    Variables ``x = (t, f (column-major), a)`` (``a_i ≥ |m_n,i|``, soft finger); rows
    ``−G f = 0``, ``n − Σ f_n = 0``; ``f_n,i − t ≥ 0``, ``t + 1 ≥ 0``, the torsion bounds on
    ``f_n − t``; the SOCs ``(μ_i (f_n,i − t), f_x,i, f_y,i)``; ``q = −e_t``.
    """
    mc, ni = contact_dim(model), normal_index(model)
    layout = Layout({"g": (6, n * mc), "mu": (n,), "gamma": (n,)}, nonneg=("mu", "gamma"))
    par = layout.slot

    def fcol(i: int, j: int) -> int:  # cvxpy stores the (n, mc) variable column-major
        return 1 + i + n * j

    rows = Rows()
    rows.grasp_rows(fcol, n, mc, par("g"))  # G f = 0
    rows.add([(fcol(i, ni), ONE, -1.0) for i in range(n)], (ONE, float(n)))
    rows.close()
    for i in range(n):
        rows.add([(0, ONE, -1.0), (fcol(i, ni), ONE, 1.0)])
    rows.add([(0, ONE, 1.0)], (ONE, 1.0))
    normal = [[(fcol(i, ni), 1.0), (0, -1.0)] for i in range(n)]
    nvar = rows.contact_cones(fcol, n, mc, normal, 1 + n * mc, par("gamma"), par("mu"))
    return rows.program(nvar, q=[(0, ONE, -1.0)]), layout


class ClosureProblem:
    """Reusable SOCP for the closure margin of ``n_contacts`` contacts of one model.

    Stated in cvxpy with :class:`cvxpy.Parameter` s for ``G``, ``μ`` and ``γ`` (DPP). With
    Clarabel (the default) the conic data cvxpy would build are gathered directly
    (:func:`closure_program`, :mod:`.conic`: bit-identical results without cvxpy's per-solve
    cost) — synthesis calls :meth:`solve` many times; ``via_cvxpy=True`` or another solver solves
    the cvxpy statement.

    Parameters
    ----------
    n_contacts : int
    model : str
        Contact model.
    solver : str
        cvxpy solver name (default CLARABEL).
    via_cvxpy : bool
        Solve through cvxpy even with Clarabel (the reference of the direct path).
    """

    def __init__(
        self, n_contacts: int, model: str, solver: str = "CLARABEL", via_cvxpy: bool = False
    ) -> None:
        self.model = check_model(model)
        self.n = int(n_contacts)
        self.mc = contact_dim(model)
        self.solver = solver
        self.direct = solver == "CLARABEL" and not via_cvxpy
        if self.direct:
            self.program, self.layout = closure_program(self.n, model)
        else:
            self._build_cvxpy()

    def _build_cvxpy(self) -> None:
        n, mc = self.n, self.mc
        self.g = cp.Parameter((6, n * mc), name="G")
        self.mu = cp.Parameter(n, nonneg=True, name="mu")
        self.gamma = cp.Parameter(n, nonneg=True, name="gamma")
        self.f = cp.Variable((n, mc), name="f")
        self.t = cp.Variable(name="t")
        fn = self.f[:, self.model.normal_index]
        cons = [
            self.g @ cp.reshape(self.f, (n * mc,), order="C") == 0,
            cp.sum(fn) == n,
            fn - self.t >= 0,
            self.t >= -1,
        ]
        if mc > 1:
            cons.append(cp.SOC(cp.multiply(self.mu, fn - self.t), self.f[:, 0:2].T, axis=0))
        if mc == 4:
            cons.append(cp.abs(self.f[:, 3]) <= cp.multiply(self.gamma, fn - self.t))
        self.problem = cp.Problem(cp.Maximize(self.t), cons)

    def _solve_direct(
        self, g: FloatArray, mu: FloatArray, gamma: FloatArray
    ) -> tuple[str, float, FloatArray | None]:
        """Status, ``t`` and ``f`` (n·m_c,) from the direct conic program."""
        status, x = self.program.solve(self.layout.vector({"g": g, "mu": mu, "gamma": gamma}))
        if status == SOLVER_ERROR:  # cvxpy raises: reported, not raised, in cvxpy's words
            status = f"solver-error: {SOLVER_ERROR_MESSAGE}"
        if x is None:
            return status, float("nan"), None
        f = x[1 : 1 + self.n * self.mc].reshape((self.n, self.mc), order="F")
        return status, float(x[0]), np.asarray(f).reshape(-1)

    def _solve_cvxpy(
        self, g: FloatArray, mu: FloatArray, gamma: FloatArray
    ) -> tuple[str, float, FloatArray | None]:
        self.g.value = g
        self.mu.value = mu
        self.gamma.value = gamma
        try:
            self.problem.solve(solver=self.solver)
        except cp.error.SolverError as exc:
            return f"solver-error: {exc}", float("nan"), None
        status = str(self.problem.status)
        if status in ("optimal", "optimal_inaccurate"):
            return status, float(self.t.value), np.asarray(self.f.value).reshape(-1)
        return status, float("nan"), None

    def solve(
        self,
        g: ArrayLike,
        mu: ArrayLike,
        gamma_m: ArrayLike | None = None,
        length_m: float | None = None,
    ) -> ClosureResult:
        """Force-closure test of one grasp.

        Parameters
        ----------
        g : ndarray, shape (6, n·m_c)
            Grasp matrix.
        mu : float or ndarray, shape (n,)
            Coulomb friction coefficient(s).
        gamma_m : float or ndarray, shape (n,), optional
            Torsional friction lengths [m] (soft finger); required for that model.
        length_m : float, optional
            Characteristic length for the rank test; from the moment arms of ``G`` if omitted.

        Returns
        -------
        ClosureResult
        """
        gf = np.asarray(g, dtype=float)
        if length_m is None:
            length_m = _length_from_g(gf, self.mc)
        rank = int(grasp_rank(gf, length_m))
        if rank < 6:
            return ClosureResult(
                False, float("nan"), rank, np.zeros(self.n * self.mc), "rank-deficient"
            )
        mu_v = np.broadcast_to(np.asarray(mu, dtype=float), (self.n,)).copy()
        gam = 0.0 if gamma_m is None else gamma_m
        if self.mc == 4 and gamma_m is None:
            raise ValueError("soft-finger closure needs gamma_m")
        gam_v = np.broadcast_to(np.asarray(gam, dtype=float), (self.n,)).copy()
        solve = self._solve_direct if self.direct else self._solve_cvxpy
        status, t, f = solve(gf, mu_v, gam_v)
        if f is not None and status in ("optimal", "optimal_inaccurate"):
            return ClosureResult(t > CLOSURE_TOL, t, rank, f, status)
        if status.startswith("solver-error"):
            return ClosureResult(False, float("nan"), rank, np.zeros(self.n * self.mc), status)
        return ClosureResult(False, float("-inf"), rank, np.zeros(self.n * self.mc), status)


def _length_from_g(g: FloatArray, mc: int) -> float:
    # Only a scale for the rank test: the RMS moment arm of the force columns of G.
    force_cols = [j for j in range(g.shape[1]) if mc != 4 or j % 4 != 3]
    num = np.sum(g[3:, force_cols] ** 2)
    den = np.sum(g[:3, force_cols] ** 2)
    arm = float(np.sqrt(num / den)) if den > 0 else 0.0
    return arm if arm > 0 else 1.0


def _per_layout(value: ArrayLike, n_lay: int, n: int) -> FloatArray:
    a = np.asarray(value, dtype=float)
    if a.ndim < 2:
        a = np.broadcast_to(a, (n,))
    return np.broadcast_to(a, (n_lay, n))


def force_closure(
    g: FloatArray,
    model: str,
    mu: ArrayLike,
    gamma_m: ArrayLike | None = None,
    length_m: float | None = None,
    solver: str = "CLARABEL",
) -> ClosureResult:
    """One-shot force-closure test (builds a :class:`ClosureProblem`).

    Parameters
    ----------
    g : ndarray, shape (6, n·m_c)
    model : str
    mu : float or ndarray (n,)
    gamma_m : float or ndarray (n,), optional
        Torsional friction length [m]; γ = 2μc/3 for a uniformly loaded patch of radius c.
    length_m : float, optional
        Characteristic length [m] for the rank test.

    Returns
    -------
    ClosureResult
    """
    mc = contact_dim(model)
    n = g.shape[1] // mc
    return ClosureProblem(n, model, solver).solve(g, mu, gamma_m, length_m)


@dataclass(frozen=True)
class ClosureScreen:
    """Batched closure screening of ``L`` layouts.

    Attributes
    ----------
    rank_g : ndarray of int, shape (L,)
    force_closure : ndarray of bool, shape (L,)
    margin : ndarray, shape (L,)
        ``nan`` where the SOCP was skipped (rank < 6).
    """

    rank_g: IntArray
    force_closure: BoolArray
    margin: FloatArray


def screen_closure(
    g: ArrayLike,
    model: str,
    mu: ArrayLike,
    gamma_m: ArrayLike | None = None,
    length_m: ArrayLike | None = None,
    problem: ClosureProblem | None = None,
) -> ClosureScreen:
    """Closure of many layouts: a batched numpy rank test, then the SOCP only where rank G = 6.

    Parameters
    ----------
    g : ndarray, shape (L, 6, n·m_c)
    model, mu, gamma_m
        As :func:`force_closure`; ``mu`` / ``gamma_m`` may carry a leading ``L`` axis.
    length_m : ndarray, shape (L,), optional
    problem : ClosureProblem, optional
        Re-used if given (must match ``n`` and ``model``).

    Returns
    -------
    ClosureScreen
    """
    gs = np.asarray(g, dtype=float)
    n_lay = gs.shape[0]
    mc = contact_dim(model)
    n = gs.shape[2] // mc
    if length_m is None:
        length_m = np.array([_length_from_g(gi, mc) for gi in gs])
    lengths = np.broadcast_to(np.asarray(length_m, dtype=float), (n_lay,))
    ranks = grasp_rank(gs, lengths)
    prob = problem or ClosureProblem(n, model)
    mu_b = _per_layout(mu, n_lay, n)
    gam_b = _per_layout(0.0 if gamma_m is None else gamma_m, n_lay, n)
    fc = np.zeros(n_lay, dtype=bool)
    margin = np.full(n_lay, np.nan)
    for k in np.flatnonzero(ranks == 6):
        r = prob.solve(gs[k], mu_b[k], gam_b[k], float(lengths[k]))
        fc[k], margin[k] = r.force_closure, r.margin
    return ClosureScreen(ranks, fc, margin)
