"""Generic batched numerics for the mechanics solvers (no physics here).

- :func:`rk4_step`, :func:`rk4_march` -- classic fixed-step 4th-order Runge--Kutta over a batch
  of independent initial-value problems, each member on its own grid, with a health check that
  retires members whose state leaves the admissible region.
- :func:`illinois_candidate`, :func:`illinois_update`, :func:`illinois` -- the Illinois variant of
  regula falsi on a batch of brackets (each member its own bracket, converged members retired).
- :func:`trapezoid_defects`, :func:`trapezoid_blocks`, :func:`lapack_band_zeros` (and its
  helpers), :func:`solve_banded_lapack`,
  :func:`damped_newton_banded` -- trapezoidal collocation of first-order systems and a damped
  Newton iteration on banded Jacobians (LAPACK ``gbsv``), batched.
- :func:`geometric_continuation` -- natural-parameter continuation with geometric steps, halved
  where the corrector fails, that reports a fold (limit point) when the step collapses.

Shapes: ``B`` is the batch size; states are tuples of arrays of shape ``(B,)`` (RK4, root
finding) or arrays ``(B, n, d)`` (collocation: ``n`` nodes, ``d`` components).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FloatArray",
    "damped_newton_banded",
    "geometric_continuation",
    "illinois",
    "illinois_candidate",
    "illinois_update",
    "lapack_band_blocks",
    "lapack_band_index",
    "lapack_band_matrix",
    "lapack_band_zeros",
    "rk4_march",
    "rk4_step",
    "solve_banded_lapack",
    "trapezoid_blocks",
    "trapezoid_defects",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
State = tuple[FloatArray, ...]
Rhs = Callable[[FloatArray, State], State]
S = TypeVar("S")


# ----------------------------------------------------------------------------------- RK4
def rk4_step(f: Rhs, x: FloatArray, h: FloatArray, y: State) -> State:
    """One classic RK4 step ``y(x) -> y(x + h)`` for a batch.

    Parameters
    ----------
    f
        Right-hand side ``f(x, y) -> dy/dx`` (tuples of arrays of one shape ``(B,)``).
    x, h : ndarray, shape (B,)
        Abscissa and step of each member.
    y
        State components, each shape ``(B,)``.

    Notes
    -----
    ``y + h/6 (k1 + 2 k2 + 2 k3 + k4)`` with the stages at ``x, x + h/2, x + h/2, x + h``
    (Hairer, Nørsett & Wanner, *Solving ODEs I*, Table 1.2); global error ``O(h^4)``.
    """
    return tuple(_rk4_stacked(f, x, h, np.array(y, dtype=float)))


def _rk4_stacked(f: Rhs, x: FloatArray, h: FloatArray, y: FloatArray) -> FloatArray:
    # rk4_step on the components stacked as rows of one array (d, B): each stage's update is
    # one array operation for all components instead of one per component, on the same
    # numbers; h/2, x + h/2 and h/6 are formed once (the same numbers as forming them per use)
    # (np.array of the equal-shape components: np.stack's result, without its Python overhead)
    hh = 0.5 * h
    xm = x + hh
    k1 = np.array(f(x, tuple(y)))
    k2 = np.array(f(xm, tuple(y + hh * k1)))
    k3 = np.array(f(xm, tuple(y + hh * k2)))
    k4 = np.array(f(x + h, tuple(y + h * k3)))
    out: FloatArray = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return out


def rk4_march(
    f: Rhs,
    y: State,
    x0: FloatArray,
    span: FloatArray,
    nodes: FloatArray,
    alive: BoolArray,
    *,
    healthy: Callable[[State], BoolArray],
    dead: Sequence[float | None],
    mask: BoolArray | None = None,
) -> tuple[State, BoolArray]:
    """March a batch with RK4 over ``x = x0 + span * nodes`` (``nodes`` rising from 0 to 1).

    Parameters
    ----------
    f
        Right-hand side (see :func:`rk4_step`).
    y
        Initial state, components of shape ``(B,)``.
    x0, span : ndarray, shape (B,)
        Start and length of each member's interval.
    nodes : ndarray, shape (n,)
        Normalised grid shared by the members.
    alive : ndarray of bool, shape (B,)
        Members still integrated; a member whose state fails ``healthy`` after a step is
        retired and its components set to ``dead`` (``None`` keeps the last value).
    mask : ndarray of bool, shape (B,), optional
        Members this march applies to (others are left unchanged); default all.

    Returns
    -------
    (y, alive)
        The end states and the updated ``alive`` mask.
    """
    sel = np.ones(alive.shape, dtype=bool) if mask is None else mask
    if len(dead) != len(y):
        raise ValueError(f"{len(dead)} dead values for {len(y)} state components")
    reset = [(i, d) for i, d in enumerate(dead) if d is not None]
    ys = np.array(y, dtype=float)  # components as rows (the same numbers; one operation each)
    for k in range(nodes.size - 1):
        xa = x0 + span * nodes[k]
        h = span * (nodes[k + 1] - nodes[k])
        upd = _rk4_stacked(f, xa, h, ys)
        ok = sel & alive
        ys = np.where(ok, upd, ys)
        alive = alive & ~(ok & ~healthy(tuple(ys)))
        for i, d in reset:
            ys[i] = np.where(alive, ys[i], d)
    return tuple(ys), alive


# ----------------------------------------------------------------------------------- root finding
def illinois_candidate(
    lo: FloatArray, hi: FloatArray, glo: FloatArray, ghi: FloatArray
) -> FloatArray:
    """The regula-falsi point of each bracket (its midpoint where the secant leaves it)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        cand = (lo * ghi - hi * glo) / (ghi - glo)
    inside = np.isfinite(cand) & (cand > np.minimum(lo, hi)) & (cand < np.maximum(lo, hi))
    out: FloatArray = np.where(inside, cand, 0.5 * (lo + hi))
    return out


