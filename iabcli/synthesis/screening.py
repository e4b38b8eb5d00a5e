"""Batched numpy screening of many layouts at once (docs/synthesis.md, "Screening").

For ``L`` subsets of ``k`` sites the compliant model is assembled from per-site blocks
(:class:`~.problem.SiteTables`): ``H = Σ G_i K_i G_iᵀ`` (L, 6, 6) and ``G S`` (L, 6, k), then
``M = H⁺ G S`` (pseudo-inverse in the commensurate metric, as
:func:`iabcli.grasp.linear_model.head_compliance`) and ``A = M ΔP``. Eigenvalues of 6 × 6 Gram
matrices give ranks and manipulability; support-function sums give necessary conditions for
holding the head, for force closure and for the correction box. Every test here is either the
requirement itself (DOFs, quality — evaluated at the design pressure) or a *necessary* condition
of an exact test (hold, closure, workspace), so a layout excluded here is truly excluded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grasp.workspace import support_reach
from .problem import SiteTables, SynthesisProblem

# Status codes of a layout. Screening assigns the first failing test; the exact stage
# (:mod:`.exact`) refines SURVIVOR.
SURVIVOR = 0
DOFS = 1
QUALITY = 2
HOLD_BOUND = 3
CLOSURE_BOUND = 4
WORKSPACE_BOUND = 5
HOLD_EXACT = 6
CLOSURE_EXACT = 7
WORKSPACE_EXACT = 8
FEASIBLE = 9
UNDECIDED = 10

STATUS_NAMES = {
    SURVIVOR: "survivor",
    DOFS: "dofs",
    QUALITY: "quality",
    HOLD_BOUND: "hold-bound",
    CLOSURE_BOUND: "closure-bound",
    WORKSPACE_BOUND: "workspace-bound",
    HOLD_EXACT: "hold-socp",
    CLOSURE_EXACT: "closure-socp",
    WORKSPACE_EXACT: "workspace-lp",
    FEASIBLE: "feasible",
    UNDECIDED: "undecided",
}
STATUS_WORDS = {
    "dofs": "a required DOF is outside the range of M (rank test, numpy)",
    "quality": "manipulability below min_quality (numpy)",
    "hold-bound": "cannot balance gravity along some wrench direction even at the pressure "
    "limits (support-function bound, numpy)",
    "closure-bound": "some wrench direction no contact can push along (numpy)",
    "workspace-bound": "correction box beyond the zonotope's support along an axis (numpy)",
    "hold-socp": "no contact forces within the pressure limits and cones hold the head (SOCP)",
    "closure-socp": "no internal force strictly inside every cone (closure SOCP)",
    "workspace-lp": "correction box not inside the reachable zonotope (LP)",
    "undecided": "solver could not decide (counted as not meeting the requirements)",
}

#: Relative singular-value threshold for ranks (as :func:`iabcli.grasp.manipulability.uncontrollable_dofs`).
RANK_RTOL = 1e-6


@dataclass(frozen=True)
class Screen:
    """Screening results of ``L`` layouts.

    Attributes
    ----------
    status : ndarray of int8 (L,)
        Status code (module constants).
    rank : ndarray of int (L,)
        dim range(M): the number of independently controllable twist directions.
    sigma_min, isotropy, yoshikawa : ndarray (L,)
        Commensurate measures over the required DOFs at the design pressure (translations / L).
    sigma_trans_m, sigma_rot_rad : ndarray (L,)
        Smallest semi-axis of the manipulability ellipsoid over the required translations [m] /
        rotations [rad] (``inf`` when none is required).
    score : ndarray (L,)
        Ranking key, larger is better: the objective, or for ``peak_pressure`` minus a lower
        bound of the peak pressure [Pa] (exact values come from :mod:`.exact`).
    """

    status: np.ndarray
    rank: np.ndarray
    sigma_min: np.ndarray
    isotropy: np.ndarray
    yoshikawa: np.ndarray
    sigma_trans_m: np.ndarray
    sigma_rot_rad: np.ndarray
    score: np.ndarray


def _twist_scale(length):
    d = np.ones((*length.shape, 6))
    d[..., 3:] = 1.0 / length[..., None]
    return d


def gather_sum(table: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``Σ_j table[idx[:, j]]`` (L, …) accumulated one column at a time.

    Equal to ``table[idx].sum(axis=1)`` without its (L, k, …) temporary: for 16,384 layouts of
    8 sites the hold supports alone would be a 67 MB array, and its memory traffic cost more
    than the arithmetic.
    """
    out = table[idx[:, 0]].copy()
    for j in range(1, idx.shape[1]):
        out += table[idx[:, j]]
    return out


