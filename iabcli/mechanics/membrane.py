"""Axisymmetric finite inflation of a clamped, ring-reinforced hyperelastic disc (the physical IAB).

Reference configuration: a flat disc of radius ``a`` and thickness ``H`` clamped at its rim; a
material point at reference radius ``rho`` moves to ``(r, z)``. With ``s`` the deformed arc length
and ``psi`` the angle of the meridian below the horizontal,

    l1 = ds/drho (meridional stretch),  l2 = r/rho (hoop stretch),  dr/drho = l1 cos psi,
    dz/drho = -l1 sin psi.

Cauchy tensions per unit deformed length are ``t1 = H Wm_1 / l2`` and ``t2 = H Wm_2 / l1`` with
``Wm(l1, l2) = W(l1, l2, 1/(l1 l2))`` (plane stress, incompressible). Equilibrium (Adkins & Rivlin
1952; Yang & Feng 1970):

    d(rho Wm_1)/drho = Wm_2 cos psi                      (meridional)
    t1 dpsi/ds + t2 sin(psi)/r = P                       (normal)

In dimensionless form (``x = rho/a``, ``p = P a / (mu H)``, ``Wm`` in units of ``mu``)::

    l2' = (l1 cos psi - l2)/x
    l1' = [(Wm_2 cos psi - Wm_1)/x - Wm_12 l2'] / Wm_11
    psi' = (p l1 l2 - Wm_2 sin(psi)/x) / Wm_1

with a regular pole (``l1 = l2 = lam0``, ``psi ~ p lam0^2 x / (2 Wm_1)``) and the clamp
``l2(1) = 1``. The hoop rings are the fibre term at 90 deg; their density ramps up from zero at
the pole as ``1 - exp(-(x/x_core)^2)`` (the innermost ring has a finite radius; uniform rings
down to the pole make the pole singular because ``Wm_1 != Wm_2`` there).

Contact: against a frictionless rigid surface whose lowest point is on the axis at height
``s`` (the standoff) -- a plane or a sphere of radius ``R_h`` -- the membrane follows the surface
over ``0 <= x <= x_c``; there ``psi`` is the surface slope and only the meridional equation holds
(the normal equation gives the contact pressure). At the contact edge the tangent is continuous.
The force on the surface follows from the vertical equilibrium of the contact cap::

    F_n = P pi c^2 - 2 pi c t1(c) sin psi_c         (c = r(x_c); = P pi c^2 on a plane)

and equally from the whole membrane: ``F_n = P pi a^2 - 2 pi a t1(a) sin psi(a)``; tests check
both. See docs/model.md, "Membrane model".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import integrate, interpolate

from .energies import StrainEnergy
from .sphere import InflationDomainError, LimitPoint

__all__ = [
    "ClampedMembrane",
    "MembraneState",
    "MembraneProfile",
    "DEFAULT_RING_CORE_FRACTION",
    "shoot_free_scalar",
    "solve_free_bvp",
    "foppl_hencky_apex",
]

#: Radius (fraction of the disc radius) of the unreinforced centre of the ring pattern.
DEFAULT_RING_CORE_FRACTION = 0.1

_EPS = 1e-5  # pole-series start radius (fraction of a)
_PSI_DEAD = 6.0  # a meridian turned by more than this (rad) has curled up: the shot failed


def _graded_nodes(n_log: int, n_lin: int, knee: float = 0.05) -> np.ndarray:
    # Geometric near the pole (the system's 1/x terms demand steps ~ x), uniform beyond.
    a = np.geomspace(_EPS, knee, n_log, endpoint=False)
    b = np.linspace(knee, 1.0, n_lin)
    x = np.concatenate([a, b])
    return (x - _EPS) / (1.0 - _EPS)  # normalised 0..1


@dataclass(frozen=True)
class MembraneState:
    """Solved states of a :class:`ClampedMembrane` (arrays of the batch shape).

    Attributes
    ----------
    pressure_pa
        Gauge pressure (Pa).
    pole_stretch
        Stretch at the pole ``lam0``.
    apex_height_m
        Height of the pole above the base plane (m): the free apex height, or the standoff when
        in contact.
    volume_m3
        Volume enclosed between the membrane and the base plane (m^3).
    contact_radius_m
        Deformed radius of the contact patch ``c`` (m), 0 when free.
    contact_fraction
        Reference radius of the contact patch over ``a``.
    normal_force_n
        Force on the contacting surface along the axis (N), 0 when free.
    rim_force_n
        The same force from the clamp's vertical reaction, ``P pi a^2 - 2 pi a t1 sin psi``
        (N); equals ``normal_force_n`` at equilibrium (a check).
    rim_residual
        Clamp residual ``l2(1) - 1`` of the solution (0 to solver tolerance).
    """

    pressure_pa: np.ndarray
    pole_stretch: np.ndarray
    apex_height_m: np.ndarray
    volume_m3: np.ndarray
    contact_radius_m: np.ndarray
    contact_fraction: np.ndarray
    normal_force_n: np.ndarray
    rim_force_n: np.ndarray
    rim_residual: np.ndarray


@dataclass(frozen=True)
class MembraneProfile:
    """The deformed meridian of one state, from the pole to the rim.

    Attributes
    ----------
    reference_radius_m, radius_m, height_m : ndarray, shape (n,)
        Reference radius ``rho``, deformed radius ``r`` and height ``z`` above the base (m).
    meridional_stretch, hoop_stretch : ndarray, shape (n,)
        ``l1`` and ``l2``.
    meridional_tension_n_per_m, hoop_tension_n_per_m : ndarray, shape (n,)
        Cauchy tensions ``t1``, ``t2`` (N/m).
    """

    reference_radius_m: np.ndarray
    radius_m: np.ndarray
    height_m: np.ndarray
    meridional_stretch: np.ndarray
    hoop_stretch: np.ndarray
    meridional_tension_n_per_m: np.ndarray
    hoop_tension_n_per_m: np.ndarray


@dataclass(frozen=True)
class ClampedMembrane:
    """A flat clamped disc membrane with optional hoop-ring reinforcement.

    Parameters
    ----------
    energy
        Matrix strain energy; its fibre term is the ring reinforcement (use
        :meth:`StrainEnergy.with_fibre` with ``pi/2``). A fibre at another angle is allowed.
    radius_m, thickness_m
        Disc radius ``a`` and reference thickness ``H`` (m).
    ring_core_fraction
        Radius of the unreinforced centre over ``a`` (the fibre density ramps in over it).
    n_log, n_lin
        Steps of the fixed-step RK4 integrator near the pole (geometric) and beyond (uniform).
    """

    energy: StrainEnergy
    radius_m: float
    thickness_m: float
    ring_core_fraction: float = DEFAULT_RING_CORE_FRACTION
    n_log: int = 40
    n_lin: int = 160

    def __post_init__(self):
        for name in ("radius_m", "thickness_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InflationDomainError(f"{name.replace('_m', '')} must be positive (got {v:g} m)")
        if self.thickness_m >= self.radius_m:
            raise InflationDomainError(f"thickness {self.thickness_m:g} m must be much smaller than "
                                       f"the radius {self.radius_m:g} m (membrane model)")
        if not (0.0 < self.ring_core_fraction < 1.0):
            raise InflationDomainError("ring_core_fraction must be in (0, 1)")

    # ---------------------------------------------------------------- scales
    @property
    def mu_pa(self) -> float:
        return self.energy.shear_modulus_pa

    @property
    def pressure_scale_pa(self) -> float:
        """``mu H / a`` (Pa): the dimensionless pressure is ``P / pressure_scale_pa``."""
        return self.mu_pa * self.thickness_m / self.radius_m

    @property
    def force_scale_n(self) -> float:
        """``mu H a`` (N)."""
        return self.mu_pa * self.thickness_m * self.radius_m

    @cached_property
    def _xi(self) -> np.ndarray:
        return _graded_nodes(self.n_log, self.n_lin)

    @cached_property
    def _xi_contact(self) -> np.ndarray:
        return _graded_nodes(max(self.n_log // 2, 10), max(self.n_lin // 3, 20))

    def fibre_density(self, x):
        """Ring density at reference radius fraction ``x`` (0 at the pole, -> 1 outside the core)."""
        return -np.expm1(-(np.asarray(x, dtype=float) / self.ring_core_fraction) ** 2)

    def _derivs(self, l1, l2, x):
        w = self.fibre_density(x) if self.energy.c4_pa else 1.0
        m = self.energy.membrane_derivatives(l1, l2, w)
        inv = 1.0 / self.mu_pa
        return tuple(v * inv for v in m)

    # ---------------------------------------------------------------- the ODE right-hand sides
    def _free_rhs(self, x, l1, l2, psi, pbar):
        m1, m2, m11, m12, _ = self._derivs(l1, l2, x)
        c, s = np.cos(psi), np.sin(psi)
        dl2 = (l1 * c - l2) / x
        dl1 = ((m2 * c - m1) / x - m12 * dl2) / m11
        dpsi = (pbar * l1 * l2 - m2 * s / x) / m1
        dz = l1 * s  # drop below the pole
        dv = np.pi * (x * l2) ** 2 * l1 * s
        return dl1, dl2, dpsi, dz, dv

    def _contact_rhs(self, x, l1, l2, khead):
        m1, m2, m11, m12, _ = self._derivs(l1, l2, x)
        s = -khead * x * l2
        c = np.sqrt(np.maximum(1.0 - s * s, 0.0))
        dl2 = (l1 * c - l2) / x
        dl1 = ((m2 * c - m1) / x - m12 * dl2) / m11
        dz = l1 * s
        dv = np.pi * (x * l2) ** 2 * l1 * s
        return dl1, dl2, dz, dv

    # ---------------------------------------------------------------- batch RK4 shooting
    def _shoot(self, lam0, pbar, xc, khead, profile: bool = False):
        """Integrate a batch of shots from the pole to the rim with fixed-step RK4.

        ``lam0``, ``pbar``, ``xc`` (contact radius fraction, 0 = free), ``khead`` (= a/R_head, 0
        for a plane) are 1-D arrays of one length ``B``. Returns a dict of end values (and the
        node-wise profile when ``profile``).
        """
        lam0, pbar, xc, khead = (np.asarray(v, dtype=float) for v in
                                 np.broadcast_arrays(lam0, pbar, xc, khead))
        n = lam0.shape[0]
        alive = np.ones(n, dtype=bool)
        l1 = lam0.copy()
        l2 = lam0.copy()
        zeta = np.zeros(n)
        vol = np.zeros(n)
        has_contact = xc > _EPS
        prof = [] if profile else None
        if profile:
            prof.append((np.full(n, _EPS), l1.copy(), l2.copy(), np.zeros(n), zeta.copy()))
        if np.any(has_contact):
            xi = self._xi_contact
            x0 = np.where(has_contact, _EPS, 0.0)
            span = np.where(has_contact, xc - _EPS, 0.0)
            for k in range(xi.size - 1):
                xa = x0 + span * xi[k]
                h = span * (xi[k + 1] - xi[k])
                xa_safe = np.where(has_contact, xa, 1.0)

                def f(xx, y1, y2):
                    return self._contact_rhs(xx, y1, y2, khead)

                y = (l1, l2, zeta, vol)
                k1 = f(xa_safe, y[0], y[1])
                k2 = f(xa_safe + 0.5 * h, y[0] + 0.5 * h * k1[0], y[1] + 0.5 * h * k1[1])
                k3 = f(xa_safe + 0.5 * h, y[0] + 0.5 * h * k2[0], y[1] + 0.5 * h * k2[1])
                k4 = f(xa_safe + h, y[0] + h * k3[0], y[1] + h * k3[1])
                upd = [yy + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
                       for yy, a1, a2, a3, a4 in zip(y, k1, k2, k3, k4)]
                ok = has_contact & alive
                l1, l2, zeta, vol = (np.where(ok, u, yy) for u, yy in zip(upd, y))
                bad = ok & ~((l1 > 0.05) & (l2 > 0.05) & np.isfinite(l1) & np.isfinite(l2))
                alive &= ~bad
                l1 = np.where(alive, l1, 1.0)
                l2 = np.where(alive, l2, 1.0)
                if profile:
                    prof.append((xa + h, l1.copy(), l2.copy(),
                                 np.arcsin(np.clip(-khead * (xa + h) * l2, -1, 1)), zeta.copy()))
        # contact edge quantities
        x_edge = np.where(has_contact, xc, _EPS)
        m1e, m2e, _, _, _ = self._derivs(l1, l2, x_edge)
        r_edge = np.where(has_contact, xc * l2, 0.0)
        psi = np.where(has_contact, np.arcsin(np.clip(-khead * r_edge, -1.0, 1.0)),
                       pbar * lam0 ** 2 * _EPS / (m1e + m2e))
        t1_edge = np.where(has_contact, m1e / l2, 0.0)
        # free part
        xi = self._xi
        x0 = np.where(has_contact, xc, _EPS)
        span = 1.0 - x0
        for k in range(xi.size - 1):
            xa = x0 + span * xi[k]
            h = span * (xi[k + 1] - xi[k])
            y = (l1, l2, psi, zeta, vol)
            k1 = self._free_rhs(xa, l1, l2, psi, pbar)
            y2 = [yy + 0.5 * h * kk for yy, kk in zip(y, k1)]
            k2 = self._free_rhs(xa + 0.5 * h, y2[0], y2[1], y2[2], pbar)
            y3 = [yy + 0.5 * h * kk for yy, kk in zip(y, k2)]
            k3 = self._free_rhs(xa + 0.5 * h, y3[0], y3[1], y3[2], pbar)
            y4 = [yy + h * kk for yy, kk in zip(y, k3)]
            k4 = self._free_rhs(xa + h, y4[0], y4[1], y4[2], pbar)
            upd = [yy + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
                   for yy, a1, a2, a3, a4 in zip(y, k1, k2, k3, k4)]
            l1, l2, psi, zeta, vol = (np.where(alive, u, yy) for u, yy in zip(upd, y))
            bad = alive & ~((l1 > 0.05) & (l2 > 0.05) & (np.abs(psi) < _PSI_DEAD) & np.isfinite(l1)
                            & np.isfinite(l2) & np.isfinite(psi))
            alive &= ~bad
            l1 = np.where(alive, l1, 1.0)
            l2 = np.where(alive, l2, 1.0)
            psi = np.where(alive, psi, 0.0)
            if profile:
                prof.append((xa + h, l1.copy(), l2.copy(), psi.copy(), zeta.copy()))
        m1r, m2r, _, _, _ = self._derivs(l1, l2, np.ones(n))
        t1_rim = m1r / l2
        residual = np.where(alive, l2 - 1.0, -1.0)
        force = pbar * np.pi * r_edge ** 2 - 2.0 * np.pi * r_edge * t1_edge * np.sin(
            np.where(has_contact, psi_edge_from(khead, r_edge), 0.0))
        rim_force = pbar * np.pi - 2.0 * np.pi * t1_rim * np.sin(psi)
        out = dict(residual=residual, alive=alive, height=zeta, volume=vol + np.pi * 0.0,
                   force=np.where(has_contact, force, 0.0),
                   rim_force=np.where(alive, rim_force, np.nan), contact_radius=r_edge,
                   psi_rim=psi)
        if profile:
            out["profile"] = prof
        return out

    # ---------------------------------------------------------------- batch root finding
    @staticmethod
    def _illinois(fun, lo, hi, glo, ghi, xtol, maxit=80):
        lo, hi, glo, ghi = (np.array(v, dtype=float) for v in (lo, hi, glo, ghi))
        n = lo.size
        u = 0.5 * (lo + hi)
        side = np.zeros(n)
        active = np.arange(n)
        last = {}
        for _ in range(maxit):
            if not active.size:
                break
            a, b, ga, gb = lo[active], hi[active], glo[active], ghi[active]
            with np.errstate(divide="ignore", invalid="ignore"):
                cand = (a * gb - b * ga) / (gb - ga)
            cand = np.where(np.isfinite(cand) & (cand > np.minimum(a, b))
                            & (cand < np.maximum(a, b)), cand, 0.5 * (a + b))
            res = fun(cand, active)
            g = res["residual"]
            for key, val in res.items():
                if key not in last:
                    last[key] = np.zeros(n, dtype=np.asarray(val).dtype)
                last[key][active] = val
            u[active] = cand
            same_b = np.sign(g) == np.sign(gb)
            sd = side[active]
            nb = np.where(same_b, cand, b)
            ngb = np.where(same_b, g, gb)
            na = np.where(same_b, a, cand)
            nga = np.where(same_b, np.where(sd == 1, ga * 0.5, ga), g)
            ngb = np.where(~same_b & (sd == -1), ngb * 0.5, ngb)
            lo[active], hi[active], glo[active], ghi[active] = na, nb, nga, ngb
            side[active] = np.where(same_b, 1, -1)
            done = (np.abs(nb - na) <= xtol * np.maximum(np.abs(cand), 1.0)) | (g == 0.0)
            active = active[~done]
        return u, last

    def _solve_pressure(self, lam0, xc, khead):
        """Dimensionless pressure that clamps the rim, for given pole stretch and contact radius."""
        lam0, xc, khead = (np.asarray(v, dtype=float).ravel() for v in
                           np.broadcast_arrays(lam0, xc, khead))
        n = lam0.size
        lo = np.zeros(n)
        glo = self._shoot(lam0, lo, xc, khead)["residual"]
        hi = np.full(n, 4.0 * (1.0 + self.energy.c4_pa / self.mu_pa) * (lam0 - 1.0) + 1.0)
        for _ in range(30):
            ghi = self._shoot(lam0, hi, xc, khead)["residual"]
            need = ghi > 0.0
            if not np.any(need):
                break
            lo = np.where(need, hi, lo)
            glo = np.where(need, ghi, glo)
            hi = np.where(need, hi * 2.0, hi)

        def fun(p, idx):
            return self._shoot(lam0[idx], p, xc[idx], khead[idx])

        lo0, hi0 = lo.copy(), hi.copy()
        p, res = self._illinois(fun, lo, hi, glo, ghi, 1e-12)
        return self._rescue(fun, p, res, lo0, hi0)

    def _solve_pole(self, pbar, xc, khead, lo, hi):
        """Pole stretch in the bracket ``[lo, hi]`` that clamps the rim at given pressure."""
        pbar, xc, khead, lo, hi = (np.asarray(v, dtype=float).ravel() for v in
                                   np.broadcast_arrays(pbar, xc, khead, lo, hi))
        glo = self._shoot(lo, pbar, xc, khead)["residual"]
        ghi = self._shoot(hi, pbar, xc, khead)["residual"]

        def fun(lam, idx):
            return self._shoot(lam, pbar[idx], xc[idx], khead[idx])

        lam, res = self._illinois(fun, lo.copy(), hi.copy(), glo, ghi, 1e-13)
        lam, res = self._rescue(fun, lam, res, lo, hi)
        return lam, res, (glo, ghi)

    def _rescue(self, fun, u, res, lo, hi, tol=1e-7, n_scan=128):
        """Re-solve members whose bracketed solve ended on a failed (curled) shot.

        Near a clamped solution of a strongly ring-reinforced membrane the shooting residual is
        steep (sensitivity ~1e4) and curled shots can sit between good ones, so regula falsi may
        converge onto a jump instead of a root. For those members: scan the bracket densely,
        take the last sign change between two surviving shots (the root bordering the
        surviving positive side), zoom in up to three times, and solve there again.
        """
        bad = np.nonzero(~(np.abs(res["residual"]) <= tol))[0]
        if not bad.size:
            return u, res
        a, b = lo[bad].copy(), hi[bad].copy()
        t = np.linspace(0.0, 1.0, n_scan)
        found = np.zeros(bad.size, dtype=bool)
        for _ in range(3):
            grid = a[:, None] + (b - a)[:, None] * t
            rr = fun(grid.ravel(), np.repeat(bad, n_scan))
            g = rr["residual"].reshape(bad.size, n_scan)
            alive = rr["alive"].reshape(bad.size, n_scan)
            ok = alive[:, :-1] & alive[:, 1:] & (np.sign(g[:, :-1]) != np.sign(g[:, 1:]))
            jump = np.sign(g[:, :-1]) != np.sign(g[:, 1:])
            for i in range(bad.size):
                if found[i]:
                    continue
                ks = np.nonzero(ok[i])[0]
                if ks.size:
                    k = ks[-1]
                    a[i], b[i] = grid[i, k], grid[i, k + 1]
                    found[i] = True
                else:
                    ks = np.nonzero(jump[i])[0]
                    if ks.size:  # zoom into the last jump
                        k = ks[-1]
                        a[i], b[i] = grid[i, k], grid[i, k + 1]
            if np.all(found):
                break
        if not np.any(found):
            return u, res
        sel = bad[found]
        ga = fun(a[found], sel)["residual"]
        gb = fun(b[found], sel)["residual"]

        def sub(v, idx):
            return fun(v, sel[idx])

        u2, res2 = self._illinois(sub, a[found], b[found], ga, gb, 1e-13)
        u = u.copy()
        u[sel] = u2
        res = {k: v.copy() for k, v in res.items()}
        for k in res:
            if k in res2:
                res[k][sel] = res2[k]
        return u, res

    # ---------------------------------------------------------------- public API
    def state_from_pole_stretch(self, pole_stretch, contact_fraction=0.0,
                                head_radius_m: float = math.inf) -> MembraneState:
        """Solve for the pressure given the pole stretch (and contact extent); vectorised.

        Parameters
        ----------
        pole_stretch : array_like
            ``lam0 > 1``.
        contact_fraction : array_like
            Reference radius of the contact patch over ``a`` (0 = free inflation).
        head_radius_m
            Radius of the contacting sphere (``inf`` = plane).
        """
        lam0 = np.asarray(pole_stretch, dtype=float)
        if not np.all(np.isfinite(lam0)) or np.any(lam0 <= 1.0):
            raise InflationDomainError("pole stretch must be > 1 (inflation only)")
        shape = np.broadcast(lam0, np.asarray(contact_fraction)).shape
        kh = self.radius_m / head_radius_m
        p, res = self._solve_pressure(lam0, contact_fraction, kh)
        return self._state(p, np.broadcast_to(lam0, shape).ravel(),
                           np.broadcast_to(contact_fraction, shape).ravel(), res, shape)

    def _state(self, pbar, lam0, xc, res, shape) -> MembraneState:
        ps, fs, a = self.pressure_scale_pa, self.force_scale_n, self.radius_m
        r = lambda v: np.asarray(v, dtype=float).reshape(shape)  # noqa: E731
        return MembraneState(r(pbar * ps), r(lam0), r(res["height"] * a),
                             r(res["volume"] * a ** 3), r(res["contact_radius"] * a), r(xc),
                             r(res["force"] * fs), r(res["rim_force"] * fs), r(res["residual"]))

    @cached_property
    def free_branch(self):
        """Tabulated free inflation on the stable branch: ``(lam0, P_pa, h_m, V_m3, states)``.

        Scans the pole stretch from 1.001 to 4 (60 values); shots that fail to clamp the rim
        (residual > 1e-7) are dropped. The branch ends at the first pressure maximum.
        """
        lam0 = 1.0 + np.geomspace(1e-3, 3.0, 60)
        st = self.state_from_pole_stretch(lam0)
        good = np.abs(st.rim_residual) <= 1e-7
        if good.sum() < 10:
            raise RuntimeError("free inflation could not be solved for this membrane (shooting "
                               "failed); try a larger ring_core_fraction")
        lam0, p = lam0[good], st.pressure_pa[good]
        h, v = st.apex_height_m[good], st.volume_m3[good]
        rising = np.diff(p) > 0.0
        stop = int(np.argmin(rising)) + 1 if not np.all(rising) else p.size
        return (lam0[:stop], p[:stop], h[:stop], v[:stop], (lam0, p))

    @cached_property
    def limit_point(self) -> LimitPoint | None:
        """The first pressure maximum of free inflation, or ``None`` up to pole stretch 4."""
        lam_b, _, _, _, (lam_all, p_all) = self.free_branch
        if lam_b.size == lam_all.size:
            return None
        k = lam_b.size - 1
        if k == 0:
            return LimitPoint(float(p_all[0]), float(lam_all[0]))
        lo, hi = lam_all[k - 1], lam_all[min(k + 1, lam_all.size - 1)]
        fine = np.linspace(lo, hi, 41)
        st = self.state_from_pole_stretch(fine)
        pp = np.where(np.abs(st.rim_residual) <= 1e-7, st.pressure_pa, -np.inf)
        j = int(np.argmax(pp))
        if 0 < j < fine.size - 1 and np.all(np.isfinite(pp[j - 1:j + 2])):
            c2, c1, c0 = np.polyfit(fine[j - 1:j + 2] - fine[j], pp[j - 1:j + 2], 2)
            if c2 < 0:
                return LimitPoint(float(c0 - c1 * c1 / (4.0 * c2)),
                                  float(fine[j] - c1 / (2.0 * c2)))
        return LimitPoint(float(pp[j]), float(fine[j]))

    def free_state(self, *, pressure_pa=None, apex_height_m=None) -> MembraneState:
        """Free inflation on the stable branch at given pressures or apex heights; vectorised.

        Raises
        ------
        InflationDomainError
            Pressure negative or at/above the limit point (or beyond the scanned range), apex
            height negative or above the stable branch's reach.
        """
        if (pressure_pa is None) == (apex_height_m is None):
            raise ValueError("give exactly one of pressure_pa, apex_height_m")
        lam_t, p_t, h_t, _, _ = self.free_branch
        lam_t = np.concatenate([[1.0], lam_t])
        p_t = np.concatenate([[0.0], p_t])
        h_t = np.concatenate([[0.0], h_t])
        lim = self.limit_point
        if pressure_pa is not None:
            q = np.asarray(pressure_pa, dtype=float)
            if not np.all(np.isfinite(q)) or np.any(q < 0.0):
                raise InflationDomainError("pressure must be finite and >= 0 (gauge)")
            top = lim.pressure_pa if lim is not None else p_t[-1]
            if np.any(q >= top):
                worst = float(np.max(q))
                if lim is not None:
                    raise InflationDomainError(
                        f"pressure {worst:.6g} Pa is at or above the membrane's limit point "
                        f"{lim.pressure_pa:.6g} Pa (pole stretch {lim.stretch:.4g}): it snaps "
                        f"through, no stable state")
                raise InflationDomainError(f"pressure {worst:.6g} Pa is beyond the scanned range "
                                           f"({top:.6g} Pa at pole stretch {lam_t[-1]:.3g})")
            key, tab = q, p_t
        else:
            q = np.asarray(apex_height_m, dtype=float)
            if not np.all(np.isfinite(q)) or np.any(q < 0.0):
                raise InflationDomainError("apex height must be finite and >= 0")
            if np.any(q >= h_t[-1]):
                raise InflationDomainError(
                    f"apex height {float(np.max(q)):.6g} m is beyond the stable branch (at most "
                    f"{h_t[-1]:.6g} m" + (" before the limit point)" if lim else ")"))
            key, tab = q, h_t
        shape = q.shape
        flat = key.ravel()
        zero = flat == 0.0
        n = flat.size
        out = dict(pbar=np.zeros(n), lam=np.ones(n), height=np.zeros(n), volume=np.zeros(n),
                   force=np.zeros(n), rim_force=np.zeros(n), contact_radius=np.zeros(n),
                   residual=np.zeros(n))
        idx = np.nonzero(~zero)[0]
        if idx.size:
            fk = flat[idx]
            k = np.clip(np.searchsorted(tab, fk, side="right"), 1, tab.size - 1)
            lo = np.maximum(lam_t[k - 1], 1.0 + 1e-9)
            hi = lam_t[k]
            if pressure_pa is not None:
                pbar = fk / self.pressure_scale_pa
                lam, res, _ = self._solve_pole(pbar, 0.0, 0.0, lo, hi)
                res = dict(res, pbar=pbar)
            else:
                target = fk / self.radius_m

                def fun(lam, sub):
                    p, r = self._solve_pressure(lam, 0.0, 0.0)
                    return dict(r, pbar=p, residual=r["height"] - target[sub])

                glo = h_t[k - 1] / self.radius_m - target
                ghi = h_t[k] / self.radius_m - target
                lam, res = self._illinois(fun, lo, hi, glo, ghi, 1e-12)
                res = dict(res)
                _, r2 = self._solve_pressure(lam, 0.0, 0.0)
                res = dict(r2, pbar=res["pbar"])
            out["lam"][idx] = lam
            for key2 in ("pbar", "height", "volume", "force", "rim_force", "contact_radius"):
                out[key2][idx] = res[key2]
            out["residual"][idx] = res["residual"]
        return self._state(out["pbar"], out["lam"], np.zeros(n), out, shape)

    def profile(self, pole_stretch: float, pressure_pa: float, contact_fraction: float = 0.0,
                head_radius_m: float = math.inf) -> MembraneProfile:
        """The deformed meridian of one solved state (pass the values of a :class:`MembraneState`)."""
        kh = self.radius_m / head_radius_m
        res = self._shoot(np.array([pole_stretch]), np.array([pressure_pa / self.pressure_scale_pa]),
                          np.array([contact_fraction]), np.array([kh]), profile=True)
        rows = res["profile"]
        x = np.array([row[0][0] for row in rows])
        l1 = np.array([row[1][0] for row in rows])
        l2 = np.array([row[2][0] for row in rows])
        zeta = np.array([row[4][0] for row in rows])
        a, hgt = self.radius_m, float(res["height"][0])
        m1, m2, _, _, _ = self._derivs(l1, l2, x)
        x = np.concatenate([[0.0], x])
        l1 = np.concatenate([[l1[0]], l1])
        l2 = np.concatenate([[l2[0]], l2])
        zeta = np.concatenate([[0.0], zeta])
        m1 = np.concatenate([[m1[0]], m1])
        m2 = np.concatenate([[m2[0]], m2])
        th = self.mu_pa * self.thickness_m
        return MembraneProfile(x * a, x * l2 * a, (hgt - zeta) * a, l1, l2, th * m1 / l2,
                               th * m2 / l1)


def psi_edge_from(khead, r_edge):
    """Meridian angle of a sphere (curvature ``khead`` = a/R) at deformed radius ``r_edge`` (in a)."""
    return np.arcsin(np.clip(-khead * r_edge, -1.0, 1.0))


# ---------------------------------------------------------------------------- second methods
def shoot_free_scalar(membrane: ClampedMembrane, pole_stretch: float, *, rtol: float = 1e-10):
    """Free inflation by adaptive shooting (``solve_ivp`` DOP853 + ``brentq``), one state.

    An independent implementation of the same equations used to check the batch RK4 solver.

    Returns
    -------
    (pressure_pa, apex_height_m, volume_m3)
    """
    from scipy import optimize

    lam0 = float(pole_stretch)

    def rhs(x, y, pbar):
        l1, l2, psi, z, v = y
        d = membrane._free_rhs(x, np.array(l1), np.array(l2), np.array(psi), pbar)
        return [float(t) for t in d]

    def run(pbar):
        m1, m2, _, _, _ = membrane._derivs(np.array(lam0), np.array(lam0), np.array(_EPS))
        psi0 = pbar * lam0 ** 2 * _EPS / float(m1 + m2)

        def curl(x, y, pbar):
            return min(y[0] - 0.05, y[1] - 0.05, 3.0 - abs(y[2]))

        curl.terminal = True
        sol = integrate.solve_ivp(rhs, (_EPS, 1.0), [lam0, lam0, psi0, 0.0, 0.0], method="DOP853",
                                  rtol=rtol, atol=rtol * 1e-2, args=(pbar,), events=curl)
        if sol.status == 1:
            return -1.0, sol
        return sol.y[1, -1] - 1.0, sol

    hi = 1.0
    while run(hi)[0] > 0.0:
        hi *= 2.0
    pbar = optimize.brentq(lambda p: run(p)[0], 0.0, hi, xtol=1e-14, rtol=1e-13)
    _, sol = run(pbar)
    a = membrane.radius_m
    return pbar * membrane.pressure_scale_pa, sol.y[3, -1] * a, sol.y[4, -1] * a ** 3


def solve_free_bvp(membrane: ClampedMembrane, pressure_pa: float, guess_pole_stretch: float,
                   *, tol: float = 1e-8):
    """Free inflation at a given pressure by collocation (``scipy.integrate.solve_bvp``).

    A global method (no shooting to the rim), independent of the integrators above. Unknowns:
    the profile ``(l1, l2, psi, z)`` on ``[x0, 1]`` with ``x0 = 1e-3``; boundary conditions:
    ``l1 = l2`` and the pole series ``psi = p l1 l2 x0 / (Wm_1 + Wm_2)`` at ``x0``; ``l2 = 1`` and
    ``z = 0`` at the rim. The initial guess is an *unclamped* trial shot at the guessed pole
    stretch (it misses the rim condition); collocation then enforces the clamp.

    Returns
    -------
    (pole_stretch, apex_height_m)
    """
    pbar = pressure_pa / membrane.pressure_scale_pa
    x0 = 1e-3
    lam0 = float(guess_pole_stretch)
    trial = membrane._shoot(np.array([lam0]), np.array([pbar]), np.array([0.0]), np.array([0.0]),
                            profile=True)
    rows = trial["profile"]
    xs = np.array([r[0][0] for r in rows])
    ys = np.array([[r[1][0], r[2][0], r[3][0], r[4][0]] for r in rows]).T
    if not trial["alive"][0]:
        raise ValueError("the guessed pole stretch gives a curled trial shot; guess higher")
    x = np.concatenate([np.geomspace(x0, 0.05, 15, endpoint=False), np.linspace(0.05, 1.0, 60)])
    y = np.vstack([np.interp(x, xs, row) for row in ys])
    y[3] = y[3, -1] - y[3]  # height above the rim plane

    def fun(xx, yy):
        l1, l2, psi, _ = yy
        d = membrane._free_rhs(xx, l1, l2, psi, pbar)
        return np.vstack([d[0], d[1], d[2], -d[3]])

    def bc(ya, yb):
        m1, m2, _, _, _ = membrane._derivs(np.array(ya[0]), np.array(ya[1]), np.array(x0))
        return np.array([ya[0] - ya[1], ya[2] - pbar * ya[0] * ya[1] * x0 / float(m1 + m2),
                         yb[1] - 1.0, yb[3]])

    sol = integrate.solve_bvp(fun, bc, x, y, tol=tol, max_nodes=50000)
    if not sol.success:
        raise RuntimeError(f"solve_bvp failed: {sol.message}")
    return float(sol.y[0, 0]), float(sol.y[3, 0] * membrane.radius_m)


def foppl_hencky_apex(pressure_pa: float, radius_m: float, thickness_m: float,
                      youngs_modulus_pa: float, poisson: float = 0.5) -> float:
    """Small-deflection (Föppl–Hencky) apex deflection of a clamped circular membrane (m).

    Solves the Föppl membrane equations for the radial stress resultant ``N`` by shooting::

        (1/r) d/dr(r^2 N)' ... :  r d/dr[ (1/r) d(r^2 N)/dr ] = -E h w'^2 / 2,   N w' = -P r / 2

    regular at the centre, with zero hoop strain at the rim, ``(r N)' - nu N = 0``; then
    integrates ``w`` from the rim. Independent of the finite-strain model; its limit as
    ``P -> 0`` (Hencky 1915: ``w0 = A(nu) a (P a / E h)^(1/3)``, ``A(0.3) = 0.662``).
    """
    from scipy import optimize

    q = 1.0  # dimensionless: r in units of a, N in units of (E h q^2 a^2 / 4 ...)
    # Non-dimensionalise: r = a x, N = E h (P a/(E h))^(2/3) n(x), w = a (P a/(E h))^(1/3) omega
    # -> x d/dx[(1/x) d(x^2 n)/dx] = -(1/2) (x/(2 n))^2 ,  omega' = -x/(2 n)
    def rhs(x, y):
        n, m = y  # m = (1/x) d(x^2 n)/dx = 2 n + x n'
        dn = (m - 2.0 * n) / x
        dm = -0.5 * (x / (2.0 * n)) ** 2 / x
        return [dn, dm]

    def run(n0):
        x0 = 1e-6
        sol = integrate.solve_ivp(rhs, (x0, 1.0), [n0, 2.0 * n0], rtol=1e-12, atol=1e-14,
                                  dense_output=True)
        n1, m1 = sol.y[:, -1]
        # hoop strain at rim: N_theta - nu N_r = 0 with N_theta = d(x n)/dx = m - n
        return (m1 - n1) - poisson * n1, sol

    lo, hi = 0.05, 5.0
    n0 = optimize.brentq(lambda v: run(v)[0], lo, hi, xtol=1e-14)
    _, sol = run(n0)
    xs = np.linspace(1e-6, 1.0, 4001)
    n = sol.sol(xs)[0]
    omega0 = integrate.trapezoid(xs / (2.0 * n), xs)
    del q
    return float(omega0 * radius_m * (pressure_pa * radius_m / (youngs_modulus_pa * thickness_m))
                 ** (1.0 / 3.0))
