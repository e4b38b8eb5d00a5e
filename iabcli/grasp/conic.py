"""Small conic programs handed to Clarabel directly, in exactly the form cvxpy hands them over.

The exact tests re-solve a few small DPP problems thousands of times; for them cvxpy's per-solve
work (parameter validation, scipy sparse products, unpacking the solution) costs several times
what Clarabel itself does. A :class:`ConicProgram` keeps the fixed sparsity of ``P`` and ``A``
and, for every stored entry, the one parameter value it is (times ``±1`` or ``2``, as cvxpy's
canonicalisation maps it); each solve only gathers the values. What reaches Clarabel is what
cvxpy's CLARABEL interface (``cvxpy/reductions/solvers/conic_solvers/clarabel_conif.py``, cvxpy
1.9) passes — so the solutions are bit-identical to solving the cvxpy problem:

- ``min ½ xᵀPx + qᵀx  s.t.  A x + s = b,  s ∈ K`` with cvxpy's variable order (its auxiliary
  variables included), its constraint rows and signs, ``A`` and ``P`` (upper triangle) in
  canonical CSC, explicit zeros kept (the pattern does not depend on the values);
- the cones in cvxpy's order: one zero cone, one nonnegative cone, the second-order cones;
- Clarabel's default settings with ``verbose`` off;
- one solver per problem, re-used through ``update`` while Clarabel allows data updates (it
  keeps the first solve's equilibration, so results depend on the first data, as with cvxpy);
- cvxpy's names for Clarabel's statuses (:data:`STATUS_MAP`);
- cvxpy's refusals: Parameter values (:func:`check_values`, :class:`Layout`) and data with a
  NaN, or an infinity outside ``b`` (:meth:`ConicProgram.data`).

Each stored value is computed as ``-(0 + c·p)`` (``A``) or ``0 + c·p`` (``b``, ``P``), the sum a
scipy sparse matrix–vector product forms, so even the signs of zeros agree.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..geometry.arrays import FloatArray, IntArray

#: cvxpy's status for each Clarabel status (``CLARABEL.STATUS_MAP`` of cvxpy 1.9); anything else
#: is a solver error.
STATUS_MAP: dict[str, str] = {
    "Solved": "optimal",
    "PrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostSolved": "optimal_inaccurate",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
    "NumericalError": "solver_error",
    "InsufficientProgress": "solver_error",
    "Unsolved": "solver_error",
}
#: Statuses that come with a primal solution (cvxpy's ``SOLUTION_PRESENT``).
SOLUTION_PRESENT = frozenset({"optimal", "optimal_inaccurate", "user_limit"})
SOLVER_ERROR = "solver_error"
#: The message of the ``SolverError`` cvxpy raises for :data:`SOLVER_ERROR`.
SOLVER_ERROR_MESSAGE = (
    "Solver 'CLARABEL' failed. Try another solver, or solve with verbose=True for more information."
)

#: cvxpy accepts a nonnegative Parameter value this far below zero (``GENERAL_PROJECTION_TOL``).
NONNEG_TOL = 1e-10

#: Parameter-vector slots every layout has: the constant 1 and a structural 0.
ONE, ZERO = 0, 1


def check_values(values: FloatArray, nonneg: slice) -> None:
    """Raise ``ValueError`` where cvxpy would refuse the Parameter values: a NaN anywhere, or a
    value below ``-NONNEG_TOL`` in the ``nonneg`` slots."""
    seg = values[nonneg]
    if np.isnan(values).any() or (seg.size and seg.min() < -NONNEG_TOL):
        raise ValueError("Parameter value must be real (and nonnegative where declared so).")


@dataclass(frozen=True)
class Entries:
    """Stored entries of a sparse matrix as triplets: row, column, source slot, coefficient.

    The value of an entry is ``coefficient · values[source]`` (``values``: the program's parameter
    vector, :data:`ONE` and :data:`ZERO` included).
    """

    rows: IntArray
    cols: IntArray
    src: IntArray
    coef: FloatArray

    @staticmethod
    def of(triplets: list[tuple[int, int, int, float]]) -> Entries:
        """Entries from a list of ``(row, col, src, coef)``."""
        arr = np.array(triplets, dtype=float).reshape(-1, 4)
        i = arr[:, :3].astype(np.int64)
        return Entries(i[:, 0], i[:, 1], i[:, 2], arr[:, 3])


def _csc(e: Entries, shape: tuple[int, int]) -> tuple[IntArray, IntArray, IntArray, FloatArray]:
    """Canonical CSC order (columns, then rows ascending) of ``e``: indptr, indices, src, coef."""
    order = np.lexsort((e.rows, e.cols))
    cols = e.cols[order]
    if np.any((np.diff(cols) == 0) & (np.diff(e.rows[order]) == 0)):
        raise ValueError("duplicate matrix entry")
    indptr = np.zeros(shape[1] + 1, dtype=np.int64)
    np.add.at(indptr, cols + 1, 1)
    return np.cumsum(indptr), e.rows[order], e.src[order], e.coef[order]


def _dense(size: int, entries: list[tuple[int, int, float]]) -> tuple[IntArray, FloatArray]:
    """Source slots and coefficients of a dense vector (:data:`ZERO` where no entry is)."""
    src = np.full(size, ZERO, dtype=np.int64)
    coef = np.ones(size)
    for i, s, c in entries:
        src[i], coef[i] = s, c
    return src, coef


class Layout:
    """The parameter vector of a program: :data:`ONE`, :data:`ZERO`, then one slot range per
    named value, in the given order (arrays flattened column-major, as cvxpy stores them).

    Parameters
    ----------
    shapes : dict of name → shape
        The values' shapes, in slot order.
    nonneg : tuple of str
        Names declared nonnegative (consecutive in ``shapes``).
    constant : tuple of str
        Names of constants (leading in ``shapes``): fixed by :meth:`set_constant`, not checked
        as Parameter values are.
    """

    def __init__(
        self,
        shapes: dict[str, tuple[int, ...]],
        nonneg: tuple[str, ...] = (),
        constant: tuple[str, ...] = (),
    ) -> None:
        names = list(shapes)
        if list(constant) != names[: len(constant)]:
            raise ValueError("constants must lead the layout")
        self.shapes = shapes
        self.slots: dict[str, slice] = {}
        start = 2  # after ONE and ZERO
        for name, shape in shapes.items():
            size = int(np.prod(shape, dtype=np.int64))
            self.slots[name] = slice(start, start + size)
            start += size
        self.size = start
        self.base = np.zeros(start)
        self.base[ONE] = 1.0
        # the Parameters' range (what cvxpy validates), and the nonnegative ones within it
        first = self.slots[names[len(constant)]].start if len(constant) < len(names) else start
        self._checked = slice(first, start)
        lo = self.slots[nonneg[0]].start if nonneg else first
        hi = self.slots[nonneg[-1]].stop if nonneg else first
        if nonneg and hi - lo != sum(self.slots[m].stop - self.slots[m].start for m in nonneg):
            raise ValueError("nonnegative values must be consecutive")
        self._nonneg = slice(lo - first, hi - first)

    def slot(self, name: str, i: int = 0) -> int:
        """The slot of entry ``i`` (flat, column-major) of ``name``."""
        return int(self.slots[name].start) + i

    def set_constant(self, name: str, value: ArrayLike) -> None:
        """Fix a constant's entries in :attr:`base`."""
        self.base[self.slots[name]] = np.asarray(value, dtype=float).reshape(-1, order="F")

    def vector(self, values: Mapping[str, ArrayLike]) -> FloatArray:
        """The parameter vector for ``values`` (name → value; the others as in :attr:`base`),
        validated as cvxpy validates Parameter values (shape, NaN, sign)."""
        out = self.base.copy()
        for name, value in values.items():
            arr = np.asarray(value, dtype=float)
            if arr.shape != self.shapes[name]:
                raise ValueError(f"Invalid dimensions {arr.shape} for Parameter value.")
            out[self.slots[name]] = arr.reshape(-1, order="F")
        check_values(out[self._checked], self._nonneg)
        return out