def illinois_update(
    lo: FloatArray,
    hi: FloatArray,
    glo: FloatArray,
    ghi: FloatArray,
    side: FloatArray,
    x: FloatArray,
    g: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, BoolArray]:
    """Replace the bracket end whose residual has the sign of ``g(x)``.

    Returns ``(lo, hi, glo, ghi, side, replaced_hi)``. When the same end is replaced twice in a
    row the kept end's residual is halved (the Illinois modification: superlinear convergence
    instead of regula falsi's one-sided stagnation; Dowell & Jarratt 1971). ``side`` records the
    end replaced last (+1 ``hi``, -1 ``lo``, 0 none yet).
    """
    same_hi = np.sign(g) == np.sign(ghi)
    nhi = np.where(same_hi, x, hi)
    nghi = np.where(same_hi, g, ghi)
    nlo = np.where(same_hi, lo, x)
    nglo = np.where(same_hi, np.where(side == 1, glo * 0.5, glo), g)
    nghi = np.where(~same_hi & (side == -1), nghi * 0.5, nghi)
    return nlo, nhi, nglo, nghi, np.where(same_hi, 1.0, -1.0), same_hi


def illinois(
    fun: Callable[[FloatArray, NDArray[np.intp]], tuple[FloatArray, tuple[NDArray[Any], ...]]],
    lo: FloatArray,
    hi: FloatArray,
    glo: FloatArray,
    ghi: FloatArray,
    xtol: float,
    maxit: int = 80,
) -> tuple[FloatArray, tuple[NDArray[Any], ...]]:
    """Roots of a batch of bracketed scalar functions by the Illinois method.

    Parameters
    ----------
    fun
        ``fun(x, idx) -> (g, payload)``: residuals at ``x`` of the members ``idx`` and a tuple of
        arrays (shape ``(len(idx),)``) kept for each member's last evaluation.
    lo, hi, glo, ghi : ndarray, shape (B,)
        Brackets with residuals of opposite sign.
    xtol
        A member stops when its bracket is narrower than ``xtol * max(|x|, 1)`` or ``g = 0``.

    Returns
    -------
    (x, payload)
        Last iterate of each member and the payload of its evaluation (zeros where a member was
        never evaluated).
    """
    lo, hi, glo, ghi = (np.array(v, dtype=float) for v in (lo, hi, glo, ghi))
    n = lo.size
    u = 0.5 * (lo + hi)
    side = np.zeros(n)
    active = np.arange(n)
    last: list[NDArray[Any]] = []
    for _ in range(maxit):
        if not active.size:
            break
        a, b, ga, gb = lo[active], hi[active], glo[active], ghi[active]
        cand = illinois_candidate(a, b, ga, gb)
        g, payload = fun(cand, active)
        if not last:
            last = [np.zeros(n, dtype=np.asarray(v).dtype) for v in payload]
        for store, val in zip(last, payload, strict=True):
            store[active] = val
        u[active] = cand
        na, nb, nga, ngb, sd, _ = illinois_update(a, b, ga, gb, side[active], cand, g)
        lo[active], hi[active], glo[active], ghi[active], side[active] = na, nb, nga, ngb, sd
        done = (np.abs(nb - na) <= xtol * np.maximum(np.abs(cand), 1.0)) | (g == 0.0)
        active = active[~done]
    return u, tuple(last)


