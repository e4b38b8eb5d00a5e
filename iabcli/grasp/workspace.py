"""Workspace: head corrections reachable within the pressure limits (linearised; docs/model/grasp.md).

With ``δu = M δP`` and ``δP ∈ B_P = [P_min − P⁰, P_max − P⁰]`` the reachable set is the zonotope
``Z = M B_P`` (6-D). Reported:

- *pure-axis reach* along each of the 12 ± axis directions ``e``: ``max α`` with ``M δP = α e``,
  ``δP ∈ B_P`` (a correction along that axis with no other motion), an LP;
- *support reach* ``h_Z(e) = Σ_j max(M_ej ΔP_lo,j, M_ej ΔP_hi,j)`` (closed form): the largest
  motion along ``e`` when the other coordinates may move too;
- whether the required correction box ``C = [−a, a]`` (default ±5 mm, ±3°) fits: ``C ⊂ Z`` iff
  every vertex of ``C`` is in ``Z`` (both convex). One LP finds the largest ``s`` with
  ``s v_k ∈ Z`` for all 64 vertices ``v_k`` (separate ``δP_k`` for each); ``C`` fits iff
  ``s ≥ 1``, and ``s`` is the fraction of the box that is reachable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linprog
from scipy.sparse import block_diag, csr_matrix
from scipy.sparse import hstack as sp_hstack

from ..geometry.arrays import FloatArray
from .matrix import TWIST_NAMES

AXIS_DIRECTION_NAMES = tuple(f"{sign}{name}" for name in TWIST_NAMES for sign in ("+", "−"))
DEFAULT_CORRECTION_BOX = (0.005, 0.005, 0.005, np.radians(3.0), np.radians(3.0), np.radians(3.0))


@dataclass(frozen=True)
class Workspace:
    """Reachable corrections of one layout.

    Attributes
    ----------
    direction_names : tuple of str, length 12
    axis_reach : ndarray, shape (12,)
        Pure-axis reach [m] (first 6) and [rad] (last 6).
    support_reach : ndarray, shape (12,)
        Support-function reach [m], [rad].
    required_half_widths : ndarray, shape (6,)
        The correction box ``a`` [m, m, m, rad, rad, rad].
    box_scale : float
        Largest ``s`` with ``s C ⊂ Z``.
    fits : bool
        ``box_scale ≥ 1``.
    limiting : tuple of str
        Axis directions whose pure reach is below the required half-width.
    """

    direction_names: tuple[str, ...]
    axis_reach: FloatArray
    support_reach: FloatArray
    required_half_widths: FloatArray
    box_scale: float
    fits: bool
    limiting: tuple[str, ...]


def support_reach(m: FloatArray, dp_lo: FloatArray, dp_hi: FloatArray) -> FloatArray:
    """Support function of ``Z`` along the 12 ± axes; batched: (..., 6, n) -> (..., 12)."""
    m = np.asarray(m, dtype=float)
    lo = np.asarray(dp_lo, dtype=float)[..., None, :]
    hi = np.asarray(dp_hi, dtype=float)[..., None, :]
    plus = np.maximum(m * lo, m * hi).sum(-1)
    minus = np.maximum(-m * lo, -m * hi).sum(-1)
    return np.stack([plus, minus], axis=-1).reshape((*m.shape[:-2], 12))


def _max_scale(m: FloatArray, dp_lo: FloatArray, dp_hi: FloatArray, targets: FloatArray) -> float:
    """max s s.t. M δP_k = s v_k, δP_k ∈ box for every column v_k of targets (6, K)."""
    n = m.shape[1]
    k = targets.shape[1]
    # HiGHS treats coefficients ~1e-7 (m/Pa) as noise: scale the pressures by their room and
    # each equation row by its largest coefficient so the LP is O(1).
    d = np.maximum(np.maximum(np.abs(dp_lo), np.abs(dp_hi)), 1e-300)
    md = m * d[None, :]
    rs = np.max(np.abs(md), axis=1)
    rs = np.where(rs > 0, 1.0 / np.where(rs > 0, rs, 1.0), 1.0)
    ms = md * rs[:, None]
    ts = targets * rs[:, None]
    tnorm = np.max(np.abs(ts)) if np.max(np.abs(ts)) > 0 else 1.0
    ts = ts / tnorm
    a_eq = sp_hstack([block_diag([csr_matrix(ms)] * k), csr_matrix(-ts.T.reshape(-1, 1))])
    c = np.zeros(n * k + 1)
    c[-1] = -1.0
    bounds = [(dp_lo[j] / d[j], dp_hi[j] / d[j]) for _ in range(k) for j in range(n)] + [(0, None)]
    res = linprog(c, A_eq=a_eq, b_eq=np.zeros(6 * k), bounds=bounds, method="highs")
    if res.status == 3:  # unbounded: only if every target is zero
        return np.inf
    return max(float(res.x[-1]) / tnorm, 0.0) if res.status == 0 else 0.0


def workspace(
    m: FloatArray,
    operating_pressures_pa: ArrayLike,
    p_min_pa: ArrayLike,
    p_max_pa: ArrayLike,
    correction_box: ArrayLike = DEFAULT_CORRECTION_BOX,
) -> Workspace:
    """Reachable corrections and the required-box test.

    Parameters
    ----------
    m : ndarray, shape (6, n)
        Compliant manipulation map [m/Pa; rad/Pa].
    operating_pressures_pa : ndarray, shape (n,)
    p_min_pa, p_max_pa : float or ndarray (n,)
    correction_box : sequence of 6 floats
        Half-widths ``(x, y, z [m], rx, ry, rz [rad])``.

    Returns
    -------
    Workspace
    """
    m = np.asarray(m, dtype=float)
    n = m.shape[1]
    p0 = np.asarray(operating_pressures_pa, dtype=float)
    lo = np.broadcast_to(np.asarray(p_min_pa, float), (n,)) - p0
    hi = np.broadcast_to(np.asarray(p_max_pa, float), (n,)) - p0
    lo, hi = np.minimum(lo, 0.0), np.maximum(hi, 0.0)
    axis = np.zeros(12)
    for k in range(12):
        e = np.zeros((6, 1))
        e[k // 2, 0] = 1.0 if k % 2 == 0 else -1.0
        axis[k] = _max_scale(m, lo, hi, e)
    half = np.asarray(correction_box, dtype=float)
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6, indexing="ij")).reshape(6, -1)
    active = half > 0
    verts = np.unique((signs * half[:, None]).T, axis=0).T if np.any(active) else np.zeros((6, 1))
    scale = _max_scale(m, lo, hi, verts) if np.any(active) else np.inf
    limiting = tuple(
        AXIS_DIRECTION_NAMES[k] for k in range(12) if axis[k] < half[k // 2] * (1 - 1e-9)
    )
    return Workspace(
        AXIS_DIRECTION_NAMES,
        axis,
        support_reach(m, lo, hi),
        half,
        float(scale),
        bool(scale >= 1.0 - 1e-9),
        limiting,
    )
