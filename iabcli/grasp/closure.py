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
from .matrix import check_model, contact_dim, grasp_rank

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


class ClosureProblem:
    """Reusable cvxpy SOCP for the closure margin of ``n_contacts`` contacts of one model.

    The problem is built once with :class:`cvxpy.Parameter` s for ``G``, ``μ`` and ``γ`` (it is
    DPP, so re-solving only re-canonicalises the data) — synthesis calls :meth:`solve` many times.

    Parameters
    ----------
    n_contacts : int
    model : str
        Contact model.
    solver : str
        cvxpy solver name (default CLARABEL).
    """

    def __init__(self, n_contacts: int, model: str, solver: str = "CLARABEL") -> None:
        self.model = check_model(model)
        self.n = int(n_contacts)
        self.mc = contact_dim(model)
        self.solver = solver
        n, mc = self.n, self.mc
        self.g = cp.Parameter((6, n * mc), name="G")
        self.mu = cp.Parameter(n, nonneg=True, name="mu")
        self.gamma = cp.Parameter(n, nonneg=True, name="gamma")
        self.f = cp.Variable((n, mc), name="f")
        self.t = cp.Variable(name="t")
        fn = self.f[:, 2] if mc > 1 else self.f[:, 0]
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
        self.g.value = gf
        self.mu.value = np.broadcast_to(np.asarray(mu, dtype=float), (self.n,)).copy()
        gam = 0.0 if gamma_m is None else gamma_m
        if self.mc == 4 and gamma_m is None:
            raise ValueError("soft-finger closure needs gamma_m")
        self.gamma.value = np.broadcast_to(np.asarray(gam, dtype=float), (self.n,)).copy()
        try:
            self.problem.solve(solver=self.solver)
        except cp.error.SolverError as exc:  # numerical trouble is reported, not raised
            return ClosureResult(
                False, float("nan"), rank, np.zeros(self.n * self.mc), f"solver-error: {exc}"
            )
        status = self.problem.status
        if status in ("optimal", "optimal_inaccurate"):
            t = float(self.t.value)
            f = np.asarray(self.f.value).reshape(-1)
            return ClosureResult(t > CLOSURE_TOL, t, rank, f, status)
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