# ----------------------------------------------------------------------------------- collocation
def trapezoid_defects(y: FloatArray, fy: FloatArray, x: FloatArray) -> FloatArray:
    """Trapezoidal-rule collocation defects of ``y' = f`` on each member's mesh.

    Parameters
    ----------
    y, fy : ndarray, shape (B, n, d)
        Values and right-hand sides at the nodes.
    x : ndarray, shape (B, n)
        Nodes.

    Returns
    -------
    ndarray, shape (B, n - 1, d)
        ``y_{j+1} - y_j - h_j/2 (f_{j+1} + f_j)`` (second order; Ascher, Mattheij & Russell,
        *Numerical Solution of BVPs for ODEs*, sec. 5.1).
    """
    h = np.diff(x, axis=1)
    out: FloatArray = y[:, 1:] - y[:, :-1] - 0.5 * h[..., None] * (fy[:, 1:] + fy[:, :-1])
    return out


def trapezoid_blocks(
    h: FloatArray, jac: FloatArray, out: tuple[FloatArray, FloatArray] | None = None
) -> tuple[FloatArray, FloatArray]:
    """Jacobian blocks of :func:`trapezoid_defects` per interval.

    ``h`` shape ``(B, n - 1)``, ``jac = df/dy`` shape ``(B, n, d, d)``; returns the blocks
    ``(-I - h/2 J_j, I - h/2 J_{j+1})``, each ``(B, n - 1, d, d)``. With ``out`` (two writable
    arrays of that shape, e.g. :func:`lapack_band_blocks` views of zeroed storage) the blocks are
    written there as ``0 + value`` (what adding them into zeros stores) and ``out`` is returned.
    """
    eye = np.eye(jac.shape[-1])
    hh = 0.5 * h[..., None, None]
    if out is None:
        return -eye - hh * jac[:, :-1], eye - hh * jac[:, 1:]
    # 0 + (-I - P) is (0 - I) - P bit for bit: the only -0 of -I - P is -0 - (+0) off the
    # diagonal, which (0 - I) - P makes +0 as adding into zeros does (and I - P has no -0)
    # (formed contiguously, then copied: faster than writing a strided `out` operand directly)
    for dst, e, part in ((out[0], 0.0 - eye, jac[:, :-1]), (out[1], eye, jac[:, 1:])):
        vals = hh * part
        np.subtract(e, vals, out=vals)
        np.copyto(dst, vals)
    return out


def lapack_band_index(
    m: int, bands: tuple[int, int], rows: NDArray[np.intp], cols: NDArray[np.intp]
) -> NDArray[np.intp]:
    """Positions of matrix entries ``(rows, cols)`` (each within the band) in one member's LAPACK
    ``gbsv`` band storage of an ``m x m`` matrix, flattened in memory order (see
    :func:`lapack_band_zeros`)."""
    lower, upper = bands
    n_rows = 2 * lower + upper + 1
    r = lower + upper + np.asarray(rows) - np.asarray(cols)
    if np.any(r < lower) or np.any(r >= n_rows) or np.any(np.asarray(cols) >= m):
        raise ValueError(f"entries outside the band {bands} of an {m} x {m} matrix")
    out: NDArray[np.intp] = (np.asarray(cols) * n_rows + r).astype(np.intp)
    return out


