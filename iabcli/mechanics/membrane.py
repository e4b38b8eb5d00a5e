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
from scipy import integrate

from .energies import StrainEnergy
from .sphere import InflationDomainError, LimitPoint

__all__ = [
    "DEFAULT_RING_CORE_FRACTION",
    "ClampedMembrane",
    "MembraneProfile",
    "MembraneState",
    "foppl_hencky_apex",
    "shoot_free_scalar",
    "solve_free_bvp",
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
                raise InflationDomainError(
                    f"{name.replace('_m', '')} must be positive (got {v:g} m)"
                )
        if self.thickness_m >= self.radius_m:
            raise InflationDomainError(
                f"thickness {self.thickness_m:g} m must be much smaller than "
                f"the radius {self.radius_m:g} m (membrane model)"
            )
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
        return -np.expm1(-((np.asarray(x, dtype=float) / self.ring_core_fraction) ** 2))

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
        lam0, pbar, xc, khead = (
            np.asarray(v, dtype=float) for v in np.broadcast_arrays(lam0, pbar, xc, khead)
        )
        n = lam0.shape[0]
        alive = np.ones(n, dtype=bool)
        # a failed (curled, compressed or blown-up) shot counts as "rim not reached": -1
        dead_sign = np.full(n, -1.0)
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
                upd = [
                    yy + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
                    for yy, a1, a2, a3, a4 in zip(y, k1, k2, k3, k4, strict=False)
                ]
                ok = has_contact & alive
                l1, l2, zeta, vol = (np.where(ok, u, yy) for u, yy in zip(upd, y, strict=False))
                bad = ok & ~((l1 > 0.05) & (l2 > 0.05) & (l1 < 50.0) & (l2 < 50.0))
                alive &= ~bad
                l1 = np.where(alive, l1, 1.0)
                l2 = np.where(alive, l2, 1.0)
                if profile:
                    prof.append(
                        (
                            xa + h,
                            l1.copy(),
                            l2.copy(),
                            np.arcsin(np.clip(-khead * (xa + h) * l2, -1, 1)),
                            zeta.copy(),
                        )
                    )
        # contact edge quantities
        x_edge = np.where(has_contact, xc, _EPS)
        m1e, m2e, _, _, _ = self._derivs(l1, l2, x_edge)
        r_edge = np.where(has_contact, xc * l2, 0.0)
        psi = np.where(
            has_contact,
            np.arcsin(np.clip(-khead * r_edge, -1.0, 1.0)),
            pbar * lam0**2 * _EPS / (m1e + m2e),
        )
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
            y2 = [yy + 0.5 * h * kk for yy, kk in zip(y, k1, strict=False)]
            k2 = self._free_rhs(xa + 0.5 * h, y2[0], y2[1], y2[2], pbar)
            y3 = [yy + 0.5 * h * kk for yy, kk in zip(y, k2, strict=False)]
            k3 = self._free_rhs(xa + 0.5 * h, y3[0], y3[1], y3[2], pbar)
            y4 = [yy + h * kk for yy, kk in zip(y, k3, strict=False)]
            k4 = self._free_rhs(xa + h, y4[0], y4[1], y4[2], pbar)
            upd = [
                yy + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
                for yy, a1, a2, a3, a4 in zip(y, k1, k2, k3, k4, strict=False)
            ]
            l1, l2, psi, zeta, vol = (np.where(alive, u, yy) for u, yy in zip(upd, y, strict=False))
            bad = alive & ~(
                (l1 > 0.05)
                & (l2 > 0.05)
                & (l1 < 50.0)
                & (l2 < 50.0)
                & (np.abs(psi) < _PSI_DEAD)
                & np.isfinite(l1)
                & np.isfinite(l2)
                & np.isfinite(psi)
            )
            alive &= ~bad
            l1 = np.where(alive, l1, 1.0)
            l2 = np.where(alive, l2, 1.0)
            psi = np.where(alive, psi, 0.0)
            if profile:
                prof.append((xa + h, l1.copy(), l2.copy(), psi.copy(), zeta.copy()))
        m1r, _m2r, _, _, _ = self._derivs(l1, l2, np.ones(n))
        t1_rim = m1r / l2
        residual = np.where(alive, l2 - 1.0, dead_sign)
        force = pbar * np.pi * r_edge**2 - 2.0 * np.pi * r_edge * t1_edge * np.sin(
            np.where(has_contact, psi_edge_from(khead, r_edge), 0.0)
        )
        rim_force = pbar * np.pi - 2.0 * np.pi * t1_rim * np.sin(psi)
        out = {
            "residual": residual,
            "alive": alive,
            "height": zeta,
            "volume": vol + np.pi * 0.0,
            "force": np.where(has_contact, force, 0.0),
            "rim_force": np.where(alive, rim_force, np.nan),
            "contact_radius": r_edge,
            "psi_rim": psi,
        }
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
            cand = np.where(
                np.isfinite(cand) & (cand > np.minimum(a, b)) & (cand < np.maximum(a, b)),
                cand,
                0.5 * (a + b),
            )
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
        lam0, xc, khead = (
            np.asarray(v, dtype=float).ravel() for v in np.broadcast_arrays(lam0, xc, khead)
        )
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
        pbar, xc, khead, lo, hi = (
            np.asarray(v, dtype=float).ravel() for v in np.broadcast_arrays(pbar, xc, khead, lo, hi)
        )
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

    # ---------------------------------------------------------------- batch collocation (global)
    def _jac3(self, x, l1, l2, psi, pbar):
        f0 = self._free_rhs(x, l1, l2, psi, pbar)
        jac = np.empty((*l1.shape, 3, 3))
        for k in range(3):
            d = 1e-7 * (1.0 if k == 2 else np.maximum(np.abs((l1, l2)[k]), 1.0))
            args = [l1, l2, psi]
            args[k] = args[k] + d
            fk = self._free_rhs(x, *args, pbar)
            for i in range(3):
                jac[..., i, k] = (fk[i] - f0[i]) / d
        return f0, jac

    def _jac2(self, x, l1, l2, khead):
        f0 = self._contact_rhs(x, l1, l2, khead)
        jac = np.empty((*l1.shape, 2, 2))
        for k in range(2):
            d = 1e-7 * np.maximum(np.abs((l1, l2)[k]), 1.0)
            args = [l1, l2]
            args[k] = args[k] + d
            fk = self._contact_rhs(x, *args, khead)
            for i in range(2):
                jac[..., i, k] = (fk[i] - f0[i]) / d
        return f0, jac

    @cached_property
    def _tc(self):
        return _graded_nodes(max(self.n_log // 3, 8), max(self.n_lin // 5, 16))

    @cached_property
    def _tf(self):
        return _graded_nodes(max(self.n_log // 2, 12), max(self.n_lin // 2, 40))

    def _meshes(self, xc):
        contact = xc > _EPS
        x0 = np.where(contact, xc, _EPS)
        xf = x0[:, None] + (1.0 - x0)[:, None] * self._tf
        xk = _EPS + (np.maximum(xc, _EPS) - _EPS)[:, None] * self._tc
        return contact, xk, xf

    def _residual(self, pbar, xc, khead, C, F, with_jac):
        """Trapezoidal collocation residuals (and banded Jacobian blocks) for a batch."""
        contact, xk, xf = self._meshes(xc)
        b = pbar.size
        fF = (
            self._jac3(xf, F[..., 0], F[..., 1], F[..., 2], pbar[:, None])
            if with_jac
            else (self._free_rhs(xf, F[..., 0], F[..., 1], F[..., 2], pbar[:, None]), None)
        )
        fK = (
            self._jac2(xk, C[..., 0], C[..., 1], khead[:, None])
            if with_jac
            else (self._contact_rhs(xk, C[..., 0], C[..., 1], khead[:, None]), None)
        )
        hf = np.diff(xf, axis=1)
        hk = np.diff(xk, axis=1)
        fvF = np.stack(fF[0][:3], axis=-1)
        fvK = np.stack(fK[0][:2], axis=-1)
        rF = F[:, 1:] - F[:, :-1] - 0.5 * hf[..., None] * (fvF[:, 1:] + fvF[:, :-1])
        rK = C[:, 1:] - C[:, :-1] - 0.5 * hk[..., None] * (fvK[:, 1:] + fvK[:, :-1])
        m1, m2, _, _, _ = self._derivs(F[:, 0, 0], F[:, 0, 1], xf[:, 0])
        psi_series = pbar * F[:, 0, 0] * F[:, 0, 1] * _EPS / (m1 + m2)
        psi_edge = np.arcsin(np.clip(-khead * xc * C[:, -1, 1], -1.0, 1.0))
        # free-only problems keep the contact unknowns as slack copies of the pole state
        bc_pole = C[:, 0, 0] - C[:, 0, 1]
        j1 = np.where(contact, F[:, 0, 0] - C[:, -1, 0], F[:, 0, 0] - F[:, 0, 1])
        j2 = np.where(contact, F[:, 0, 1] - C[:, -1, 1], C[:, -1, 0] - F[:, 0, 0])
        j3 = np.where(contact, F[:, 0, 2] - psi_edge, F[:, 0, 2] - psi_series)
        rim = F[:, -1, 1] - 1.0
        # unknown order: C nodes (l1, l2) ..., F nodes (l1, l2, psi) ...
        # equation order: pole, contact intervals, junction (3), free intervals, rim
        R = np.concatenate(
            [
                bc_pole[:, None],
                rK.reshape(b, -1),
                np.stack([j1, j2, j3], axis=1),
                rF.reshape(b, -1),
                rim[:, None],
            ],
            axis=1,
        )
        if not with_jac:
            return R, (fF[0], fK[0], xf, xk, contact)
        return R, (fF, fK, hf, hk, contact, xc, khead)

    _LOWER, _UPPER = 5, 5

    def _banded(self, parts):
        (_fF, JF), (_fK, JK), hf, hk, contact, _xc, _khead = parts
        b, nc = JK.shape[:2]
        nf = JF.shape[1]
        m = 2 * nc + 3 * nf
        lo, up = self._LOWER, self._UPPER
        ab = np.zeros((b, lo + up + 1, m))
        eye2, eye3 = np.eye(2), np.eye(3)

        def put(rows, cols, vals):
            # rows, cols: int arrays (k,); vals: (b, k)
            ab[:, up + rows - cols, cols] += vals

        # pole row 0
        ones = np.ones(b)
        put(np.array([0, 0]), np.array([0, 1]), np.stack([ones, -ones], axis=1))
        f0 = 2 * nc
        # contact intervals
        for j in range(nc - 1):
            r0 = 1 + 2 * j
            a_left = -eye2 - 0.5 * hk[:, j, None, None] * JK[:, j]
            a_right = eye2 - 0.5 * hk[:, j, None, None] * JK[:, j + 1]
            for i in range(2):
                put(np.full(2, r0 + i), 2 * j + np.arange(2), a_left[:, i, :])
                put(np.full(2, r0 + i), 2 * (j + 1) + np.arange(2), a_right[:, i, :])
        # junction rows
        r = 2 * nc - 1
        cl = 2 * (nc - 1)
        cn = np.where(contact, 1.0, 0.0)
        put(
            np.array([r, r, r]),
            np.array([f0, cl, f0 + 1]),
            np.stack([ones, -cn, -(1 - cn)], axis=1),
        )
        put(
            np.array([r + 1, r + 1, r + 1, r + 1]),
            np.array([f0 + 1, cl + 1, cl, f0]),
            np.stack([cn, -cn, 1 - cn, -(1 - cn)], axis=1),
        )
        put(np.array([r + 2]), np.array([f0 + 2]), np.ones((b, 1)))
        # (the small dependence of the pole series / psi_edge on the stretches is left out of
        #  the Jacobian: Newton then converges linearly there, the residual stays exact)
        # free intervals
        for j in range(nf - 1):
            r0 = 2 * nc + 2 + 3 * j
            a_left = -eye3 - 0.5 * hf[:, j, None, None] * JF[:, j]
            a_right = eye3 - 0.5 * hf[:, j, None, None] * JF[:, j + 1]
            for i in range(3):
                put(np.full(3, r0 + i), f0 + 3 * j + np.arange(3), a_left[:, i, :])
                put(np.full(3, r0 + i), f0 + 3 * (j + 1) + np.arange(3), a_right[:, i, :])
        put(np.array([m - 1]), np.array([m - 2]), np.ones((b, 1)))
        # free-only problems: the contact unknowns are slack; pin them to the pole stretch
        return ab

    def _collocate(self, pbar, xc, khead, C, F, tol=1e-10, maxit=40):
        """Damped Newton on the collocation equations for a batch, from the guess ``(C, F)``."""
        from scipy.linalg import solve_banded

        pbar, xc, khead = (np.asarray(v, dtype=float) for v in (pbar, xc, khead))
        C, F = C.copy(), F.copy()
        b = pbar.size
        nc, nf = C.shape[1], F.shape[1]
        R, parts = self._residual(pbar, xc, khead, C, F, True)
        norm = np.max(np.abs(R), axis=1)
        conv = norm < tol
        for _ in range(maxit):
            if np.all(conv):
                break
            ab = self._banded(parts)
            step = np.zeros_like(R)
            for i in np.nonzero(~conv)[0]:
                try:
                    step[i] = solve_banded(
                        (self._LOWER, self._UPPER), ab[i], R[i], check_finite=False
                    )
                except (np.linalg.LinAlgError, ValueError):
                    step[i] = np.nan
            step = np.where(np.isfinite(step), step, 0.0)
            t = np.where(conv, 0.0, 1.0)
            for _ls in range(12):
                zc = C - t[:, None, None] * step[:, : 2 * nc].reshape(b, nc, 2)
                zf = F - t[:, None, None] * step[:, 2 * nc :].reshape(b, nf, 3)
                with np.errstate(all="ignore"):
                    Rn, _pn = self._residual(pbar, xc, khead, zc, zf, False)
                nn = np.max(np.abs(Rn), axis=1)
                ok = (
                    np.isfinite(nn)
                    & (nn < norm)
                    & (np.min(zf[..., :2], axis=(1, 2)) > 0.05)
                    & (np.min(zc, axis=(1, 2)) > 0.05)
                )
                ok |= conv
                if np.all(ok):
                    break
                t = np.where(ok, t, 0.5 * t)
            accept = ok & ~conv
            C = np.where(accept[:, None, None], zc, C)
            F = np.where(accept[:, None, None], zf, F)
            R, parts = self._residual(pbar, xc, khead, C, F, True)
            norm = np.max(np.abs(R), axis=1)
            conv = norm < tol
            if not np.any(accept & ~conv) and not np.all(conv):
                # nothing improved for the remaining members: stop
                if not np.any(accept):
                    break
        return C, F, norm

    def _collocation_outputs(self, pbar, xc, khead, C, F):
        _, (fF, fK, xf, xk, contact) = self._residual(pbar, xc, khead, C, F, False)
        hf = np.diff(xf, axis=1)
        hk = np.diff(xk, axis=1)
        trap = lambda f, h: np.sum(0.5 * h * (f[:, 1:] + f[:, :-1]), axis=1)  # noqa: E731
        height = trap(fF[3], hf) + np.where(contact, trap(fK[2], hk), 0.0)
        volume = trap(fF[4], hf) + np.where(contact, trap(fK[3], hk), 0.0)
        l2e = np.where(contact, C[:, -1, 1], 1.0)
        r_edge = np.where(contact, xc * l2e, 0.0)
        m1e, _, _, _, _ = self._derivs(
            np.where(contact, C[:, -1, 0], 1.0), l2e, np.maximum(xc, _EPS)
        )
        psi_e = np.arcsin(np.clip(-khead * r_edge, -1.0, 1.0))
        force = pbar * np.pi * r_edge**2 - 2.0 * np.pi * r_edge * (m1e / l2e) * np.sin(psi_e)
        m1r, _, _, _, _ = self._derivs(F[:, -1, 0], F[:, -1, 1], np.ones_like(pbar))
        rim_force = pbar * np.pi - 2.0 * np.pi * (m1r / F[:, -1, 1]) * np.sin(F[:, -1, 2])
        lam0 = np.where(contact, C[:, 0, 0], F[:, 0, 0])
        return {
            "height": height,
            "volume": volume,
            "force": np.where(contact, force, 0.0),
            "rim_force": rim_force,
            "contact_radius": r_edge,
            "lam0": lam0,
            "residual": F[:, -1, 1] - 1.0,
        }

    def _guess_free(self, pbar):
        """A rough free-inflation profile (Foppl-like cap) to start Newton from at low pressure."""
        b = pbar.size
        e = self.mu_pa
        del e
        h = 0.6 * np.cbrt(pbar / 3.0)  # Hencky-like apex height over a
        xf = _EPS + (1.0 - _EPS) * self._tf
        slope = 2.0 * h[:, None] * xf  # |dz/dx| of h (1 - x^2)
        F = np.empty((b, xf.size, 3))
        F[..., 0] = np.sqrt(1.0 + slope**2) * (1.0 + 0.3 * h[:, None] ** 2 * (1 - xf**2))
        F[..., 1] = 1.0 + 0.3 * h[:, None] ** 2 * (1.0 - xf**2)
        F[..., 2] = np.arctan(slope)
        C = np.repeat(F[:, :1, :2], self._tc.size, axis=1)
        return C, F

    @staticmethod
    def _profile_of(xk, xf, C, F, contact):
        """(x, l1, l2, psi) of solved profiles on one merged abscissa, for guess transfer."""
        xs = np.where(
            contact[:, None],
            np.concatenate([xk, xf[:, 1:]], axis=1),
            np.concatenate([np.repeat(xf[:, :1], xk.shape[1], axis=1), xf[:, 1:]], axis=1),
        )
        l1 = np.concatenate([C[..., 0], F[:, 1:, 0]], axis=1)
        l2 = np.concatenate([C[..., 1], F[:, 1:, 1]], axis=1)
        ps = np.concatenate([np.zeros_like(C[..., 0]), F[:, 1:, 2]], axis=1)
        l1 = np.where(
            contact[:, None],
            l1,
            np.concatenate([np.repeat(F[:, :1, 0], xk.shape[1], axis=1), F[:, 1:, 0]], axis=1),
        )
        l2 = np.where(
            contact[:, None],
            l2,
            np.concatenate([np.repeat(F[:, :1, 1], xk.shape[1], axis=1), F[:, 1:, 1]], axis=1),
        )
        return xs, l1, l2, ps

    def _transfer(self, prof, xc_new, khead):
        xs, l1, l2, ps = prof
        contact, xk, xf = self._meshes(xc_new)
        b = xc_new.size
        C = np.empty((b, xk.shape[1], 2))
        F = np.empty((b, xf.shape[1], 3))
        for i in range(b):
            C[i, :, 0] = np.interp(xk[i], xs[i], l1[i])
            C[i, :, 1] = np.interp(xk[i], xs[i], l2[i])
            F[i, :, 0] = np.interp(xf[i], xs[i], l1[i])
            F[i, :, 1] = np.interp(xf[i], xs[i], l2[i])
            F[i, :, 2] = np.interp(xf[i], xs[i], ps[i])
        if np.any(contact):
            F[:, 0, 2] = np.where(
                contact, np.arcsin(np.clip(-khead * xc_new * C[:, -1, 1], -1, 1)), F[:, 0, 2]
            )
        return C, F

    # ---------------------------------------------------------------- public API
    def state_from_pole_stretch(
        self, pole_stretch, contact_fraction=0.0, head_radius_m: float = math.inf
    ) -> MembraneState:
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
        return self._state(
            p,
            np.broadcast_to(lam0, shape).ravel(),
            np.broadcast_to(contact_fraction, shape).ravel(),
            res,
            shape,
        )

    def _state(self, pbar, lam0, xc, res, shape) -> MembraneState:
        ps, fs, a = self.pressure_scale_pa, self.force_scale_n, self.radius_m
        r = lambda v: np.asarray(v, dtype=float).reshape(shape)  # noqa: E731
        return MembraneState(
            r(pbar * ps),
            r(lam0),
            r(res["height"] * a),
            r(res["volume"] * a**3),
            r(res["contact_radius"] * a),
            r(xc),
            r(res["force"] * fs),
            r(res["rim_force"] * fs),
            r(res["residual"]),
        )

    #: Pressure scan limit of the free branch (Pa) and stop criteria (apex height / a, lam0).
    max_scan_pressure_pa: float = 40.0 * 6894.757293168361
    max_scan_height: float = 12.0
    max_scan_stretch: float = 8.0

    @cached_property
    def free_branch(self):
        """Free inflation on the stable branch, by pressure continuation of the collocation solver.

        Pressures grow geometrically from ``1e-4 mu H / a`` (steps halved where Newton fails)
        up to :attr:`max_scan_pressure_pa`, an apex height of ``max_scan_height * a`` or a pole
        stretch of ``max_scan_stretch``, or until the steps shrink below ``1e-5`` relative: there
        the branch has reached its limit point (no equilibrium at a higher pressure).

        Returns
        -------
        dict
            ``pressure_pa, pole_stretch, apex_height_m, volume_m3`` (arrays, rising pressure),
            ``limited`` (True when the scan ended at a limit point) and the solved profiles
            ``C, F`` (for starting guesses).
        """
        ps = self.pressure_scale_pa
        p_end = self.max_scan_pressure_pa / ps
        pbar = 1e-4
        zero = np.zeros(1)
        C, F = self._guess_free(np.array([pbar]))
        C2, F2, nrm = self._collocate(np.array([pbar]), zero, zero, C, F)
        if nrm[0] > 1e-9 and self.energy.c4_pa:
            # stiff rings: start from the bare disc and raise the ring stiffness step by step
            for frac in (0.0, 0.03, 0.1, 0.3, 1.0):
                helper = ClampedMembrane(
                    self.energy.with_fibre(frac * self.energy.c4_pa, self.energy.fibre_angle_rad),
                    self.radius_m,
                    self.thickness_m,
                    self.ring_core_fraction,
                    self.n_log,
                    self.n_lin,
                )
                # same dimensionless pressure scale: mu does not depend on the rings
                C2, F2, nrm = helper._collocate(np.array([pbar]), zero, zero, C, F)
                if nrm[0] > 1e-9:
                    break
                C, F = C2, F2
        if nrm[0] > 1e-9:
            raise RuntimeError("free inflation: the collocation solver did not start")
        C, F = C2, F2
        rows = []
        ratio = 1.25
        limited = False
        while True:
            out = self._collocation_outputs(np.array([pbar]), zero, zero, C, F)
            rows.append((pbar, out["lam0"][0], out["height"][0], out["volume"][0], C[0], F[0]))
            if (
                pbar >= p_end
                or out["height"][0] > self.max_scan_height
                or out["lam0"][0] > self.max_scan_stretch
            ):
                break
            step = ratio
            while True:
                nxt = min(pbar * step, p_end)
                C2, F2, nrm = self._collocate(np.array([nxt]), zero, zero, C, F, maxit=25)
                lam_prev = rows[-1][1]
                ok = (
                    nrm[0] <= 1e-9
                    and C2 is not None
                    and (len(rows) < 2 or F2[0, 0, 0] >= lam_prev - 1e-12)
                )
                if ok:
                    break
                step = 1.0 + 0.5 * (step - 1.0)
                if step - 1.0 < 1e-5:
                    limited = True
                    break
            if limited:
                break
            pbar, C, F = nxt, C2, F2
            ratio = min(1.25, 1.0 + 2.0 * (step - 1.0))
        arr = lambda k: np.array([r[k] for r in rows])  # noqa: E731
        return {
            "pressure_pa": arr(0) * ps,
            "pole_stretch": arr(1),
            "apex_height_m": arr(2) * self.radius_m,
            "volume_m3": arr(3) * self.radius_m**3,
            "limited": limited,
            "C": np.array([r[4] for r in rows]),
            "F": np.array([r[5] for r in rows]),
        }

    @cached_property
    def limit_point(self) -> LimitPoint | None:
        """The limit point (pressure maximum) of free inflation, or ``None`` within the scan.

        Located as the pressure where continuation stops (to ~1e-5 relative); see
        :attr:`free_branch`.
        """
        br = self.free_branch
        if not br["limited"]:
            return None
        return LimitPoint(float(br["pressure_pa"][-1]), float(br["pole_stretch"][-1]))

    def _branch_guess(self, pbar):
        br = self.free_branch
        pb = br["pressure_pa"] / self.pressure_scale_pa
        k = np.clip(np.searchsorted(pb, pbar, side="right") - 1, 0, pb.size - 1)
        return br["C"][k], br["F"][k]

    def _check_free_pressure(self, q):
        br = self.free_branch
        if not np.all(np.isfinite(q)) or np.any(q < 0.0):
            raise InflationDomainError("pressure must be finite and >= 0 (gauge)")
        top = br["pressure_pa"][-1]
        if np.any(q > top):
            worst = float(np.max(q))
            lim = self.limit_point
            if lim is not None:
                raise InflationDomainError(
                    f"pressure {worst:.6g} Pa is above the membrane's limit point "
                    f"{lim.pressure_pa:.6g} Pa (pole stretch {lim.stretch:.4g}): it snaps "
                    f"through, no stable state"
                )
            raise InflationDomainError(
                f"pressure {worst:.6g} Pa is beyond the solved range (up to {top:.6g} Pa)"
            )

    def _solve_free_at(self, pbar):
        """Collocation solutions of free inflation for an array of pressures (on the branch)."""
        pbar = np.asarray(pbar, dtype=float).ravel()
        C, F = self._branch_guess(pbar)
        z = np.zeros(pbar.size)
        C, F, nrm = self._collocate(pbar, z, z, C, F)
        bad = nrm > 1e-9
        if np.any(bad):
            raise RuntimeError(
                f"free inflation did not converge at {pbar[bad][0] * self.pressure_scale_pa:.6g} Pa"
            )
        return C, F, self._collocation_outputs(pbar, z, z, C, F)

    def free_state(
        self, *, pressure_pa=None, apex_height_m=None, pole_stretch=None
    ) -> MembraneState:
        """Free inflation on the stable branch at given pressures, apex heights or pole stretches.

        Exactly one of the three (arrays allowed). Solved by collocation started from the
        tabulated branch (heights and stretches are first inverted on the branch, then polished
        by a secant iteration in pressure).

        Raises
        ------
        InflationDomainError
            Negative/non-finite input, a pressure above the limit point (or the scanned range),
            a height or stretch beyond the stable branch, a stretch below 1.
        """
        given = [v is not None for v in (pressure_pa, apex_height_m, pole_stretch)]
        if sum(given) != 1:
            raise ValueError("give exactly one of pressure_pa, apex_height_m, pole_stretch")
        br = self.free_branch
        ps = self.pressure_scale_pa
        lim = self.limit_point
        if pressure_pa is not None:
            q = np.asarray(pressure_pa, dtype=float)
            self._check_free_pressure(q)
            target = None
        else:
            q = np.asarray(
                apex_height_m if apex_height_m is not None else pole_stretch, dtype=float
            )
            name, tab, floor, unit = (
                ("apex height", br["apex_height_m"], 0.0, " m")
                if apex_height_m is not None
                else ("pole stretch", br["pole_stretch"], 1.0, "")
            )
            if not np.all(np.isfinite(q)) or np.any(q < floor):
                raise InflationDomainError(f"{name} must be finite and >= {floor:g}{unit}")
            if np.any(q > tab[-1]):
                where = (
                    "the limit point"
                    if lim is not None
                    else f"reached at {br['pressure_pa'][-1]:.6g} Pa, the end of the solved range"
                )
                raise InflationDomainError(
                    f"{name} {float(np.max(q)):.6g}{unit} is beyond the stable branch (at most "
                    f"{tab[-1]:.6g}{unit}, {where})"
                )
            target = tab
        shape = q.shape
        flat = q.ravel()
        n = flat.size
        if target is None:
            pbar = flat / ps
        else:
            pbar = np.interp(flat, target, br["pressure_pa"] / ps)
        zero = (flat == 0.0) if target is None or apex_height_m is not None else (flat == 1.0)
        pbar = np.where(zero, 0.0, pbar)
        out = {
            "height": np.zeros(n),
            "volume": np.zeros(n),
            "force": np.zeros(n),
            "rim_force": np.zeros(n),
            "contact_radius": np.zeros(n),
            "lam0": np.ones(n),
            "residual": np.zeros(n),
        }
        idx = np.nonzero(~zero)[0]
        if idx.size:
            pb = np.maximum(pbar[idx], br["pressure_pa"][0] / ps)
            _C, _F, res = self._solve_free_at(pb)
            if target is not None:
                key = "height" if apex_height_m is not None else "lam0"
                scale = self.radius_m if apex_height_m is not None else 1.0
                want = flat[idx] / scale
                p0, f0 = pb, res[key] - want
                p1 = pb * (1.0 + 1e-3)
                _C1, _F1, r1 = self._solve_free_at(p1)
                f1 = r1[key] - want
                for _ in range(30):
                    with np.errstate(divide="ignore", invalid="ignore"):
                        p2 = np.where(f1 != f0, p1 - f1 * (p1 - p0) / (f1 - f0), p1)
                    p2 = np.clip(
                        p2, 0.5 * p1, min(1.5 * float(np.max(p1)), br["pressure_pa"][-1] / ps)
                    )
                    _C2, _F2, r2 = self._solve_free_at(p2)
                    p0, f0, p1, f1, res = p1, f1, p2, r2[key] - want, r2
                    if np.all(np.abs(f1) <= 1e-11 * np.maximum(np.abs(want), 1.0)):
                        break
                pb = p1
            pbar[idx] = pb
            for k in out:
                out[k][idx] = res[k]
        return self._state(pbar, out["lam0"], np.zeros(n), out, shape)

    # ---------------------------------------------------------------- contact by collocation
    def contact_sweep(self, pressure_pa, contact_fractions, head_radius_m: float = math.inf):
        """Contact states for every pressure and a rising sequence of patch fractions.

        Continuation in the patch fraction: each pressure starts from its free solution, each
        next patch from the previous solution (collocation, vectorised over the pressures).

        Parameters
        ----------
        pressure_pa : array_like, shape (n,)
            Pressures on the stable free branch (Pa).
        contact_fractions : array_like, shape (k,)
            Increasing patch reference radii over ``a``, in (0, 1).
        head_radius_m
            Sphere radius of the head (``inf``: plane).

        Returns
        -------
        dict of ndarray, shape (n, k)
            ``standoff_m, normal_force_n, rim_force_n, contact_radius_m, volume_m3,
            pole_stretch``, and ``profiles`` (the last solutions, for guesses).
        """
        p = np.asarray(pressure_pa, dtype=float).ravel()
        xs = np.asarray(contact_fractions, dtype=float).ravel()
        if np.any(np.diff(xs) <= 0) or xs[0] <= _EPS or xs[-1] >= 1.0:
            raise ValueError("contact fractions must increase within (0, 1)")
        self._check_free_pressure(p)
        pbar = p / self.pressure_scale_pa
        kh = np.full(p.size, self.radius_m / head_radius_m)
        C, F, _ = self._solve_free_at(pbar)
        z = np.zeros(p.size)
        contact, xk, xf = self._meshes(z)
        prof = self._profile_of(xk, xf, C, F, contact)
        keys = ("height", "force", "rim_force", "contact_radius", "volume", "lam0")
        out = {k: np.empty((p.size, xs.size)) for k in keys}
        x_prev = np.zeros(p.size)
        for j, x in enumerate(xs):
            xc = np.full(p.size, x)
            Cg, Fg = self._transfer(prof, xc, kh)
            C, F, nrm = self._collocate(pbar, xc, kh, Cg, Fg)
            bad = nrm > 1e-9
            if np.any(bad):
                # halve the patch step for the members that failed
                xm = np.full(p.size, 0.5 * (x + (xs[j - 1] if j else 0.0)))
                Cg2, Fg2 = self._transfer(prof, xm, kh)
                C2, F2, _n2 = self._collocate(pbar, xm, kh, Cg2, Fg2)
                _, xk2, xf2 = self._meshes(xm)
                prof2 = self._profile_of(xk2, xf2, C2, F2, xm > _EPS)
                Cg, Fg = self._transfer(prof2, xc, kh)
                C3, F3, n3 = self._collocate(pbar, xc, kh, Cg, Fg)
                C = np.where(bad[:, None, None], C3, C)
                F = np.where(bad[:, None, None], F3, F)
                nrm = np.where(bad, n3, nrm)
                if np.any(nrm > 1e-9):
                    i = int(np.argmax(nrm > 1e-9))
                    raise RuntimeError(
                        f"membrane contact did not converge at {p[i]:.6g} Pa, "
                        f"patch fraction {x:.3g}"
                    )
            res = self._collocation_outputs(pbar, xc, kh, C, F)
            for k in keys:
                out[k][:, j] = res[k]
            contact, xk, xf = self._meshes(xc)
            prof = self._profile_of(xk, xf, C, F, contact)
            x_prev = xc
        del x_prev
        a = self.radius_m
        return {
            "standoff_m": out["height"] * a,
            "normal_force_n": out["force"] * self.force_scale_n,
            "rim_force_n": out["rim_force"] * self.force_scale_n,
            "contact_radius_m": out["contact_radius"] * a,
            "volume_m3": out["volume"] * a**3,
            "pole_stretch": out["lam0"],
            "profiles": prof,
        }

    def contact_state(
        self,
        pressure_pa,
        standoff_m,
        head_radius_m: float = math.inf,
        return_solution: bool = False,
    ):
        """Contact states at given pressures and standoffs (vectorised; exact solves).

        Continuation in the patch fraction from the free state until the standoff is passed,
        then a secant iteration on the patch fraction. Out of contact (``s >= h(P)``) the force
        is 0.

        Returns
        -------
        dict of ndarray (request shape): ``normal_force_n, rim_force_n, contact_radius_m,
        contact_fraction, pole_stretch, volume_m3, in_contact``.
        """
        p, s = np.broadcast_arrays(
            np.asarray(pressure_pa, dtype=float), np.asarray(standoff_m, dtype=float)
        )
        shape = p.shape
        p, s = p.ravel().copy(), s.ravel().copy()
        self._check_free_pressure(p)
        if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
            raise InflationDomainError("standoff must be finite and > 0")
        n = p.size
        free = self.free_state(pressure_pa=p)
        inside = s < free.apex_height_m
        res = {
            "normal_force_n": np.zeros(n),
            "rim_force_n": np.zeros(n),
            "contact_radius_m": np.zeros(n),
            "contact_fraction": np.zeros(n),
            "pole_stretch": free.pole_stretch.copy(),
            "volume_m3": free.volume_m3.copy(),
            "in_contact": inside,
        }
        idx = np.nonzero(inside)[0]
        if idx.size:
            pb = p[idx] / self.pressure_scale_pa
            kh = np.full(idx.size, self.radius_m / head_radius_m)
            target = s[idx] / self.radius_m
            C, F, _ = self._solve_free_at(pb)
            z = np.zeros(idx.size)
            contact, xk, xf = self._meshes(z)
            prof = self._profile_of(xk, xf, C, F, contact)
            x_lo, f_lo = np.zeros(idx.size), free.apex_height_m[idx] / self.radius_m - target
            prof_lo = prof
            x_hi = np.full(idx.size, np.nan)
            f_hi = np.full(idx.size, np.nan)
            prof_hi = None
            steps = np.concatenate([np.linspace(0.03, 0.3, 10), np.linspace(0.33, 0.95, 21)])
            state = {}
            for x in steps:
                todo = np.isnan(x_hi)
                if not np.any(todo):
                    break
                xc = np.full(idx.size, x)
                Cg, Fg = self._transfer(prof_lo, xc, kh)
                C, F, nrm = self._collocate(pb, xc, kh, Cg, Fg)
                for _sub in range(4):
                    fail = todo & (nrm > 1e-9)
                    if not np.any(fail):
                        break
                    # a smaller patch step for the failed members, then retry
                    xm = np.where(fail, 0.5 * (x_lo + x), x)
                    Cm, Fm, _nm = self._collocate(pb, xm, kh, *self._transfer(prof_lo, xm, kh))
                    _, xk_m, xf_m = self._meshes(xm)
                    prof_m = self._profile_of(xk_m, xf_m, Cm, Fm, xm > _EPS)
                    Cr, Fr, nr = self._collocate(pb, xc, kh, *self._transfer(prof_m, xc, kh))
                    C = np.where(fail[:, None, None], Cr, C)
                    F = np.where(fail[:, None, None], Fr, F)
                    nrm = np.where(fail, nr, nrm)
                if np.any(todo & (nrm > 1e-9)):
                    raise RuntimeError("membrane contact did not converge while growing the patch")
                out = self._collocation_outputs(pb, xc, kh, C, F)
                f = out["height"] - target
                contact, xk, xf = self._meshes(xc)
                prof_new = self._profile_of(xk, xf, C, F, contact)
                passed = todo & (f <= 0.0)
                keep = todo & ~passed
                x_hi = np.where(passed, x, x_hi)
                f_hi = np.where(passed, f, f_hi)
                if prof_hi is None:
                    prof_hi = tuple(v.copy() for v in prof_new)
                for a_, b_ in zip(prof_hi, prof_new, strict=False):
                    a_[passed] = b_[passed]
                x_lo = np.where(keep, x, x_lo)
                f_lo = np.where(keep, f, f_lo)
                for a_, b_ in zip(prof_lo, prof_new, strict=False):
                    a_[keep] = b_[keep]
            if np.any(np.isnan(x_hi)):
                raise InflationDomainError(
                    "standoff too small: the IAB would be flattened over "
                    "more than 95% of its radius"
                )
            # Illinois on the patch fraction, guesses from the bracketing profile
            side = np.zeros(idx.size)
            for _ in range(60):
                with np.errstate(divide="ignore", invalid="ignore"):
                    xm = (x_lo * f_hi - x_hi * f_lo) / (f_hi - f_lo)
                xm = np.where(np.isfinite(xm) & (xm > x_lo) & (xm < x_hi), xm, 0.5 * (x_lo + x_hi))
                Cg, Fg = self._transfer(prof_lo, xm, kh)
                C, F, nrm = self._collocate(pb, xm, kh, Cg, Fg)
                if np.any(nrm > 1e-9):
                    raise RuntimeError("membrane contact did not converge (patch iteration)")
                out = self._collocation_outputs(pb, xm, kh, C, F)
                f = out["height"] - target
                state = dict(out, xc=xm, C=C, F=F)
                if np.all(np.abs(f) <= 1e-12):
                    break
                lo_side = f > 0.0
                f_hi = np.where(lo_side & (side == 1), 0.5 * f_hi, f_hi)
                f_lo = np.where(~lo_side & (side == -1), 0.5 * f_lo, f_lo)
                x_lo = np.where(lo_side, xm, x_lo)
                f_lo = np.where(lo_side, f, f_lo)
                x_hi = np.where(lo_side, x_hi, xm)
                f_hi = np.where(lo_side, f_hi, f)
                side = np.where(lo_side, 1, -1)
                contact, xk, xf = self._meshes(xm)
                prof_new = self._profile_of(xk, xf, C, F, contact)
                for a_, b_ in zip(prof_lo, prof_new, strict=False):
                    a_[lo_side] = b_[lo_side]
                if np.all(np.abs(x_hi - x_lo) <= 1e-13):
                    break
            a = self.radius_m
            res["normal_force_n"][idx] = state["force"] * self.force_scale_n
            res["rim_force_n"][idx] = state["rim_force"] * self.force_scale_n
            res["contact_radius_m"][idx] = state["contact_radius"] * a
            res["contact_fraction"][idx] = state["xc"]
            res["pole_stretch"][idx] = state["lam0"]
            res["volume_m3"][idx] = state["volume"] * a**3
            if return_solution:
                res["_solution"] = (idx, state["xc"], state["C"], state["F"])
        sol = res.pop("_solution", None)
        out = {k: v.reshape(shape) for k, v in res.items()}
        if return_solution:
            out["_solution"] = sol
        return out

    def free_profile(self, pressure_pa: float) -> MembraneProfile:
        """The deformed meridian of free inflation at one pressure (collocation nodes)."""
        self._check_free_pressure(np.array([pressure_pa]))
        pbar = (
            np.array([max(pressure_pa, self.free_branch["pressure_pa"][0])])
            / self.pressure_scale_pa
        )
        _C, F, _out = self._solve_free_at(pbar)
        z = np.zeros(1)
        _, _xk, xf = self._meshes(z)
        x = xf[0]
        l1, l2, psi = F[0, :, 0], F[0, :, 1], F[0, :, 2]
        fz = self._free_rhs(x, l1, l2, psi, pbar[0])[3]
        drop = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(x) * (fz[1:] + fz[:-1]))])
        m1, m2, _, _, _ = self._derivs(l1, l2, x)
        a, th = self.radius_m, self.mu_pa * self.thickness_m
        x = np.concatenate([[0.0], x])
        l1 = np.concatenate([[l1[0]], l1])
        l2 = np.concatenate([[l2[0]], l2])
        drop = np.concatenate([[0.0], drop])
        m1 = np.concatenate([[m1[0]], m1])
        m2 = np.concatenate([[m2[0]], m2])
        return MembraneProfile(
            x * a, x * l2 * a, (drop[-1] - drop) * a, l1, l2, th * m1 / l2, th * m2 / l1
        )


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
        l1, l2, psi, _z, _v = y
        d = membrane._free_rhs(x, np.array(l1), np.array(l2), np.array(psi), pbar)
        return [float(t) for t in d]

    def run(pbar):
        m1, m2, _, _, _ = membrane._derivs(np.array(lam0), np.array(lam0), np.array(_EPS))
        psi0 = pbar * lam0**2 * _EPS / float(m1 + m2)

        def curl(x, y, pbar):
            return min(y[0] - 0.05, y[1] - 0.05, 3.0 - abs(y[2]))

        curl.terminal = True
        sol = integrate.solve_ivp(
            rhs,
            (_EPS, 1.0),
            [lam0, lam0, psi0, 0.0, 0.0],
            method="DOP853",
            rtol=rtol,
            atol=rtol * 1e-2,
            args=(pbar,),
            events=curl,
        )
        if sol.status == 1:
            return -1.0, sol
        return sol.y[1, -1] - 1.0, sol

    hi = 1.0
    while run(hi)[0] > 0.0:
        hi *= 2.0
    pbar = optimize.brentq(lambda p: run(p)[0], 0.0, hi, xtol=1e-14, rtol=1e-13)
    _, sol = run(pbar)
    a = membrane.radius_m
    return pbar * membrane.pressure_scale_pa, sol.y[3, -1] * a, sol.y[4, -1] * a**3


def solve_free_bvp(
    membrane: ClampedMembrane, pressure_pa: float, *, perturb: float = 0.02, tol: float = 1e-8
):
    """Free inflation at a given pressure by ``scipy.integrate.solve_bvp`` (4th-order collocation
    with its own adaptive mesh), independent of the solvers above.

    Unknowns: ``(l1, l2, psi, z)`` on ``[x0, 1]``, ``x0 = 1e-3``; boundary conditions ``l1 = l2``
    and the pole series ``psi = p l1 l2 x0 / (Wm_1 + Wm_2)`` at ``x0``, ``l2 = 1`` and ``z = 0`` at
    the rim. The initial guess is the trapezoidal-collocation solution distorted by
    ``perturb`` (stretches scaled by ``1 + perturb``, slopes by ``1 - perturb``), so
    ``solve_bvp`` must find the equilibrium itself.

    Returns
    -------
    (pole_stretch, apex_height_m)
    """
    pbar = pressure_pa / membrane.pressure_scale_pa
    x0 = 1e-3
    _C, F, _out = membrane._solve_free_at(np.array([pbar]))
    _, _, xf = membrane._meshes(np.zeros(1))
    xs = xf[0]
    fz = membrane._free_rhs(xs, F[0, :, 0], F[0, :, 1], F[0, :, 2], pbar)[3]
    drop = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(xs) * (fz[1:] + fz[:-1]))])
    x = np.concatenate([np.geomspace(x0, 0.05, 15, endpoint=False), np.linspace(0.05, 1.0, 80)])
    y = np.vstack(
        [
            np.interp(x, xs, F[0, :, 0]) * (1 + perturb),
            1.0 + (np.interp(x, xs, F[0, :, 1]) - 1.0) * (1 + perturb),
            np.interp(x, xs, F[0, :, 2]) * (1 - perturb),
            np.interp(x, xs, drop[-1] - drop) * (1 - perturb),
        ]
    )

    def fun(xx, yy):
        l1, l2, psi, _ = yy
        d = membrane._free_rhs(xx, l1, l2, psi, pbar)
        return np.vstack([d[0], d[1], d[2], -d[3]])

    def bc(ya, yb):
        m1, m2, _, _, _ = membrane._derivs(np.array(ya[0]), np.array(ya[1]), np.array(x0))
        return np.array(
            [ya[0] - ya[1], ya[2] - pbar * ya[0] * ya[1] * x0 / float(m1 + m2), yb[1] - 1.0, yb[3]]
        )

    with np.errstate(all="ignore"):
        sol = integrate.solve_bvp(fun, bc, x, y, tol=tol, max_nodes=50000)
    if not sol.success:
        raise RuntimeError(f"solve_bvp failed: {sol.message}")
    return float(sol.y[0, 0]), float(sol.y[3, 0] * membrane.radius_m)


def foppl_hencky_apex(
    pressure_pa: float,
    radius_m: float,
    thickness_m: float,
    youngs_modulus_pa: float,
    poisson: float = 0.5,
) -> float:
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
        sol = integrate.solve_ivp(
            rhs, (x0, 1.0), [n0, 2.0 * n0], rtol=1e-12, atol=1e-14, dense_output=True
        )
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
    return float(
        omega0
        * radius_m
        * (pressure_pa * radius_m / (youngs_modulus_pa * thickness_m)) ** (1.0 / 3.0)
    )