#: One term of a row: (column, source slot, coefficient).
Term = tuple[int, int, float]


class Rows:
    """Builder of a program's rows in cvxpy's order (zero cone, nonnegative cone, SOCs).

    ``add(terms, rhs)`` appends the row ``s = Σ coef·values[src]·x[col] + rhs``; the ``size``
    attributes count the rows of each cone as :meth:`close` marks them.
    """

    def __init__(self) -> None:
        self.a: list[tuple[int, int, int, float]] = []
        self.b: list[tuple[int, int, float]] = []
        self.row = 0
        self.marks: list[int] = []
        self.soc: list[int] = []

    def add(self, terms: list[Term], rhs: tuple[int, float] | None = None) -> None:
        """Append one row."""
        self.a += [(self.row, col, src, coef) for col, src, coef in terms]
        if rhs is not None:
            self.b.append((self.row, rhs[0], rhs[1]))
        self.row += 1

    def close(self) -> None:
        """End the zero-cone rows (first call), then the nonnegative ones (second call)."""
        self.marks.append(self.row)

    def grasp_rows(
        self,
        fcol: Callable[[int, int], int],
        k: int,
        mc: int,
        g_start: int,
        extra: list[list[Term]] | None = None,
        rhs: list[tuple[int, float]] | None = None,
        constant: FloatArray | None = None,
    ) -> None:
        """The six rows ``−G f (+ extra_r) (+ rhs_r)`` of an equilibrium ``G f + … = 0``.

        ``G`` (6, k·m_c) multiplies the row-major flattening of ``f`` (column ``fcol(i, j)``);
        its entries sit column-major at ``g_start``. A ``constant`` ``G`` (not a Parameter)
        stores only its nonzero entries, as cvxpy does.
        """
        for r in range(6):
            terms = list(extra[r]) if extra else []
            for i in range(k):
                for j in range(mc):
                    if constant is None or constant[r, i * mc + j] != 0.0:
                        terms.append((fcol(i, j), g_start + r + 6 * (i * mc + j), -1.0))
            self.add(terms, rhs[r] if rhs else None)

    def normal_bounds(self, normal: list[int], lo: list[int], hi: list[int]) -> None:
        """``lo_i ≤ f_n,i ≤ hi_i`` as cvxpy writes it: every ``f_n − lo ≥ 0``, then every
        ``hi − f_n ≥ 0`` (``normal``: columns of ``f_n``; ``lo``, ``hi``: slots)."""
        for col, src in zip(normal, lo, strict=True):
            self.add([(col, ONE, 1.0)], (src, -1.0))
        for col, src in zip(normal, hi, strict=True):
            self.add([(col, ONE, -1.0)], (src, 1.0))

    def friction_cones(
        self,
        normal: list[list[tuple[int, float]]],
        tangent: list[tuple[int, int]],
        mu: list[int],
    ) -> None:
        """The SOCs ``(μ_i·normal_i, f_x,i, f_y,i)`` of the frictional contact models
        (``normal_i``: (column, coefficient) terms; ``mu``: slots of ``μ_i``)."""
        for terms, (cx, cy), src in zip(normal, tangent, mu, strict=True):
            self.add([(col, src, coef) for col, coef in terms])
            self.add([(cx, ONE, 1.0)])
            self.add([(cy, ONE, 1.0)])
            self.soc.append(3)

    def torsion_bounds(
        self,
        normal: list[list[tuple[int, float]]],
        moment: list[int],
        aux: list[int],
        gamma: list[int],
    ) -> None:
        """cvxpy's rows of ``|m_n,i| ≤ γ_i·normal_i`` (soft finger), with the auxiliary
        ``a_i ≥ |m_n,i|``: ``a − m_n ≥ 0``, ``a + m_n ≥ 0``, ``γ·normal − a ≥ 0``."""
        for sign in (-1.0, 1.0):
            for m, ai in zip(moment, aux, strict=True):
                self.add([(m, ONE, sign), (ai, ONE, 1.0)])
        for terms, ai, src in zip(normal, aux, gamma, strict=True):
            self.add([(col, src, coef) for col, coef in terms] + [(ai, ONE, -1.0)])

    def contact_cones(
        self,
        fcol: Callable[[int, int], int],
        k: int,
        mc: int,
        normal: list[list[tuple[int, float]]],
        aux: int,
        gamma: int,
        mu: int,
    ) -> int:
        """The contact programs' last rows: the torsion bounds (soft finger, auxiliaries at
        columns ``aux + i``), the end of the nonnegative cone, the friction cones (``m_c > 1``).

        ``normal``: (column, coefficient) terms of each contact's cone axis; ``gamma``, ``mu``:
        the first of the ``k`` consecutive slots of ``γ_i``, ``μ_i``. Returns the number of
        variables (cvxpy's auxiliaries come last).
        """
        if mc == 4:
            moment = [fcol(i, 3) for i in range(k)]
            gammas = [gamma + i for i in range(k)]
            self.torsion_bounds(normal, moment, [aux + i for i in range(k)], gammas)
        self.close()
        if mc > 1:
            tangent = [(fcol(i, 0), fcol(i, 1)) for i in range(k)]
            self.friction_cones(normal, tangent, [mu + i for i in range(k)])
        return aux + (k if mc == 4 else 0)

    def program(
        self, n: int, p: Entries | None = None, q: list[tuple[int, int, float]] | None = None
    ) -> ConicProgram:
        """The program of these rows (``P = 0`` unless given)."""
        zero, nonneg = self.marks[0], self.marks[1] - self.marks[0]
        return ConicProgram(
            n, Entries.of(self.a), self.b, p or Entries.of([]), zero, nonneg, self.soc, q
        )


