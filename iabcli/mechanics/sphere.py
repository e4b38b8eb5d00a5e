"""Thick spherical shell inflation: the paper's SOFT IK (eqs 10, 26, 30, 31), done right.

A (hemi)spherical shell ``A <= R <= B`` of incompressible material is inflated by a gauge pressure
``P`` on its inner wall. Incompressibility gives ``r^3 - R^3 = a^3 - A^3`` (eqs 10/31, correct as
printed); the principal stretches are ``l_theta = l_phi = lam = r/R`` and ``l_r = lam^-2`` (eq 14 is
wrong). With ``Ws(lam) = W(lam, lam, lam^-2)`` radial equilibrium integrates to

    P = int_{lam_b}^{lam_a} Ws'(lam) / (lam^3 - 1) d lam,    lam_b^3 = 1 + (lam_a^3 - 1) A^3 / B^3,

(eq 30 without its ``sigma_thth = 0``, which does not hold). A hemisphere clamped at its equator
on a frictionless base has the same solution. See docs/model.md, "Sphere model".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import integrate, optimize

from .energies import ArrayIn, FloatArray, StrainEnergy
from .errors import InflationDomainError

__all__ = [
    "InflationDomainError",
    "LimitPoint",
    "SphereShell",
    "SphereState",
    "sphere_pressure_quad",
    "thin_sphere_pressure_pa",
]

_GL_RULES = {n: np.polynomial.legendre.leggauss(n) for n in (16, 64)}


def _gauss_rule(half_width: FloatArray | float) -> tuple[FloatArray, FloatArray]:
    # Nearest singularities of the ln-lam integrand sit at Im x = +-2 pi/3 (or further), so a
    # half-width <= 1 gives a Bernstein-ellipse ratio >= 4.4 and 16 nodes reach round-off.
    hmax = float(np.max(np.abs(half_width))) if np.size(half_width) else 0.0
    return _GL_RULES[16] if hmax <= 1.0 else _GL_RULES[64]


#: Largest inner stretch the sphere model considers (beyond it any elastomer has ruptured).
MAX_INNER_STRETCH = 100.0


@dataclass(frozen=True)
class LimitPoint:
    """The first maximum of the pressure–stretch curve (snap-through onset).

    Attributes
    ----------
    pressure_pa
        Limit (maximum) pressure, Pa.
    stretch
        Inner stretch (sphere) or pole stretch (membrane) at the limit point.
    """

    pressure_pa: float
    stretch: float


@dataclass(frozen=True)
class SphereState:
    """One inflated state of a :class:`SphereShell` (arrays broadcast from the request).

    Attributes
    ----------
    pressure_pa, inner_stretch, outer_stretch
        Gauge pressure (Pa) and the stretches ``a/A`` and ``b/B``.
    inner_radius_m, outer_radius_m
        Deformed radii ``a``, ``b`` (m).
    apex_rise_m
        Rise of the outer apex above its rest position, ``b - B`` (m).
    """

    pressure_pa: FloatArray
    inner_stretch: FloatArray
    outer_stretch: FloatArray
    inner_radius_m: FloatArray
    outer_radius_m: FloatArray
    apex_rise_m: FloatArray


@dataclass(frozen=True)
class SphereShell:
    """A thick incompressible spherical shell.

    Parameters
    ----------
    energy
        Strain energy of the wall (fibres, if any, lie in the tangent plane).
    inner_radius_m, outer_radius_m
        Reference radii ``A < B`` (m).
    """

    energy: StrainEnergy
    inner_radius_m: float
    outer_radius_m: float

    def __post_init__(self) -> None:
        a, b = self.inner_radius_m, self.outer_radius_m
        if not (math.isfinite(a) and a > 0.0):
            raise InflationDomainError(f"inner radius must be positive (got {a:g} m)")
        if not (math.isfinite(b) and b > a):
            raise InflationDomainError(
                f"outer radius must exceed the inner radius (got {b:g} m <= {a:g} m)"
            )

    # ----------------------------------------------------------------- forward model
    @property
    def _ratio3(self) -> float:
        return (self.inner_radius_m / self.outer_radius_m) ** 3

    def outer_stretch(self, inner_stretch: ArrayIn) -> FloatArray:
        """``lam_b = b/B`` from ``lam_a = a/A`` by incompressibility (eq 31); shape of input."""
        la = np.asarray(inner_stretch, dtype=float)
        return np.cbrt(1.0 + (la**3 - 1.0) * self._ratio3)

    def pressure_pa(self, inner_stretch: ArrayIn) -> FloatArray:
        """Inflation pressure (Pa) at inner stretch ``lam_a >= 1``; any shape, vectorised.

        Notes
        -----
        Gauss–Legendre quadrature in ``x = ln lam`` (16 nodes when every interval has half-width
        <= 1 in ``x``, else 64): the integrand ``Ws' lam/(lam^3-1)`` is analytic in ``x`` with its
        nearest singularities at ``Im x = +-2 pi/3``, so the rule converges geometrically (to
        round-off for ``lam_a <= 100``).
        """
        la = np.asarray(inner_stretch, dtype=float)
        lb = self.outer_stretch(la)
        xa, xb = np.log(la), np.log(lb)
        half = 0.5 * (xa - xb)
        mid = 0.5 * (xa + xb)
        nodes, weights = _gauss_rule(half)
        x = mid[..., None] + half[..., None] * nodes
        lam = np.exp(x)
        f = self.energy.sphere_integrand(lam) * lam
        out: FloatArray = half * (f @ weights)
        return out

    def dpressure_dstretch(self, inner_stretch: ArrayIn) -> FloatArray:
        """``dP/dlam_a`` (Pa), exact derivative of the integral (Leibniz rule); vectorised."""
        la = np.asarray(inner_stretch, dtype=float)
        lb = self.outer_stretch(la)
        dlb = la**2 * self._ratio3 / lb**2
        g = self.energy.sphere_integrand
        return g(la) - g(lb) * dlb

    def apex_rise_m(self, inner_stretch: ArrayIn) -> FloatArray:
        """Outer apex rise ``b - B`` (m) at the given inner stretch."""
        return self.outer_radius_m * (self.outer_stretch(inner_stretch) - 1.0)

    def wall_stress(
        self, inner_stretch: float, n: int = 51
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Cauchy stresses through the wall (the corrected eq 26), for one inner stretch.

        Parameters
        ----------
        inner_stretch
            ``lam_a`` (scalar, >= 1).
        n
            Number of radii from the inner to the outer wall.

        Returns
        -------
        radius_m : ndarray, shape (n,)
            Deformed radius ``r`` from ``a`` to ``b``.
        sigma_rr_pa, sigma_tt_pa : ndarray, shape (n,)
            Radial and hoop (= meridional) Cauchy stress, gauge: ``sigma_rr(a) = -P``,
            ``sigma_rr(b) = 0``, ``sigma_tt = sigma_rr + lam Ws'(lam)/2``.
        """
        la = float(inner_stretch)
        lb = float(self.outer_stretch(la))
        big_r = np.linspace(self.inner_radius_m, self.outer_radius_m, n)
        a = la * self.inner_radius_m
        r = np.cbrt(big_r**3 + a**3 - self.inner_radius_m**3)
        lam = r / big_r
        # sigma_rr(lam) = -int_{lam_b}^{lam} Ws'/(lam^3-1): same quadrature in ln(lam).
        xa, xb = np.log(lam), math.log(lb)
        half = 0.5 * (xa - xb)
        nodes, weights = _gauss_rule(half)
        x = 0.5 * (xa + xb)[:, None] + half[:, None] * nodes
        lq = np.exp(x)
        srr = -half * ((self.energy.sphere_integrand(lq) * lq) @ weights)
        stt = srr + 0.5 * lam * self.energy.sphere_tension(lam)
        return r, srr, stt

    # ----------------------------------------------------------------- limit point and inverse
    @cached_property
    def _scan(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        x = np.linspace(0.0, math.log(MAX_INNER_STRETCH), 4001)[1:]
        la = np.exp(x)
        return la, self.pressure_pa(la), self.dpressure_dstretch(la)

    @cached_property
    def limit_point(self) -> LimitPoint | None:
        """The first pressure maximum ``(P_lim, lam_a)``, or ``None`` if the curve keeps rising
        up to ``lam_a = MAX_INNER_STRETCH``."""
        la, _, dp = self._scan
        idx = np.nonzero((dp[:-1] > 0.0) & (dp[1:] <= 0.0))[0]
        if not idx.size:
            return None
        i = int(idx[0])
        root = optimize.brentq(
            lambda v: float(self.dpressure_dstretch(v)), la[i], la[i + 1], xtol=1e-14, rtol=1e-14
        )
        return LimitPoint(float(self.pressure_pa(root)), float(root))

    @cached_property
    def _branch(self) -> tuple[FloatArray, FloatArray]:
        la, p, _ = self._scan
        lim = self.limit_point
        if lim is not None:
            keep = la < lim.stretch
            la = np.append(la[keep], lim.stretch)
            p = np.append(p[keep], lim.pressure_pa)
        else:
            # keep the strictly increasing part (guards round-off at tiny stretches)
            keep = np.concatenate([[True], np.diff(p) > 0])
            la, p = la[keep], p[keep]
        return np.concatenate([[1.0], la]), np.concatenate([[0.0], p])

    def inner_stretch(self, pressure_pa: ArrayIn) -> FloatArray:
        """Inner stretch on the stable (first, rising) branch for each pressure; vectorised.

        Parameters
        ----------
        pressure_pa : array_like
            Gauge pressures (Pa), any shape, ``0 <= P < P_lim``.

        Returns
        -------
        ndarray
            ``lam_a``, same shape, to ~1e-13 relative.

        Raises
        ------
        InflationDomainError
            A pressure is negative, non-finite, or at/above the limit pressure (no stable state).
        """
        p = np.asarray(pressure_pa, dtype=float)
        la_tab, p_tab = self._branch
        if not np.all(np.isfinite(p)) or np.any(p < 0.0):
            raise InflationDomainError("pressure must be finite and >= 0 (gauge)")
        pmax = p_tab[-1]
        if np.any(p >= pmax):
            lim = self.limit_point
            worst = float(np.max(p))
            if lim is not None:
                raise InflationDomainError(
                    f"pressure {worst:.6g} Pa is at or above the limit point {lim.pressure_pa:.6g} "
                    f"Pa (inner stretch {lim.stretch:.4g}): the shell snaps through, no stable "
                    f"state"
                )
            raise InflationDomainError(
                f"pressure {worst:.6g} Pa is beyond the model's range "
                f"({pmax:.6g} Pa at inner stretch {MAX_INNER_STRETCH:g})"
            )
        k = np.clip(np.searchsorted(p_tab, p, side="right"), 1, p_tab.size - 1)
        lo, hi = la_tab[k - 1], la_tab[k]
        plo, phi = p_tab[k - 1], p_tab[k]
        lam = lo + (hi - lo) * (p - plo) / np.where(phi > plo, phi - plo, 1.0)
        flat_lam, flat_lo, flat_hi, flat_p = (
            v.reshape(-1).copy() for v in np.broadcast_arrays(lam, lo, hi, p)
        )
        active = np.nonzero(flat_p > 0.0)[0]
        for _ in range(60):
            if not active.size:
                break
            lm, pa = flat_lam[active], flat_p[active]
            f = self.pressure_pa(lm) - pa
            lo_a = np.where(f < 0.0, lm, flat_lo[active])
            hi_a = np.where(f > 0.0, lm, flat_hi[active])
            d = self.dpressure_dstretch(lm)
            with np.errstate(divide="ignore", invalid="ignore"):
                nxt = lm - f / d
            bad = ~((nxt > lo_a) & (nxt < hi_a)) | ~np.isfinite(nxt)
            nxt = np.where(bad, 0.5 * (lo_a + hi_a), nxt)
            hit = np.abs(f) <= 1e-14 * pa
            nxt = np.where(hit, lm, nxt)
            done = hit | (np.abs(nxt - lm) <= 1e-13 * (lm - 1.0))
            flat_lam[active], flat_lo[active], flat_hi[active] = nxt, lo_a, hi_a
            active = active[~done]
        lam = flat_lam.reshape(np.shape(lam))
        return np.where(p == 0.0, 1.0, lam)

    def state(
        self, *, pressure_pa: ArrayIn | None = None, inner_stretch: ArrayIn | None = None
    ) -> SphereState:
        """The inflated state for a pressure or an inner stretch (exactly one; arrays ok)."""
        if (pressure_pa is None) == (inner_stretch is None):
            raise InflationDomainError("give exactly one of pressure_pa, inner_stretch")
        if inner_stretch is not None:
            la = np.asarray(inner_stretch, dtype=float)
            if not np.all(np.isfinite(la)) or np.any(la < 1.0):
                raise InflationDomainError("inner stretch must be >= 1 (inflation only)")
            p = self.pressure_pa(la)
        else:
            p = np.asarray(pressure_pa, dtype=float)
            la = self.inner_stretch(p)
        lb = self.outer_stretch(la)
        return SphereState(
            p,
            la,
            lb,
            la * self.inner_radius_m,
            lb * self.outer_radius_m,
            self.outer_radius_m * (lb - 1.0),
        )


def sphere_pressure_quad(
    energy: StrainEnergy, inner_radius_m: float, outer_radius_m: float, inner_stretch: float
) -> float:
    """Scalar reference: the same integral by adaptive ``scipy.integrate.quad`` in ``lam``.

    A second, independent quadrature used by tests and as the benchmark's baseline.
    """
    la = float(inner_stretch)
    lb = float(np.cbrt(1.0 + (la**3 - 1.0) * (inner_radius_m / outer_radius_m) ** 3))
    val, _ = integrate.quad(
        lambda v: float(energy.sphere_integrand(v)), lb, la, epsabs=0.0, epsrel=1e-12, limit=200
    )
    return float(val)


def thin_sphere_pressure_pa(
    energy: StrainEnergy, thickness_over_radius: float, stretch: ArrayIn
) -> FloatArray:
    """Thin-shell limit ``P = (H/R) lam^-2 Ws'(lam)`` (Pa); vectorised over ``stretch``."""
    lam = np.asarray(stretch, dtype=float)
    out: FloatArray = thickness_over_radius * energy.sphere_tension(lam) / lam**2
    return out
