"""Exact tests of the layouts that survive screening: gravity hold (SOCP), force closure (SOCP),
correction box (LP) and the peak operating pressure (bisection on the hold SOCP).

Gravity hold (docs/synthesis.md, "Exact tests"). Each IAB's normal force is ``F_i(P_i, s_i)``,
continuous and increasing in ``P_i``, so "some ``P ∈ [P_min, P_max]`` holds the head" is exactly
"some ``f_n,i ∈ [F_i(P_min), F_i(P_max)]`` (and ≥ the minimum normal force) holds it": the SOCP

    find f   s.t.  G f + w_g = 0,  F_lo,i ≤ f_n,i ≤ F_hi,i,
                   ‖f_t,i‖ ≤ (1 − ρ) μ f_n,i,   |m_n,i| ≤ (1 − ρ) γ_i f_n,i

(minimising ``Σ ((f_n,i − F_i(P_d))/(F_hi,i − F_lo,i))²`` so the pressures sit near the design
pressure). The torsional friction length ``γ_i = 2μc(P_i)/3`` grows with the pressure; the SOCP
with ``γ(P_max)`` is a relaxation (infeasible ⇒ no hold), and a solution whose pressures
``P_i = F_i⁻¹(f_n,i)`` satisfy ``|m_n,i| ≤ (1 − ρ) γ(P_i) f_n,i`` is a hold. Between the two the
fixed point ``γ ← γ(P)`` is iterated, then the sequential convex program of
:func:`iabcli.grasp.operating_point` decides. The hold SOCP (:mod:`.hold_socp`) is built once per
thread and subset size and re-solved: Clarabel receives the conic data cvxpy would build for the
program, filled in by numpy, with bit-identical results at a fraction of cvxpy's cost.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from ..grasp.actuators import normal_forces_n
from ..grasp.closure import ClosureProblem
from ..grasp.matrix import grasp_matrix
from ..grasp.workspace import workspace
from .batched import GroupedModels
from .hold_socp import HoldProblem
from .problem import SiteTables, SynthesisProblem
from .screening import (
    CLOSURE_EXACT,
    FEASIBLE,
    HOLD_EXACT,
    UNDECIDED,
    WORKSPACE_EXACT,
    manipulation_maps,
)

# Solver objects hold Parameter values between set-up and solve, so each thread (Dask workers
# may be threads) has its own.
_LOCAL = threading.local()


def _cached(key, factory):
    cache = getattr(_LOCAL, "cache", None)
    if cache is None:
        cache = _LOCAL.cache = {}
    obj = cache.get(key)
    if obj is None:
        if len(cache) > 64:
            cache.clear()
        obj = cache[key] = factory()
    return obj


def pressures_for_forces(
    actuators, standoff_m, forces_n, p_lo, p_hi, iters: int = 60, tol_rel: float = 1e-10
):
    """Invert ``F_i(P, s_i) = f_i`` for each IAB by bisection on ``[p_lo, p_hi]`` (n,) [Pa].

    ``actuators``: the IABs' models (a sequence, or their :class:`~.batched.GroupedModels`).

    Returns the upper end of the final bracket (``F_i(P) ≥ f_i``). The bisection stops once
    every bracket is narrower than ``tol_rel · p_hi`` (about 33 halvings instead of ``iters``:
    the force model is the cost of the size synthesis, and 1e-10 of the range is far below the
    1e-4 W equilibrium tolerance the result is checked with).
    """
    f = np.asarray(forces_n, dtype=float)
    lo = np.full(f.shape, float(p_lo))
    hi = np.full(f.shape, float(p_hi))
    tol = tol_rel * max(abs(float(p_hi)), 1.0)
    s = np.broadcast_to(np.asarray(standoff_m, dtype=float), f.shape)
    grouped: GroupedModels | None = None
    if isinstance(actuators, GroupedModels):
        grouped = actuators
    elif f.ndim == 1:
        grouped = GroupedModels(actuators)  # the groups built once for every halving
    for _ in range(iters):
        if np.all(hi - lo <= tol):
            break
        mid = 0.5 * (lo + hi)
        force = (
            grouped.evaluate("normal_force_n", mid, s)
            if grouped is not None
            else normal_forces_n(actuators, mid, s)
        )
        above = force >= f
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    return hi


@dataclass(frozen=True)
class HoldResult:
    """Outcome of the exact gravity-hold test of one layout.

    Attributes
    ----------
    feasible : bool or None
        ``None`` if undecided.
    pressures_pa : ndarray (k,)
        Holding pressures (nan if infeasible).
    forces : ndarray (k, mc)
        Contact forces (contact frames) [N, N·m].
    method : str
        ``"socp"`` | ``"socp-relaxation"`` (infeasible even with γ(P_max)) | ``"scp"``.
    """

    feasible: bool | None
    pressures_pa: np.ndarray
    forces: np.ndarray
    method: str


def hold_exact(
    problem: SynthesisProblem,
    tables: SiteTables,
    subset,
    actuators=None,
    standoff_m=None,
    p_cap_pa: float | None = None,
    fallback: bool = True,
) -> HoldResult:
    """Exact gravity-hold test of the layout ``subset`` (k,) (see module docs).

    ``p_cap_pa`` lowers the upper pressure limit (peak-pressure bisection); ``fallback=False``
    skips the sequential convex program when the torsion bounds disagree (result ``None``).
    """
    m = problem.sites
    req = problem.requirements
    idx = np.asarray(subset, dtype=int)
    k, mc = idx.size, tables.mc
    acts = tuple((m.actuators if actuators is None else actuators)[i] for i in idx)
    s = (m.standoff_m if standoff_m is None else np.asarray(standoff_m))[idx]
    models = GroupedModels(acts)  # one grouping for the many force-model calls below
    hp = _cached(("hold", k, tables.model), lambda: HoldProblem(k, tables.model))
    g = tables.g_blocks[idx].transpose(1, 0, 2).reshape(6, k * mc)
    p_hi = tables.p_max_pa if p_cap_pa is None else min(float(p_cap_pa), tables.p_max_pa)
    f_hi = tables.f_hi_n[idx] if p_cap_pa is None else models.evaluate("normal_force_n", p_hi, s)
    f_lo = tables.f_lo_n[idx]
    nan = np.full(k, np.nan)
    if np.any(f_hi < f_lo - 1e-12):
        return HoldResult(False, nan, np.zeros((k, mc)), "socp-relaxation")
    centre = np.clip(models.evaluate("normal_force_n", tables.pressure_pa, s), f_lo, f_hi)
    mu = np.full(k, (1 - req.cone_margin) * m.friction)
    weight = float(np.linalg.norm(tables.wg[:3]))
    fixed_gamma = m.torsional_friction_m is not None or mc != 4

    def gamma_at(p):
        if m.torsional_friction_m is not None:
            return np.full(k, float(m.torsional_friction_m))
        return 2.0 * m.friction * models.evaluate("contact_radius_m", p, s) / 3.0

    rho = req.cone_margin
    length = float(np.sqrt(np.mean(tables.r2_m2[idx])))
    tol_f = 1e-4 * max(weight, 1.0)

    def verified(f):
        """Pressures of a solution, if it really holds the head (else None)."""
        fn = f[:, 2] if mc > 1 else f[:, 0]
        p = pressures_for_forces(models, s, np.clip(fn, f_lo, f_hi), tables.p_min_pa, p_hi)
        true = models.evaluate("normal_force_n", p, s)
        chk = f.copy()
        chk[:, 2 if mc > 1 else 0] = true
        res = g @ chk.reshape(-1) + tables.wg
        ok = (
            np.linalg.norm(res[:3]) <= tol_f
            and np.linalg.norm(res[3:]) <= tol_f * length
            and np.all(true >= req.min_normal_force_n * (1 - 1e-3))
        )
        if mc > 1:
            ok = ok and np.all(
                np.linalg.norm(f[:, :2], axis=1)
                <= (1 - rho) * m.friction * true * (1 + 1e-4) + 1e-6 * tol_f
            )
        if mc == 4:
            ok = ok and np.all(
                np.abs(f[:, 3])
                <= (1 - rho) * gamma_at(p) * true * (1 + 1e-4) + 1e-6 * tol_f * length
            )
        return (p, chk) if ok else None

    gam = (1 - rho) * gamma_at(np.full(k, p_hi))
    status, f = hp.solve(g, tables.wg, f_lo, f_hi, centre, mu, gam, weight)
    if f is None and status == "infeasible":
        # the relaxation (largest torsional friction) has no solution: certainly no hold
        return HoldResult(False, nan, np.zeros((k, mc)), "socp-relaxation")
    for _ in range(4 if f is not None else 0):
        ok = verified(f)
        if ok is not None:
            return HoldResult(True, ok[0], ok[1], "socp")
        if fixed_gamma:
            break
        fn = f[:, 2]
        p = pressures_for_forces(models, s, np.clip(fn, f_lo, f_hi), tables.p_min_pa, p_hi)
        status, f = hp.solve(
            g, tables.wg, f_lo, f_hi, centre, mu, (1 - rho) * gamma_at(p) * (1 - 1e-6), weight
        )
        if f is None:
            break
    if mc == 4 and not fixed_gamma:
        # sufficient side: γ(P_min) is the smallest torsional friction any pressure gives
        status, f = hp.solve(
            g,
            tables.wg,
            f_lo,
            f_hi,
            centre,
            mu,
            (1 - rho) * gamma_at(np.full(k, tables.p_min_pa)),
            weight,
        )
        ok = verified(f) if f is not None else None
        if ok is not None:
            return HoldResult(True, ok[0], ok[1], "socp")
    if not fallback:
        return HoldResult(None, nan, np.zeros((k, mc)), "socp-undecided")
    from ..grasp.operating import operating_point

    op = operating_point(
        tables.points_m[idx],
        m.frames[idx],
        s,
        tables.model,
        m.friction,
        None,
        acts,
        tables.p_min_pa,
        p_hi,
        m.head_mass_kg,
        m.head_com_m,
        req.cone_margin,
        req.min_normal_force_n,
    )
    if op.feasible:
        return HoldResult(True, op.pressures_pa, op.contact_forces, "scp")
    return HoldResult(None, nan, np.zeros((k, mc)), "scp")


def peak_pressure(
    problem: SynthesisProblem,
    tables: SiteTables,
    subset,
    lower_pa: float,
    actuators=None,
    standoff_m=None,
    tol_pa: float = 25.0,
) -> float:
    """Smallest peak pressure [Pa] of a gravity hold of ``subset`` (bisection; ``inf`` if none).

    ``lower_pa`` is a known lower bound (from screening).
    """
    full = hold_exact(problem, tables, subset, actuators, standoff_m)
    if not full.feasible:
        return float("inf")
    hi = float(np.max(full.pressures_pa))
    lo = max(float(lower_pa), tables.p_min_pa)
    if not np.isfinite(lo) or lo > hi:
        lo = tables.p_min_pa
    # the lower bound itself is often attained (e.g. every IAB at P_min): then it is exact
    r = hold_exact(problem, tables, subset, actuators, standoff_m, p_cap_pa=lo, fallback=False)
    if r.feasible:
        return min(hi, max(float(np.max(r.pressures_pa)), lo))
    while hi - lo > tol_pa:
        mid = 0.5 * (lo + hi)
        # an undecided cap counts as not holding: the peak returned is always a verified hold
        r = hold_exact(problem, tables, subset, actuators, standoff_m, p_cap_pa=mid, fallback=False)
        if r.feasible:
            hi = min(mid, float(np.max(r.pressures_pa)))
        else:
            lo = mid
    return hi


def closure_exact(problem: SynthesisProblem, tables: SiteTables, subset):
    """Force-closure margin of ``subset`` (grasp core's SOCP, γ at the design pressure)."""
    idx = np.asarray(subset, dtype=int)
    k = idx.size
    cp_ = _cached(("closure", k, tables.model), lambda: ClosureProblem(k, tables.model))
    g = tables.g_blocks[idx].transpose(1, 0, 2).reshape(6, k * tables.mc)
    length = float(np.sqrt(np.mean(tables.r2_m2[idx])))
    gam = tables.gamma_design_m[idx] if tables.mc == 4 else None
    return cp_.solve(g, problem.sites.friction, gam, length)


@dataclass(frozen=True)
class ExactResult:
    """Exact classification of one screened layout.

    Attributes
    ----------
    status : int
        ``FEASIBLE`` or the failing test's code (:mod:`.screening`).
    score : float
        Ranking key (larger is better) — the objective, or minus the peak pressure [Pa].
    metrics : dict
        ``closure_margin``, ``hold_pressures_kpa``, ``peak_pressure_kpa``, ``box_scale``,
        ``hold_method`` where computed.
    """

    status: int
    score: float
    metrics: dict = field(default_factory=dict)


def evaluate_exact(
    problem: SynthesisProblem,
    tables: SiteTables,
    subset,
    score: float,
    actuators=None,
    standoff_m=None,
) -> ExactResult:
    """Run the exact tests the requirements call for on one layout, in cost order."""
    req = problem.requirements
    idx = np.asarray(subset, dtype=int)
    metrics: dict = {}
    if req.needs_gravity or problem.objective == "peak_pressure":
        hold = hold_exact(problem, tables, idx, actuators, standoff_m)
        metrics["hold_method"] = hold.method
        if hold.feasible:
            metrics["hold_pressures_kpa"] = (hold.pressures_pa / 1e3).round(4).tolist()
        elif req.needs_gravity:
            return ExactResult(HOLD_EXACT if hold.feasible is False else UNDECIDED, score, metrics)
    if req.needs_closure:
        cl = closure_exact(problem, tables, idx)
        metrics["closure_margin"] = float(cl.margin)
        if not cl.force_closure:
            return ExactResult(CLOSURE_EXACT, score, metrics)
    if req.workspace:
        m, _, _ = manipulation_maps(tables, idx[None, :])
        ws = workspace(
            m[0],
            np.full(idx.size, tables.pressure_pa),
            tables.p_min_pa,
            tables.p_max_pa,
            req.correction_box,
        )
        metrics["box_scale"] = float(ws.box_scale)
        if not ws.fits:
            return ExactResult(WORKSPACE_EXACT, score, metrics)
    if problem.objective == "peak_pressure":
        if "hold_pressures_kpa" in metrics:
            peak = peak_pressure(problem, tables, idx, -score, actuators, standoff_m)
        else:
            peak = float("inf")
        metrics["peak_pressure_kpa"] = peak / 1e3
        score = -peak
    return ExactResult(FEASIBLE, score, metrics)


def grasp_of(tables: SiteTables, subset) -> np.ndarray:
    """The grasp matrix (6, k·mc) of ``subset`` from the per-site blocks."""
    idx = np.asarray(subset, dtype=int)
    return tables.g_blocks[idx].transpose(1, 0, 2).reshape(6, idx.size * tables.mc)


__all__ = [
    "ExactResult",
    "HoldProblem",
    "HoldResult",
    "closure_exact",
    "evaluate_exact",
    "grasp_matrix",
    "grasp_of",
    "hold_exact",
    "peak_pressure",
    "pressures_for_forces",
]