def lapack_band_zeros(batch: int, m: int, bands: tuple[int, int]) -> FloatArray:
    """Zeroed LAPACK ``gbsv`` band storage of a batch of ``m x m`` matrices, flattened per
    member in memory order: shape ``(batch, m (2 lower + upper + 1))``.

    Entry ``a[i, j]`` of a member lives at position ``j (2 lower + upper + 1) + lower + upper +
    i - j`` (:func:`lapack_band_index`; fill it directly or through :func:`lapack_band_blocks`
    views, storing ``0.0 + v`` where adding into zeros is meant: it makes -0 +0);
    :func:`lapack_band_matrix` views it as matrices.
    """
    lower, upper = bands
    out: FloatArray = np.zeros((batch, m * (2 * lower + upper + 1)))
    return out


def lapack_band_matrix(flat: FloatArray, m: int, bands: tuple[int, int]) -> FloatArray:
    """The storage of :func:`lapack_band_zeros` as matrices ``(batch, 2 lower + upper + 1, m)``
    (a view): ``[b, lower + upper + i - j, j]`` is ``a[i, j]`` of member ``b``
    (``scipy.linalg.solve_banded`` storage shifted down by ``lower`` rows: the first ``lower``
    rows are the workspace of the factorisation's fill-in). Each member's matrix is
    Fortran-contiguous, so :func:`solve_banded_lapack` hands it to LAPACK without a copy."""
    lower, upper = bands
    n_rows = 2 * lower + upper + 1
    out: FloatArray = flat.reshape(flat.shape[0], m, n_rows).transpose(0, 2, 1)
    return out


def lapack_band_blocks(
    flat: FloatArray, m: int, bands: tuple[int, int], row0: int, col0: int, n: int, d: int
) -> FloatArray:
    """A writable view ``(batch, n, d, d)`` of ``n`` diagonal-stepping ``d x d`` blocks in
    :func:`lapack_band_zeros` storage: block ``j`` entry ``(i, k)`` is matrix entry
    ``(row0 + d j + i, col0 + d j + k)`` (collocation interval blocks).

    The storage position ``(col0 + d j + k) r + lower + upper + row0 - col0 + i - k`` (``r``
    rows of band storage) is linear in ``(j, i, k)``, so one strided view covers all blocks and
    one array operation fills them."""
    n_rows = 2 * bands[0] + bands[1] + 1
    if n < 1:
        return np.zeros((flat.shape[0], 0, d, d))
    first = _block_start(m, bands, row0, col0, n, d)
    item = flat.itemsize
    out: FloatArray = np.lib.stride_tricks.as_strided(
        flat[:, first:],
        shape=(flat.shape[0], n, d, d),
        strides=(flat.strides[0], d * n_rows * item, item, (n_rows - 1) * item),
        writeable=True,
    )
    return out


@lru_cache(maxsize=64)
def _block_start(m: int, bands: tuple[int, int], row0: int, col0: int, n: int, d: int) -> int:
    """Storage position of entry ``(row0, col0)`` of :func:`lapack_band_blocks`, after checking
    that the extreme entries (first and last block, both off-diagonal corners) are in the band."""
    j, e = d * (n - 1), d - 1
    rows = np.array([row0 + e, row0, row0 + j + e, row0 + j])
    cols = np.array([col0, col0 + e, col0 + j, col0 + j + e])
    if np.any(rows >= m) or np.any(rows < 0) or np.any(cols < 0):
        raise ValueError(f"blocks outside an {m} x {m} matrix")
    return int(lapack_band_index(m, bands, rows, cols)[0]) - e


