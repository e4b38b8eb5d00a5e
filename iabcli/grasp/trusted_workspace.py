"""The correction workspace you can trust (issue 13 item 5).

:func:`reachable_box` finds the largest fraction ``s`` of the required (possibly asymmetric)
correction box whose every vertex the valves reach from the operating point, in the linear model,
with every constraint a hold needs:

- pressures within their limits, and for an IAB at most the skin-pressure limit (its gauge
  pressure is its skin pressure); passive supports have no pressure input, and their normal
  force stays at most the skin limit × their area;
- the friction cones (an inscribed 8-facet pyramid) and torsion limits, in full (see below), on
  the contact forces after the move,
  ``f = f₀ + F_int ΔP`` (``F_int`` the internal-force map: the head's wrench balance is
  unchanged by the move), and the normal-force floor;
- the rate limit only sets how fast a correction is reached, not whether (steady state).

The claim keeps no friction in reserve. The schedule QP keeps 10 % (``ScheduleOptions.
cone_margin``) and still lands every claimed vertex within its 0.1 mm / 0.1° tolerance
(tests/test_box_schedule_simulate.py); a claim with the same 10 % reserve came out smaller, yet
``iab schedule`` + ``iab simulate`` reached 1.2 × it within the tolerance, so the full cone is the
tighter claim of the two.

:func:`verify_box` then checks every vertex on the nonlinear contact model
(:class:`~iabcli.grasp.operating.NonlinearStatics`, the equilibrium the simulator uses): it
searches pressures within the same limits that put the head in equilibrium exactly at the vertex
(bounded least squares on the wrench), checks the friction cones there, and solves the head's
equilibrium at those pressures independently to confirm the head settles at the vertex within
the schedule tolerance (0.1 mm / 0.1°).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares, linprog
from scipy.sparse import block_diag, csr_matrix, vstack
from scipy.sparse import hstack as sp_hstack

from .contact_model import ContactModel
from .matrix import TWIST_NAMES
from .operating import GRAVITY_M_S2, NonlinearStatics

__all__ = ["BoxReach", "BoxVerification", "reachable_box", "verify_box"]

FloatArray = NDArray[np.float64]
FACETS = 8
#: Weight of the pull towards the linear model's pressures in the nonlinear search.
REGULARISE = 1e-3
#: Schedule tolerance a vertex must be reached within (m, rad).
POSE_TOLERANCE = (1e-4, math.radians(0.1))


@dataclass(frozen=True)
class BoxReach:
    """Largest reachable fraction of the correction box (linear model, all hold constraints).

    Attributes
    ----------
    fraction : float
        Largest ``s`` (≤ 1 is reported as found; may exceed 1) with ``s × box`` reachable.
    vertices : (6, K)
        The box vertices (full size) [m, rad].
    pressures_pa : (K, n)
        Pressures reaching ``fraction × vertex`` (linear model).
    axis_minus, axis_plus : (6,)
        Pure-axis reach under the same constraints [m, rad].
    limited_by : str
        Which constraint binds (``pressure limits``, ``skin-pressure limit``, ``friction cones``)
        and along which axis the reach is shortest relative to the box.
    p_lo_pa, p_hi_pa : (n,)
        The pressure limits used (skin limit applied; a support's is its own pressure) [Pa].
    relaxed : dict of str to float
        The fraction with one constraint dropped (``friction cones``, ``skin-pressure limit``):
        how much each costs.
    """

    fraction: float
    vertices: FloatArray
    pressures_pa: FloatArray
    axis_minus: FloatArray
    axis_plus: FloatArray
    limited_by: str
    p_lo_pa: FloatArray
    p_hi_pa: FloatArray
    relaxed: dict[str, float]


class _Lp:
    """The reach LP of one layout, for any set of target directions."""

    def __init__(
        self,
        m: FloatArray,
        f_int: FloatArray,
        f0: FloatArray,
        model: ContactModel,
        mu: float,
        gamma_m: FloatArray,
        dp_lo: FloatArray,
        dp_hi: FloatArray,
        fmin_n: float,
        cones: bool = True,
        fmax_n: FloatArray | None = None,
    ):
        self.m, self.n = m, m.shape[1]
        self.dp_lo, self.dp_hi = dp_lo, dp_hi
        self.d = np.maximum(np.maximum(np.abs(dp_lo), np.abs(dp_hi)), 1.0)
        self.a_ub, self.b_ub = self._cone_rows(f_int, f0, model, mu, gamma_m, fmin_n, cones)
        if fmax_n is not None:
            # a passive support's skin limit: its normal force at most limit × area
            cap = np.asarray(fmax_n, dtype=float)
            rows = np.flatnonzero(np.isfinite(cap))
            if rows.size:
                mc, ni = model.dim, model.normal_index
                fi = f_int.reshape(self.n, mc, self.n)[rows, ni, :] * self.d[None, :]
                f0n = f0.reshape(self.n, mc)[rows, ni]
                self.a_ub = np.vstack([self.a_ub, fi])
                self.b_ub = np.concatenate([self.b_ub, np.maximum(cap[rows], f0n) - f0n])

    def _cone_rows(
        self,
        f_int: FloatArray,
        f0: FloatArray,
        model: ContactModel,
        mu: float,
        gamma: FloatArray,
        fmin_n: float,
        cones: bool,
    ) -> tuple[FloatArray, FloatArray]:
        n, mc = self.n, model.dim
        ni = model.normal_index
        f0 = f0.reshape(n, mc)
        fi = f_int.reshape(n, mc, n) * self.d[None, None, :]
        rows, rhs = [], []
        # normal-force floor: −(f0n + Δfn) ≤ −fmin
        rows.append(-fi[:, ni, :])
        rhs.append(f0[:, ni] - fmin_n)
        if cones and model.has_friction:
            mu_in = mu * math.cos(math.pi / FACETS)  # inscribed pyramid: conservative
            for j in range(FACETS):
                c, s = math.cos(2 * math.pi * j / FACETS), math.sin(2 * math.pi * j / FACETS)
                a = c * fi[:, 0, :] + s * fi[:, 1, :] - mu_in * fi[:, ni, :]
                rows.append(a)
                rhs.append(mu_in * f0[:, ni] - c * f0[:, 0] - s * f0[:, 1])
            if model.has_torsion:
                for sign in (1.0, -1.0):
                    rows.append(sign * fi[:, 3, :] - gamma[:, None] * fi[:, ni, :])
                    rhs.append(gamma * f0[:, ni] - sign * f0[:, 3])
        return np.vstack(rows), np.concatenate(rhs)

    def max_scale(self, targets: FloatArray) -> tuple[float, FloatArray]:
        """max s with M ΔP_k = s v_k for every column v_k, all constraints; ΔP (K, n) in Pa."""
        n, k = self.n, targets.shape[1]
        md = self.m * self.d[None, :]
        rs = np.max(np.abs(md), axis=1)
        rs = np.where(rs > 0, 1.0 / np.where(rs > 0, rs, 1.0), 1.0)
        ts = targets * rs[:, None]
        tn = float(np.max(np.abs(ts))) or 1.0
        a_eq = sp_hstack(
            [
                block_diag([csr_matrix(md * rs[:, None])] * k),
                csr_matrix(-(ts / tn).T.reshape(-1, 1)),
            ]
        )
        a_ub = sp_hstack(
            [block_diag([csr_matrix(self.a_ub)] * k), csr_matrix((k * self.a_ub.shape[0], 1))]
        )
        c = np.zeros(n * k + 1)
        c[-1] = -1.0
        bounds = [
            (self.dp_lo[j] / self.d[j], self.dp_hi[j] / self.d[j])
            for _ in range(k)
            for j in range(n)
        ] + [(0, None)]
        res = linprog(
            c,
            A_ub=vstack([a_ub]).tocsr(),
            b_ub=np.tile(self.b_ub, k),
            A_eq=a_eq,
            b_eq=np.zeros(6 * k),
            bounds=bounds,
            method="highs",
        )
        if res.status == 3:
            return math.inf, np.zeros((k, n))
        if res.status != 0:
            return 0.0, np.zeros((k, n))
        x = np.asarray(res.x)
        # + 0.0: a zero reach is reported as 0, not −0
        return max(float(x[-1]) / tn, 0.0) + 0.0, x[:-1].reshape(k, n) * self.d[None, :]

    def max_scale_each(self, targets: FloatArray) -> FloatArray:
        """For every column ``v_k`` separately, the largest ``s_k`` with ``M ΔP_k = s_k v_k`` and
        all constraints (``inf`` where unbounded).

        One LP with independent blocks: the objective ``Σ s_k`` separates, so its optimum
        maximises every ``s_k`` (a dozen separate solves cost a dozen solver start-ups). Each
        ``s_k`` is capped at :data:`UNBOUNDED` (in units of its normalised target) so one
        unbounded direction cannot make the whole LP unbounded; a scale at the cap is reported
        as ``inf``.
        """
        n, k = self.n, targets.shape[1]
        md = self.m * self.d[None, :]
        rs = np.max(np.abs(md), axis=1)
        rs = np.where(rs > 0, 1.0 / np.where(rs > 0, rs, 1.0), 1.0)
        ts = targets * rs[:, None]
        tn = np.max(np.abs(ts), axis=0)
        tn = np.where(tn > 0, tn, 1.0)
        blocks_eq = [
            sp_hstack([csr_matrix(md * rs[:, None]), csr_matrix(-(ts[:, j] / tn[j])[:, None])])
            for j in range(k)
        ]
        a_ub_one = sp_hstack([csr_matrix(self.a_ub), csr_matrix((self.a_ub.shape[0], 1))])
        c = np.zeros(k * (n + 1))
        c[n :: n + 1] = -1.0
        bounds = [
            b
            for _ in range(k)
            for b in [(self.dp_lo[j] / self.d[j], self.dp_hi[j] / self.d[j]) for j in range(n)]
            + [(0.0, UNBOUNDED)]
        ]
        res = linprog(
            c,
            A_ub=block_diag([a_ub_one] * k).tocsr(),
            b_ub=np.tile(self.b_ub, k),
            A_eq=block_diag(blocks_eq).tocsr(),
            b_eq=np.zeros(6 * k),
            bounds=bounds,
            method="highs",
        )
        if res.status != 0:
            # a block infeasible makes the whole LP so: fall back to one solve per direction
            return np.array([self.max_scale(targets[:, j : j + 1])[0] for j in range(k)])
        sk = np.asarray(res.x)[n :: n + 1]
        out = np.where(sk >= UNBOUNDED * (1 - 1e-9), math.inf, np.maximum(sk, 0.0) / tn)
        return out + 0.0


#: Cap of a normalised single-direction scale in :meth:`_Lp.max_scale_each` (1e6 × the target).
UNBOUNDED = 1e6

#: Reach scales below this are the interior-point solver's noise (a box of 1e-14 × the asked one).
SCALE_TOL = 1e-9


def _bounds(
    p0: FloatArray,
    p_lo: FloatArray,
    p_hi: FloatArray,
    actuated: FloatArray,
    skin_max_pa: float | None,
) -> tuple[FloatArray, FloatArray]:
    hi = np.asarray(p_hi, dtype=float).copy()
    if skin_max_pa is not None:
        hi = np.minimum(hi, np.maximum(skin_max_pa, p0))
    lo = np.where(actuated, np.minimum(p_lo, p0), p0)
    hi = np.where(actuated, np.maximum(hi, p0), p0)
    return lo, hi


def _snap(scale: float) -> float:
    """A reach scale below the LP's own tolerance is no reach: report 0, not solver noise."""
    return 0.0 if scale < SCALE_TOL else float(scale)


def reachable_box(
    manipulation: FloatArray,
    internal_force_map: FloatArray,
    contact_forces: FloatArray,
    model: str,
    mu: float,
    gamma_m: FloatArray,
    operating_pressures_pa: FloatArray,
    p_min_pa: FloatArray,
    p_max_pa: FloatArray,
    box_minus: FloatArray,
    box_plus: FloatArray,
    actuated: FloatArray | None = None,
    skin_max_pa: float | None = None,
    min_normal_force_n: float = 0.1,
    support_area_m2: FloatArray | None = None,
) -> BoxReach:
    """Largest reachable fraction of the box ``[−box_minus, box_plus]`` (see module notes).

    Parameters
    ----------
    manipulation : (6, n)
        ``M`` [m/Pa; rad/Pa] at the operating point.
    internal_force_map : (n·m_c, n)
        ``F_int`` [N/Pa, N·m/Pa].
    contact_forces : (n, m_c)
        Operating-point contact forces (contact frames) [N, N·m].
    model : ContactModel
    mu : float
    gamma_m : (n,)
        Torsional friction lengths [m].
    operating_pressures_pa, p_min_pa, p_max_pa : (n,)
        [Pa].
    box_minus, box_plus : (6,)
        Required reach each way [m, rad].
    actuated : (n,) bool, optional
        False for passive supports (no pressure input).
    skin_max_pa : float, optional
        Skin-pressure limit [Pa]: caps the IABs' gauge pressures and, with
        ``support_area_m2``, each passive support's normal force at limit × area.
    min_normal_force_n : float
    support_area_m2 : (n,), optional
        Contact area of each passive support (NaN for an IAB) [m²].

    Returns
    -------
    BoxReach
    """
    mdl = ContactModel(model)
    m = np.asarray(manipulation, dtype=float)
    n = m.shape[1]
    act = np.ones(n, bool) if actuated is None else np.asarray(actuated, bool)
    p0 = np.asarray(operating_pressures_pa, dtype=float)
    p_lo = np.broadcast_to(np.asarray(p_min_pa, float), (n,))
    p_hi = np.broadcast_to(np.asarray(p_max_pa, float), (n,))
    lo, hi = _bounds(p0, p_lo, p_hi, act, skin_max_pa)
    f0 = np.asarray(contact_forces, dtype=float).reshape(-1)
    gam = np.broadcast_to(np.asarray(gamma_m, float), (n,))

    fmax = None
    if skin_max_pa is not None and support_area_m2 is not None:
        area = np.broadcast_to(np.asarray(support_area_m2, float), (n,))
        has = ~act & np.isfinite(area)
        fmax = np.full(n, np.inf)
        fmax[has] = skin_max_pa * area[has]

    def lp(bounds: tuple[FloatArray, FloatArray], cones: bool = True, skin: bool = True) -> _Lp:
        return _Lp(m, internal_force_map, f0, mdl, mu, gam, bounds[0] - p0, bounds[1] - p0,
                   min_normal_force_n, cones, fmax if skin else None)  # fmt: skip

    full = lp((lo, hi))
    minus, plus = np.asarray(box_minus, float), np.asarray(box_plus, float)
    pick = np.array(np.meshgrid(*[[0, 1]] * 6, indexing="ij")).reshape(6, -1)
    verts = np.unique(np.where(pick == 1, plus[:, None], -minus[:, None]).T, axis=0).T
    frac, dp = full.max_scale(verts)
    frac = _snap(frac)
    axes = np.zeros((6, 12))
    axes[np.arange(12) // 2, np.arange(12)] = np.where(np.arange(12) % 2 == 0, 1.0, -1.0)
    axis = np.array([_snap(float(v)) for v in full.max_scale_each(axes)])
    relaxed = {
        "friction cones": _snap(lp((lo, hi), cones=False).max_scale(verts)[0]),
        "skin-pressure limit": _snap(
            lp(_bounds(p0, p_lo, p_hi, act, None), skin=False).max_scale(verts)[0]
        ),
    }
    name, best = max(relaxed.items(), key=lambda kv: kv[1])
    limited = name if best > frac * (1 + 1e-6) + 1e-12 else "pressure limits"
    need = np.stack([plus, minus], axis=1).reshape(-1)
    ratio = np.where(need > 0, axis / np.where(need > 0, need, 1.0), np.inf)
    k = int(np.argmin(ratio))
    sign = "+" if k % 2 == 0 else "−"
    limited += f"; shortest axis {sign}{TWIST_NAMES[k // 2]}"
    return BoxReach(
        float(frac),
        verts,
        p0[None, :] + dp,
        axis[1::2].copy(),
        axis[0::2].copy(),
        limited,
        lo,
        hi,
        {k: float(v) for k, v in relaxed.items()},
    )


@dataclass(frozen=True)
class BoxVerification:
    """Every vertex of ``fraction × box`` checked on the nonlinear contact model.

    Attributes
    ----------
    fraction : float
    targets : (6, K)
        The poses checked [m, rad].
    reached : (K,) bool
        Pressures within limits hold the head exactly there with every cone respected, and the
        head's own equilibrium at those pressures is within :data:`POSE_TOLERANCE` of it.
    pressures_pa : (K, n)
    pose_error : (K, 2)
        Translation [m] and rotation [rad] error of the independently solved equilibrium.
    cone_utilisation : (K,)
        Largest friction utilisation at the vertex.
    """

    fraction: float
    targets: FloatArray
    reached: NDArray[np.bool_]
    pressures_pa: FloatArray
    pose_error: FloatArray
    cone_utilisation: FloatArray

    @property
    def all_reached(self) -> bool:
        return bool(np.all(self.reached))


def _utilisation(statics: NonlinearStatics, u: FloatArray, p: FloatArray, mu: float) -> float:
    fn, ft, _, _, _ = statics.contact_loads(u, p)
    t = np.linalg.norm(ft, axis=1)
    return float(np.max(np.where(fn > 0, t / (mu * np.maximum(fn, 1e-300)), np.inf)))


def verify_box(
    statics: NonlinearStatics,
    fraction: float,
    vertices: FloatArray,
    start_pressures_pa: FloatArray,
    p_min_pa: FloatArray,
    p_max_pa: FloatArray,
    mu: float,
    actuated: FloatArray | None = None,
    operating_pressures_pa: FloatArray | None = None,
    stop_on_failure: bool = False,
) -> BoxVerification:
    """Check every vertex of ``fraction × vertices`` on the nonlinear model (module notes).

    Parameters
    ----------
    statics : NonlinearStatics
        Built at the operating point (its preloads are the hold's friction forces).
    fraction : float
    vertices : (6, K)
        Full-size box vertices [m, rad].
    start_pressures_pa : (K, n)
        Starting guesses (the linear model's pressures).
    p_min_pa, p_max_pa : (n,)
        Limits the pressures must stay in (skin limit already applied) [Pa].
    mu : float
        Friction coefficient (utilisation ≤ 1 is required).
    actuated : (n,) bool, optional
        Passive supports keep their (ignored) pressure.
    operating_pressures_pa : (n,), optional
        Where passive supports sit (default: the start).
    stop_on_failure : bool
        Stop at the first vertex not reached (enough to refute a claim); the vertices after it
        are reported not reached (unchecked, so never claimed).

    Returns
    -------
    BoxVerification
    """
    targets = fraction * np.asarray(vertices, dtype=float)
    k, n = targets.shape[1], statics.points_m.shape[0]
    act = np.ones(n, bool) if actuated is None else np.asarray(actuated, bool)
    lo = np.broadcast_to(np.asarray(p_min_pa, float), (n,))[act]
    hi = np.broadcast_to(np.asarray(p_max_pa, float), (n,))[act]
    scale = np.maximum(hi - lo, 1.0)
    weight = max(statics.head_mass_kg * GRAVITY_M_S2, 1.0)
    length = float(np.sqrt(np.mean(np.sum(statics.points_m**2, 1))))
    wscale = np.array([1, 1, 1, 1 / length, 1 / length, 1 / length]) / weight
    reached = np.zeros(k, bool)
    press = np.zeros((k, n))
    err = np.full((k, 2), np.inf)
    util = np.full(k, np.inf)
    for j in range(k):
        if stop_on_failure and j and not reached[j - 1]:
            break  # the previous vertex refutes the claim (every path that fails leaves False)
        u = targets[:, j]
        base = np.asarray(
            start_pressures_pa[j] if operating_pressures_pa is None else operating_pressures_pa,
            dtype=float,
        ).copy()

        def full(x: FloatArray, base: FloatArray = base) -> FloatArray:
            p = base.copy()
            p[act] = lo + x * scale
            return p

        x0 = np.clip((np.asarray(start_pressures_pa[j], float)[act] - lo) / scale, 0.0, 1.0)
        try:
            # Among the pressures that hold the head at the vertex (8 unknowns, 6 equations),
            # the small second block picks the one nearest the linear model's, which meets the
            # floor and the cones: the search is not free to wander to a slipping solution.
            sol = least_squares(
                lambda x, u=u, x0=x0: np.concatenate(
                    [wscale * statics.wrench(u, full(x)), REGULARISE * (x - x0)]
                ),
                x0,
                jac=lambda x, u=u: np.vstack(
                    [
                        wscale[:, None] * statics.pressure_jacobian(u, full(x))[:, act] * scale,
                        REGULARISE * np.eye(x.size),
                    ]
                ),
                bounds=(0.0, 1.0),
                xtol=1e-12,
                ftol=1e-12,
                gtol=1e-12,
                max_nfev=60,
            )
            p = full(sol.x)
            press[j] = p
            if np.max(np.abs(sol.fun[:6])) > 1e-4:  # the operating point's own tolerance
                continue  # no pressures in range hold the head there
            util[j] = _utilisation(statics, u, p, mu)
            got = statics.solve(p, u0=np.zeros(6))
        except (ValueError, RuntimeError):  # actuator domain left, or no equilibrium found
            continue
        err[j] = [np.linalg.norm(got[:3] - u[:3]), np.linalg.norm(got[3:] - u[3:])]
        reached[j] = bool(
            util[j] <= 1.0 and err[j, 0] <= POSE_TOLERANCE[0] and err[j, 1] <= POSE_TOLERANCE[1]
        )
    return BoxVerification(float(fraction), targets, reached, press, err, util)