#: Largest ``‖H‖_F ‖H⁻¹‖_F`` for which the plain inverse stands for the pseudo-inverse: it bounds
#: the condition number from above, so below it every eigenvalue exceeds 1e-10 of the largest
#: (the pseudo-inverse's cut) and ``H⁺ = H⁻¹``.
_INVERSE_COND = 1e10


def _compliance(hs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-inverse (L, 6, 6) of symmetric PSD ``hs``, eigenvalues below 1e-10 of the largest
    dropped (as :func:`iabcli.grasp.linear_model.head_compliance`), and the number kept (L,).

    A batched LU inverse costs a quarter of a batched ``eigh``; it is used for every matrix whose
    Frobenius condition bound proves that no eigenvalue would be dropped, and ``eigh`` for the
    rest (the near-singular head stiffnesses of layouts that cannot fix the head).
    """
    out = np.empty_like(hs)
    rank = np.full(hs.shape[0], hs.shape[1])
    slow = np.ones(hs.shape[0], dtype=bool)
    try:
        inv = np.linalg.inv(hs)
    except np.linalg.LinAlgError:  # an exactly singular matrix in the batch: all by eigh
        inv = None
    if inv is not None:
        cond = np.linalg.norm(hs, axis=(1, 2)) * np.linalg.norm(inv, axis=(1, 2))
        fast = np.isfinite(cond) & (cond < _INVERSE_COND)
        out[fast] = inv[fast]
        slow = ~fast
    if np.any(slow):
        lam, u = np.linalg.eigh(hs[slow])
        keep = lam > 1e-10 * lam[:, -1:]
        w = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
        out[slow] = (u * w[:, None, :]) @ np.swapaxes(u, 1, 2)
        rank[slow] = keep.sum(axis=1)
    return out, rank


def manipulation_maps(tables: SiteTables, subsets: np.ndarray):
    """``M`` (L, 6, k) [m/Pa; rad/Pa], the head stiffness rank (L,) and the length (L,) [m]."""
    idx = np.asarray(subsets)
    h = gather_sum(tables.h_blocks, idx)
    gs = np.swapaxes(tables.b_cols[idx], 1, 2)  # (L, 6, k)
    length = np.sqrt(tables.r2_m2[idx].mean(axis=1))
    d = _twist_scale(length)
    hs = d[:, :, None] * h * d[:, None, :]
    comp, rank = _compliance(hs)
    # M = D Hs⁺ D GS: scale the (6, k) product's rows rather than the 6 × 6 compliance
    m = d[:, :, None] * (comp @ (d[:, :, None] * gs))
    return m, rank, length


def _sv_from_gram(a):
    """Singular values (descending) of a batch ``(L, r, k)`` via the ``r × r`` Gram matrix."""
    lam = np.linalg.eigvalsh(a @ np.swapaxes(a, 1, 2))
    return np.sqrt(np.maximum(lam[:, ::-1], 0.0))


def measures(m: np.ndarray, length: np.ndarray, dp_pa: float, dofs: tuple[int, ...]):
    """Rank, DOF test and manipulability of maps ``M`` (L, 6, k) restricted to ``dofs``.

    Returns
    -------
    dict of ndarray (L,)
        ``rank``, ``dofs_ok``, ``sv`` (L, |dofs|) commensurate singular values (descending),
        ``sigma_trans_m``, ``sigma_rot_rad``.
    """
    a = m * dp_pa
    a_s = a.copy()
    a_s[:, :3, :] /= length[:, None, None]
    n_lay = a.shape[0]
    dofs = tuple(dofs)
    trans = [j for j in dofs if j < 3]
    rot = [j for j in dofs if j >= 3]
    if len(dofs) == 6:
        sv = _sv_from_gram(a_s)
        smax = np.maximum(sv[:, :1], 1e-300)
        rank = np.sum(sv > RANK_RTOL * smax, axis=1)
        dofs_ok = rank == 6
        st = _sv_from_gram(a[:, :3, :])[:, -1]
        sr = _sv_from_gram(a[:, 3:, :])[:, -1]
        return {
            "rank": rank,
            "dofs_ok": dofs_ok,
            "sv": sv,
            "sigma_trans_m": st,
            "sigma_rot_rad": sr,
        }
    gram = a_s @ np.swapaxes(a_s, 1, 2)
    lam, u = np.linalg.eigh(gram)
    keep = lam > (RANK_RTOL**2) * np.maximum(lam[:, -1:], 1e-300)
    rank = keep.sum(axis=1)
    proj = np.einsum("lik,lk,ljk->lij", u, keep.astype(float), u)
    diag = np.diagonal(proj, axis1=1, axis2=2)[:, list(dofs)]
    dofs_ok = np.all(diag >= 1.0 - 1e-6, axis=1)
    # Motions purely along the required DOFs: valve vectors ξ with no motion in the others.
    other = [j for j in range(6) if j not in dofs]
    k = a.shape[2]
    _, s_o, vt = np.linalg.svd(a_s[:, other, :], full_matrices=True)
    w = np.zeros((n_lay, k))
    w[:, : s_o.shape[1]] = s_o > RANK_RTOL * np.maximum(
        np.linalg.norm(a_s, axis=(1, 2))[:, None], 1e-300
    )
    proj_null = np.eye(k)[None] - np.einsum("lik,li,lij->lkj", vt, w, vt)
    sv = _sv_from_gram(a_s[:, list(dofs), :] @ proj_null)
    st = _sv_from_gram(a[:, trans, :] @ proj_null)[:, -1] if trans else np.full(n_lay, np.inf)
    sr = _sv_from_gram(a[:, rot, :] @ proj_null)[:, -1] if rot else np.full(n_lay, np.inf)
    return {"rank": rank, "dofs_ok": dofs_ok, "sv": sv, "sigma_trans_m": st, "sigma_rot_rad": sr}


def objective_values(sv: np.ndarray) -> dict[str, np.ndarray]:
    """``sigma_min``, ``isotropy`` (σ_min/σ_max) and ``yoshikawa`` (Π σ) from (L, r) values."""
    smin = sv[:, -1]
    smax = sv[:, 0]
    iso = np.where(smax > 0, smin / np.where(smax > 0, smax, 1.0), 0.0)
    return {"sigma_min": smin, "isotropy": iso, "yoshikawa": np.prod(sv, axis=1)}


def screen(problem: SynthesisProblem, tables: SiteTables, subsets: np.ndarray) -> Screen:
    """Screen ``L`` layouts of ``k`` sites each.

    Parameters
    ----------
    problem : SynthesisProblem
    tables : SiteTables
        From :func:`~.problem.site_tables` of the same problem.
    subsets : ndarray of int, shape (L, k)
        Site indices of each layout.

    Returns
    -------
    Screen
    """
    idx = np.asarray(subsets, dtype=np.int64)
    req = problem.requirements
    n_lay = idx.shape[0]
    dp = 0.5 * (tables.p_max_pa - tables.p_min_pa)
    m, _, length = manipulation_maps(tables, idx)
    meas = measures(m, length, dp, req.dofs)
    obj = objective_values(meas["sv"])
    status = np.full(n_lay, SURVIVOR, dtype=np.int8)
    pending = np.ones(n_lay, dtype=bool)

    def fail(mask, code):
        hit = pending & ~mask
        status[hit] = code
        pending[hit] = False

    fail(meas["dofs_ok"], DOFS)
    quality_ok = (meas["sigma_trans_m"] >= req.min_sigma_m * (1 - 1e-12)) & (
        meas["sigma_rot_rad"] >= req.min_sigma_rad * (1 - 1e-12)
    )
    fail(quality_ok, QUALITY)
    weight = float(np.linalg.norm(tables.wg[:3]))
    tol = 1e-9 * (weight + 1.0)
    if req.needs_gravity:
        total = gather_sum(tables.hold_support, idx)  # (L, U)
        fail(np.all(total >= tables.hold_rhs[None, :] - tol, axis=1), HOLD_BOUND)
    if req.needs_closure:
        reach = tables.closure_kappa[idx].max(axis=1)
        fail(np.all(reach > 1e-12, axis=1), CLOSURE_BOUND)
    if req.workspace:
        lo = np.full(idx.shape[1], tables.p_min_pa - tables.pressure_pa)
        hi = np.full(idx.shape[1], tables.p_max_pa - tables.pressure_pa)
        reach = support_reach(m, lo, hi)  # (L, 12)
        need = np.repeat(req.correction_box, 2)
        fail(np.all(reach >= need[None, :] * (1 - 1e-9), axis=1), WORKSPACE_BOUND)
    if problem.objective == "peak_pressure":
        score = -peak_pressure_lower_bound(problem, tables, idx)
    else:
        score = obj[problem.objective].copy()
    return Screen(
        status,
        meas["rank"],
        obj["sigma_min"],
        obj["isotropy"],
        obj["yoshikawa"],
        meas["sigma_trans_m"],
        meas["sigma_rot_rad"],
        score,
    )


#: Pressure levels of the peak-pressure lower bound.
PEAK_LEVELS = 24


def peak_level_supports(
    problem: SynthesisProblem, tables: SiteTables, actuators=None, standoff_m=None
):
    """Hold supports with the pressure capped at each level: levels (T,), supports (n, T, U)."""
    from ..grasp.actuators import normal_forces_n
    from .problem import _support_kappa, bound_directions

    m = problem.sites
    acts = m.actuators if actuators is None else actuators
    s = m.standoff_m if standoff_m is None else standoff_m
    levels = np.linspace(tables.p_min_pa, tables.p_max_pa, PEAK_LEVELS + 1)
    dirs = bound_directions()
    rho = problem.requirements.cone_margin
    kap = _support_kappa(
        tables.points_m,
        tables.normals,
        dirs,
        tables.length_scale_m,
        (1 - rho) * np.full(m.n, m.friction),
        (1 - rho) * np.maximum(tables.gamma_hi_m, tables.gamma_lo_m),
        tables.model,
    )
    out = np.empty((m.n, levels.size, dirs.shape[0]))
    for j, t in enumerate(levels):
        f_t = normal_forces_n(acts, np.full(m.n, t), s)
        ok = f_t >= problem.requirements.min_normal_force_n
        sup = np.where(
            kap > 0, np.maximum(f_t, tables.f_lo_n)[:, None] * kap, tables.f_lo_n[:, None] * kap
        )
        out[:, j, :] = np.where(ok[:, None], sup, -np.inf)
    return levels, out


def peak_pressure_lower_bound(
    problem: SynthesisProblem, tables: SiteTables, subsets: np.ndarray
) -> np.ndarray:
    """A lower bound (L,) of the smallest peak pressure [Pa] that holds each layout.

    If the support bound fails with every pressure capped at level ``t_j``, no hold has a peak
    pressure ≤ ``t_j``; the bound is the largest such level (``P_min`` if none fails, and
    ``inf`` if even ``P_max`` fails).
    """
    cache = getattr(tables, "_peak_cache", None)
    if cache is None:
        cache = peak_level_supports(problem, tables)
        object.__setattr__(tables, "_peak_cache", cache)
    levels, sup = cache
    weight = float(np.linalg.norm(tables.wg[:3]))
    tol = 1e-9 * (weight + 1.0)
    tot = sup[subsets].sum(axis=1)  # (L, T, U)
    ok = np.all(tot >= tables.hold_rhs[None, None, :] - tol, axis=2)  # (L, T)
    first = np.where(ok.any(axis=1), np.argmax(ok, axis=1), levels.size)
    lb = np.where(first == 0, levels[0], levels[np.maximum(first - 1, 0)])
    return np.where(first >= levels.size, np.inf, lb)