def solve_banded_lapack(bands: tuple[int, int], ab: FloatArray, b: FloatArray) -> FloatArray:
    """Solve ``a x = b`` for one banded matrix in LAPACK ``gbsv`` storage (destroys ``ab``).

    Parameters
    ----------
    bands
        ``(lower, upper)`` bandwidths.
    ab : ndarray, shape (2 lower + upper + 1, m)
        The matrix as :func:`lapack_band_matrix` lays it out (rows ``0 .. lower - 1`` are
        workspace, their contents ignored); overwritten by its LU factors.
    b : ndarray, shape (m,)
        Right-hand side (not modified).

    Returns
    -------
    ndarray, shape (m,)

    Raises
    ------
    numpy.linalg.LinAlgError
        The matrix is exactly singular (``"singular matrix"``).
    ValueError
        Shapes that do not fit, or LAPACK reports an illegal argument.

    Notes
    -----
    The LAPACK routine ``dgbsv`` (partial pivoting; Anderson et al., *LAPACK Users' Guide*,
    sec. 2.4.2) that ``scipy.linalg.solve_banded(bands, ab[lower:], b, check_finite=False)`` calls
    for ``m > 1`` and ``bands != (1, 1)``, on the same numbers, so the solution is bit-identical
    to it; this skips that wrapper's per-call validation, array conversion and copy into the
    workspace layout, which cost more than the solve for the collocation's small systems.
    Those two special cases are handed to ``solve_banded`` itself (it uses other routines).
    """
    lower, upper = bands
    m = b.shape[0]
    if ab.ndim != 2 or b.ndim != 1 or ab.shape != (2 * lower + upper + 1, m):
        raise ValueError(
            f"banded storage of shape {ab.shape} does not fit bands {bands} and a right-hand "
            f"side of shape {b.shape}"
        )
    if m == 1 or lower == upper == 1:
        from scipy.linalg import solve_banded

        x0: FloatArray = solve_banded(bands, ab[lower:], b, check_finite=False)
        return x0
    from scipy.linalg.lapack import dgbsv

    _lu, _piv, x, info = dgbsv(lower, upper, ab, b, overwrite_ab=True, overwrite_b=False)
    if info > 0:
        raise np.linalg.LinAlgError("singular matrix")
    if info < 0:
        raise ValueError(f"illegal value in {-info}-th argument of internal gbsv")
    out: FloatArray = x
    return out


def _rows(state: tuple[NDArray[Any], ...], sel: BoolArray) -> tuple[NDArray[Any], ...]:
    """The rows ``sel`` (a mask) of every array of ``state`` (``state`` itself for all rows)."""
    if sel.all():
        return state
    return tuple(a[sel] for a in state)


def damped_newton_banded(
    residual: Callable[[FloatArray, NDArray[np.intp]], tuple[FloatArray, tuple[NDArray[Any], ...]]],
    jacobian: Callable[[FloatArray, NDArray[np.intp], tuple[NDArray[Any], ...]], FloatArray],
    z: FloatArray,
    bands: tuple[int, int],
    *,
    feasible: Callable[[FloatArray], BoolArray],
    tol: float,
    maxit: int,
    halvings: int = 12,
) -> tuple[FloatArray, FloatArray]:
    """Damped Newton on a batch of nonlinear systems with banded Jacobians.

    Parameters
    ----------
    residual
        ``residual(z, rows) -> (R, state)`` for the members ``rows`` (indices into the batch,
        shape ``(k,)``) at ``z`` (shape ``(k, m)``): ``R`` shape ``(k, m)`` and ``state`` a tuple
        of arrays with leading axis ``k`` (e.g. the right-hand sides at ``z``), handed, rows
        selected, to ``jacobian``.
    jacobian
        ``jacobian(z, rows, state) -> ab``: the Jacobians at ``z`` of the members ``rows`` in
        LAPACK band storage ``(k, 2 lower + upper + 1, m)`` (:func:`lapack_band_matrix`);
        overwritten by the solve. Neither callback may modify ``z`` (the line search starts
        from the array the Jacobian was formed at).
    z : ndarray, shape (B, m)
        Starting guesses.
    bands
        ``(lower, upper)`` bandwidths.
    feasible
        Mask ``(k,)`` of trial points allowed (e.g. positive stretches).
    tol
        Convergence when ``max |R| < tol``.

    Returns
    -------
    (z, norm)
        Final iterates and ``max |R|`` of each member.

    Notes
    -----
    Each step solves ``J dz = R`` (:func:`solve_banded_lapack`) and backtracks ``z - t dz`` with
    ``t`` halved (up to ``halvings`` times) until ``max |R|`` decreases at a feasible point;
    members that cannot improve stop. Singular or non-finite steps count as zero steps.

    The members are independent, and ``residual``, ``jacobian`` and ``feasible`` must treat
    each row on its own (elementwise array arithmetic): then evaluating only the rows still in
    play gives every member the iterates it would get in a whole-batch loop, bit for bit. So
    only unconverged members are evaluated, a trial point is not evaluated again once a member
    has accepted its step length, the residual of an accepted trial point is the new residual
    (not recomputed), the Jacobian is formed only for members that go on, and a member whose
    line search fails is retired at once (its next step would be the same one, failing again).
    """
    z = z.copy()
    b = z.shape[0]
    everyone = np.arange(b)
    R, state = residual(z, everyone)
    norm = np.max(np.abs(R), axis=1)
    go = ~(norm < tol)
    act = everyone[go]  # members still iterating
    state = _rows(state, go)
    for _ in range(maxit):
        if not act.size:
            break
        za, na = z[act], norm[act]
        ab = jacobian(za, act, state)
        k = act.size
        step = np.zeros((k, z.shape[1]))
        Ra = R[act]
        for i in range(k):
            try:
                step[i] = solve_banded_lapack(bands, ab[i], Ra[i])
            except (np.linalg.LinAlgError, ValueError):
                step[i] = np.nan
        step = np.where(np.isfinite(step), step, 0.0)
        t = np.ones(k)
        pend = np.arange(k)  # members whose line search goes on
        done_i: list[NDArray[np.intp]] = []
        done_z: list[FloatArray] = []
        done_R: list[FloatArray] = []
        done_n: list[FloatArray] = []
        done_s: list[tuple[NDArray[Any], ...]] = []
        for _ls in range(halvings):
            if pend.size == k:  # (the same numbers as indexing all rows)
                zt = za - t[:, None] * step
            else:
                zt = za[pend] - t[pend, None] * step[pend]
            with np.errstate(all="ignore"):
                Rn, st = residual(zt, act[pend])
            nn = np.max(np.abs(Rn), axis=1)
            ok = np.isfinite(nn) & (nn < na[pend]) & feasible(zt)
            if np.any(ok):
                done_i.append(pend[ok])
                done_z.append(zt[ok])
                done_R.append(Rn[ok])
                done_n.append(nn[ok])
                done_s.append(_rows(st, ok))
            pend = pend[~ok]
            if not pend.size:
                break
            t[pend] = 0.5 * t[pend]
        if not done_i:
            break
        if len(done_i) == 1:  # all accepted at one step length (rows already in order)
            rows = act[done_i[0]]
            z[rows], R[rows], norm[rows] = done_z[0], done_R[0], done_n[0]
            state = done_s[0]
        else:
            order = np.argsort(np.concatenate(done_i))
            rows = act[np.concatenate(done_i)[order]]
            z[rows] = np.concatenate(done_z)[order]
            R[rows] = np.concatenate(done_R)[order]
            norm[rows] = np.concatenate(done_n)[order]
            state = tuple(np.concatenate(parts)[order] for parts in zip(*done_s, strict=True))
        go = ~(norm[rows] < tol)
        act = rows[go]
        state = _rows(state, go)
    return z, norm


