"""Generic batched numerics for the mechanics solvers (no physics here).

- :func:`rk4_step`, :func:`rk4_march` -- classic fixed-step 4th-order Runge--Kutta over a batch
  of independent initial-value problems, each member on its own grid, with a health check that
  retires members whose state leaves the admissible region.
- :func:`illinois_candidate`, :func:`illinois_update`, :func:`illinois` -- the Illinois variant of
  regula falsi on a batch of brackets (each member its own bracket, converged members retired).
- :func:`trapezoid_defects`, :func:`trapezoid_blocks`, :func:`banded_put`,
  :func:`damped_newton_banded` -- trapezoidal collocation of first-order systems and a damped
  Newton iteration on banded Jacobians (``scipy.linalg.solve_banded``), batched.
- :func:`geometric_continuation` -- natural-parameter continuation with geometric steps, halved
  where the corrector fails, that reports a fold (limit point) when the step collapses.

Shapes: ``B`` is the batch size; states are tuples of arrays of shape ``(B,)`` (RK4, root
finding) or arrays ``(B, n, d)`` (collocation: ``n`` nodes, ``d`` components).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FloatArray",
    "banded_put",
    "damped_newton_banded",
    "geometric_continuation",
    "illinois",
    "illinois_candidate",
    "illinois_update",
    "rk4_march",
    "rk4_step",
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
    k1 = f(x, y)
    k2 = f(x + 0.5 * h, tuple(yy + 0.5 * h * kk for yy, kk in zip(y, k1, strict=True)))
    k3 = f(x + 0.5 * h, tuple(yy + 0.5 * h * kk for yy, kk in zip(y, k2, strict=True)))
    k4 = f(x + h, tuple(yy + h * kk for yy, kk in zip(y, k3, strict=True)))
    return tuple(
        yy + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        for yy, a1, a2, a3, a4 in zip(y, k1, k2, k3, k4, strict=True)
    )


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
    for k in range(nodes.size - 1):
        xa = x0 + span * nodes[k]
        h = span * (nodes[k + 1] - nodes[k])
        upd = rk4_step(f, xa, h, y)
        ok = sel & alive
        y = tuple(np.where(ok, u, yy) for u, yy in zip(upd, y, strict=True))
        alive = alive & ~(ok & ~healthy(y))
        y = tuple(
            yy if d is None else np.where(alive, yy, d) for yy, d in zip(y, dead, strict=True)
        )
    return y, alive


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


def trapezoid_blocks(h: FloatArray, jac: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Jacobian blocks of :func:`trapezoid_defects` per interval.

    ``h`` shape ``(B, n - 1)``, ``jac = df/dy`` shape ``(B, n, d, d)``; returns the blocks
    ``(-I - h/2 J_j, I - h/2 J_{j+1})``, each ``(B, n - 1, d, d)``.
    """
    eye = np.eye(jac.shape[-1])
    hh = 0.5 * h[..., None, None]
    return -eye - hh * jac[:, :-1], eye - hh * jac[:, 1:]


def banded_put(
    ab: FloatArray, upper: int, rows: NDArray[np.intp], cols: NDArray[np.intp], vals: FloatArray
) -> None:
    """Add ``vals`` (shape ``(B, k)``) at matrix entries ``(rows, cols)`` of banded storage
    ``ab`` (shape ``(B, lower + upper + 1, m)``, ``scipy.linalg.solve_banded`` layout)."""
    ab[:, upper + rows - cols, cols] += vals


def damped_newton_banded(
    residual: Callable[[FloatArray, bool], tuple[FloatArray, S]],
    jacobian: Callable[[S], FloatArray],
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
        ``residual(z, with_jac) -> (R, parts)``, ``R`` shape ``(B, m)``; ``parts`` is passed to
        ``jacobian`` when ``with_jac``.
    jacobian
        ``jacobian(parts) -> ab``, banded storage ``(B, lower + upper + 1, m)``.
    z : ndarray, shape (B, m)
        Starting guesses.
    bands
        ``(lower, upper)`` bandwidths.
    feasible
        Mask ``(B,)`` of trial points allowed (e.g. positive stretches).
    tol
        Convergence when ``max |R| < tol``.

    Returns
    -------
    (z, norm)
        Final iterates and ``max |R|`` of each member.

    Notes
    -----
    Each step solves ``J dz = R`` and backtracks ``z - t dz`` with ``t`` halved (up to
    ``halvings`` times) until ``max |R|`` decreases at a feasible point; members that cannot
    improve stop. Singular or non-finite steps count as zero steps.
    """
    from scipy.linalg import solve_banded

    z = z.copy()
    R, parts = residual(z, True)
    norm = np.max(np.abs(R), axis=1)
    conv = norm < tol
    for _ in range(maxit):
        if np.all(conv):
            break
        ab = jacobian(parts)
        step = np.zeros_like(R)
        for i in np.nonzero(~conv)[0]:
            try:
                step[i] = solve_banded(bands, ab[i], R[i], check_finite=False)
            except (np.linalg.LinAlgError, ValueError):
                step[i] = np.nan
        step = np.where(np.isfinite(step), step, 0.0)
        t = np.where(conv, 0.0, 1.0)
        for _ls in range(halvings):
            zt = z - t[:, None] * step
            with np.errstate(all="ignore"):
                Rn, _ = residual(zt, False)
            nn = np.max(np.abs(Rn), axis=1)
            ok = np.isfinite(nn) & (nn < norm) & feasible(zt)
            ok |= conv
            if np.all(ok):
                break
            t = np.where(ok, t, 0.5 * t)
        accept = ok & ~conv
        z = np.where(accept[:, None], zt, z)
        R, parts = residual(z, True)
        norm = np.max(np.abs(R), axis=1)
        conv = norm < tol
        if not np.any(accept):
            break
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