class ConicProgram:
    """A Clarabel problem of fixed structure whose data are gathered from a parameter vector.

    Parameters
    ----------
    n : int
        Number of variables.
    a : Entries
        Entries of cvxpy's ``A`` before its sign flip (``s = A x + b`` in the cone).
    b : list of (row, src, coef)
        Nonzero-structure entries of ``b`` (the others are 0).
    p : Entries
        Entries of the upper triangle of ``P``.
    zero, nonneg : int
        Sizes of the zero and nonnegative cones (rows in that order, then the SOCs).
    soc : list of int
        Sizes of the second-order cones.
    q : list of (index, src, coef), optional
        Nonzero-structure entries of ``q`` (default: ``q = 0``).
    """

    def __init__(
        self,
        n: int,
        a: Entries,
        b: list[tuple[int, int, float]],
        p: Entries,
        zero: int,
        nonneg: int,
        soc: list[int],
        q: list[tuple[int, int, float]] | None = None,
    ) -> None:
        m = zero + nonneg + sum(soc)
        self.n, self.m = n, m
        self.dims = (zero, nonneg, tuple(soc))
        self._a_ptr, self._a_idx, self._a_src, self._a_coef = _csc(a, (m, n))
        self._p_ptr, self._p_idx, self._p_src, self._p_coef = _csc(p, (n, n))
        self._b_src, self._b_coef = _dense(m, b)
        self._q_src, self._q_coef = _dense(n, q or [])
        self._solver: Any = None

    def data(self, values: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The stored values of ``P`` and ``A`` and the vectors ``q``, ``b`` for ``values``."""
        a = self._a_coef * values[self._a_src]
        a += 0.0
        np.negative(a, out=a)
        b = self._b_coef * values[self._b_src]
        b += 0.0
        p = self._p_coef * values[self._p_src]
        p += 0.0
        q = self._q_coef * values[self._q_src]
        q += 0.0
        # cvxpy validates the data it hands over (solving_chain._validate_problem_data): P, q
        # and A finite, b free of NaN (an infinite bound is allowed)
        if not (np.isfinite(a).all() and np.isfinite(p).all() and np.isfinite(q).all()):
            raise ValueError(
                "Problem data contains NaN or Inf. Check your parameter values and constants."
            )
        if np.isnan(b).any():
            raise ValueError(
                "Problem data contains NaN. Check your parameter values and constants."
            )
        return p, q, a, b

    def matrices(self, values: FloatArray) -> tuple[Any, FloatArray, Any, FloatArray]:
        """``P``, ``q``, ``A``, ``b`` as Clarabel receives them (scipy CSC arrays)."""
        import scipy.sparse as sp

        p, q, a, b = self.data(values)
        pm = sp.csc_array((p, self._p_idx, self._p_ptr), shape=(self.n, self.n))
        am = sp.csc_array((a, self._a_idx, self._a_ptr), shape=(self.m, self.n))
        return pm, q, am, b

    def _new_solver(self, values: FloatArray) -> Any:
        import clarabel

        zero, nonneg, soc = self.dims
        cones: list[Any] = []
        if zero > 0:
            cones.append(clarabel.ZeroConeT(zero))
        if nonneg > 0:
            cones.append(clarabel.NonnegativeConeT(nonneg))
        cones.extend(clarabel.SecondOrderConeT(d) for d in soc)
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        pm, q, am, b = self.matrices(values)
        return clarabel.DefaultSolver(pm, q, am, b, cones, settings)

    def solve(self, values: ArrayLike) -> tuple[str, FloatArray | None]:
        """Solve for the parameter vector ``values``; cvxpy's status and ``x`` (None unless a
        solution is present)."""
        vals = np.asarray(values, dtype=float)
        solver = self._solver
        if solver is not None and solver.is_data_update_allowed():
            settings = solver.get_settings()
            settings.verbose = False
            p, q, a, b = self.data(vals)
            try:  # the same update cvxpy makes (values only: the pattern is fixed)
                solver.update(P=p, q=q, A=a, b=b, settings=settings)
            except Exception:  # noqa: BLE001 — cvxpy then builds a new solver, so do we
                solver = None
        else:
            solver = None
        if solver is None:
            solver = self._solver = self._new_solver(vals)
        sol = solver.solve()
        status = STATUS_MAP.get(str(sol.status), SOLVER_ERROR)
        if status in SOLUTION_PRESENT:
            return status, np.asarray(sol.x, dtype=float)
        return status, None


__all__ = [
    "NONNEG_TOL",
    "ONE",
    "SOLUTION_PRESENT",
    "SOLVER_ERROR",
    "SOLVER_ERROR_MESSAGE",
    "STATUS_MAP",
    "ZERO",
    "ConicProgram",
    "Entries",
    "Layout",
    "Rows",
    "Term",
    "check_values",
]