# ----------------------------------------------------------------------------------- continuation
def geometric_continuation(
    solve: Callable[[float, S, int], S | None],
    p0: float,
    start: S,
    p_end: float,
    *,
    done: Callable[[S], bool],
    max_ratio: float = 1.25,
    min_rel_step: float = 1e-5,
) -> tuple[list[float], list[S], bool]:
    """Natural-parameter continuation ``p0 -> p_end`` in geometric steps.

    Parameters
    ----------
    solve
        ``solve(p, previous, n_solved) -> solution | None`` (``None``: the corrector failed).
    p0, start
        First parameter (> 0) and its solution.
    p_end
        Last parameter.
    done
        Stop early once a solution satisfies it.
    max_ratio
        Largest step ratio ``p_{k+1} / p_k``.
    min_rel_step
        A failed step's excess ratio is halved; below this the branch is declared folded.

    Returns
    -------
    (params, solutions, limited)
        The solved path and whether it ended at a fold (no solution beyond the last parameter).

    Notes
    -----
    After a success the next ratio grows back to at most ``max_ratio`` (twice the last excess),
    the usual step control of natural continuation (Allgower & Georg, *Introduction to
    Numerical Continuation Methods*, ch. 6).
    """
    params, sols = [p0], [start]
    ratio = max_ratio
    while params[-1] < p_end and not done(sols[-1]):
        step = ratio
        while True:
            nxt = min(params[-1] * step, p_end)
            new = solve(nxt, sols[-1], len(sols))
            if new is not None:
                break
            step = 1.0 + 0.5 * (step - 1.0)
            if step - 1.0 < min_rel_step:
                return params, sols, True
        params.append(nxt)
        sols.append(new)
        ratio = min(max_ratio, 1.0 + 2.0 * (step - 1.0))
    return params, sols, False
