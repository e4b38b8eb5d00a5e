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

The generic numerics (batched RK4, Illinois root finding, banded collocation, continuation)
live in :mod:`.numerics`; independent reference solvers used by the tests in :mod:`.reference`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from functools import cached_property, lru_cache
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..units import PSI_PA
from .energies import StrainEnergy, StretchTerms
from .errors import InflationDomainError, SolverError
from .numerics import (
    FloatArray,
    damped_newton_banded,
    geometric_continuation,
    illinois,
    illinois_candidate,
    illinois_update,
    lapack_band_blocks,
    lapack_band_index,
    lapack_band_matrix,
    lapack_band_zeros,
    rk4_march,
    trapezoid_blocks,
)
from .sphere import LimitPoint

__all__ = [
    "DEFAULT_RING_CORE_FRACTION",
    "ClampedMembrane",
    "ContactState",
    "ContactSweep",
    "ContactWarmStart",
    "FreeBranch",
    "GasVolume",
    "MembraneProfile",
    "MembraneState",
]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

#: Radius (fraction of the disc radius) of the unreinforced centre of the ring pattern.
DEFAULT_RING_CORE_FRACTION = 0.1

_EPS = 1e-5  # pole-series start radius (fraction of a)
_PSI_DEAD = 6.0  # a meridian turned by more than this (rad) has curled up: the shot failed
_NEWTON_TOL = 1e-9  # collocation residual accepted as a solution
_BANDS = (5, 5)  # lower/upper bandwidths of the collocation Jacobian


def _graded_nodes(n_log: int, n_lin: int, knee: float = 0.05) -> FloatArray:
    # Geometric near the pole (the system's 1/x terms demand steps ~ x), uniform beyond.
    a = np.geomspace(_EPS, knee, n_log, endpoint=False)
    b = np.linspace(knee, 1.0, n_lin)
    x = np.concatenate([a, b])
    out: FloatArray = (x - _EPS) / (1.0 - _EPS)  # normalised 0..1
    return out


def _f(v: ArrayLike) -> FloatArray:
    return np.asarray(v, dtype=float)


# ---------------------------------------------------------------------------- result objects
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

    pressure_pa: FloatArray
    pole_stretch: FloatArray
    apex_height_m: FloatArray
    volume_m3: FloatArray
    contact_radius_m: FloatArray
    contact_fraction: FloatArray
    normal_force_n: FloatArray
    rim_force_n: FloatArray
    rim_residual: FloatArray


@dataclass(frozen=True)
class ContactWarmStart:
    """Collocation solutions of the in-contact members of a :meth:`ClampedMembrane.contact_state`
    request, to start a nearby solve from (the calibration's parameter sweeps use it).

    Attributes
    ----------
    index : ndarray of int, shape (k,)
        Flat indices (into the request) of the members in contact.
    contact_fraction : ndarray, shape (k,)
        Their patch reference radius over ``a``.
    nodes_contact, nodes_free : ndarray, shapes (k, nc, 2) and (k, nf, 3)
        Nodal unknowns ``(l1, l2)`` on the contact patch and ``(l1, l2, psi)`` beyond it.
    """

    index: IntArray
    contact_fraction: FloatArray
    nodes_contact: FloatArray
    nodes_free: FloatArray


@dataclass(frozen=True)
class ContactState:
    """Solved contact states (arrays of the broadcast request shape).

    Attributes
    ----------
    pressure_pa, standoff_m
        The request.
    normal_force_n
        Force on the head along the IAB axis (N); 0 out of contact.
    contact_radius_m
        Deformed patch radius ``c`` (m); 0 out of contact.
    pole_stretch, contact_fraction
        Solution parameters (stretch at the pole; patch reference radius over ``a``).
    rim_force_n
        The same force from the clamp reaction (equilibrium check).
    volume_m3
        Enclosed volume (m^3).
    in_contact
        Boolean mask.
    warm_start
        The collocation solutions of the members in contact (exact solves only), else ``None``.
    """

    pressure_pa: FloatArray
    standoff_m: FloatArray
    normal_force_n: FloatArray
    contact_radius_m: FloatArray
    pole_stretch: FloatArray
    contact_fraction: FloatArray
    rim_force_n: FloatArray
    volume_m3: FloatArray
    in_contact: BoolArray
    warm_start: ContactWarmStart | None = None


@dataclass(frozen=True)
class GasVolume:
    """Enclosed gas volume of an IAB and its pressure derivative (arrays of the request shape).

    Attributes
    ----------
    pressure_pa, standoff_m
        The request (``standoff_m = inf``: free inflation).
    volume_m3
        Volume between the membrane and the base plane (m^3).
    dvolume_dpressure_m3_per_pa
        ``dV/dP`` at fixed standoff (m^3/Pa): the membrane's pneumatic compliance.
    in_contact
        Whether the head constrains the membrane.
    """

    pressure_pa: FloatArray
    standoff_m: FloatArray
    volume_m3: FloatArray
    dvolume_dpressure_m3_per_pa: FloatArray
    in_contact: BoolArray


@dataclass(frozen=True)
class FreeBranch:
    """Free inflation on the stable branch (rising pressure), from :attr:`ClampedMembrane.free_branch`.

    Attributes
    ----------
    pressure_pa, pole_stretch, apex_height_m, volume_m3 : ndarray, shape (n,)
        The solved path.
    limited
        ``True`` when the path ended at a limit point (no equilibrium at a higher pressure).
    nodes_contact, nodes_free : ndarray, shapes (n, nc, 2) and (n, nf, 3)
        The collocation solutions (starting guesses for nearby solves).
    """

    pressure_pa: FloatArray
    pole_stretch: FloatArray
    apex_height_m: FloatArray
    volume_m3: FloatArray
    limited: bool
    nodes_contact: FloatArray
    nodes_free: FloatArray


@dataclass(frozen=True)
class ContactSweep:
    """Contact states on a (pressure, patch fraction) grid, from :meth:`ClampedMembrane.contact_sweep`.

    Attributes
    ----------
    standoff_m, normal_force_n, rim_force_n, contact_radius_m, volume_m3, pole_stretch
        Arrays of shape ``(n_pressure, n_fraction)``.
    """

    standoff_m: FloatArray
    normal_force_n: FloatArray
    rim_force_n: FloatArray
    contact_radius_m: FloatArray
    volume_m3: FloatArray
    pole_stretch: FloatArray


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

    reference_radius_m: FloatArray
    radius_m: FloatArray
    height_m: FloatArray
    meridional_stretch: FloatArray
    hoop_stretch: FloatArray
    meridional_tension_n_per_m: FloatArray
    hoop_tension_n_per_m: FloatArray


@dataclass(frozen=True)
class _Shot:
    """End values of a batch of RK4 shots (dimensionless: lengths in ``a``, forces in ``mu H a``)."""

    residual: FloatArray
    alive: BoolArray
    height: FloatArray
    volume: FloatArray
    force: FloatArray
    rim_force: FloatArray
    contact_radius: FloatArray
    psi_rim: FloatArray

    def as_tuple(self) -> tuple[NDArray[Any], ...]:
        return tuple(getattr(self, f.name) for f in fields(self))


@dataclass(frozen=True)
class _Solved:
    """Outputs of collocation solutions (dimensionless, as :class:`_Shot`)."""

    height: FloatArray
    volume: FloatArray
    force: FloatArray
    rim_force: FloatArray
    contact_radius: FloatArray
    lam0: FloatArray
    residual: FloatArray


class _CollocMesh(NamedTuple):
    """Per-member constants of a collocation solve (leading axis: the members; ``nc`` contact
    and ``nf`` free nodes)."""

    contact: BoolArray  # (B,) a contact part exists
    xk: FloatArray  # (B, nc) contact nodes
    xf: FloatArray  # (B, nf) free nodes
    w: FloatArray  # (B, nf + nc) fibre multiplier at the free, then the contact nodes
    hk: FloatArray  # (B, nc - 1) contact intervals
    hf: FloatArray  # (B, nf - 1) free intervals
    hhk: FloatArray  # hk / 2
    hhf: FloatArray  # hf / 2
    nkx: FloatArray  # (B, nc) -khead xk

    def rows(self, sel: IntArray) -> _CollocMesh:
        """The members ``sel``."""
        return _CollocMesh._make(v[sel] for v in self)


#: Collocation profile on one merged abscissa: ``(x, l1, l2, psi)``, each shape ``(B, n)``.
_Profile = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


def _psi_edge(khead: FloatArray, r_edge: FloatArray) -> FloatArray:
    """Meridian angle of a sphere (curvature ``khead`` = a/R) at deformed radius ``r_edge`` (in a)."""
    out: FloatArray = np.arcsin(np.clip(-khead * r_edge, -1.0, 1.0))
    return out


def _stretch_rates(
    x: FloatArray,
    l1: FloatArray,
    l2: FloatArray,
    c: FloatArray,
    m1: FloatArray,
    m2: FloatArray,
    m11: FloatArray,
    m12: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """``(dl1/dx, dl2/dx)`` of the membrane equilibrium (module docstring) at nodes ``x`` from the
    meridian angle's cosine ``c`` and the energy derivatives ``Wm_1, Wm_2, Wm_11, Wm_12 / mu``.

    Every right-hand side and finite-difference column of the free and contact parts goes
    through here, so they are formed by the same operations (the same bits)."""
    dl2 = (l1 * c - l2) / x
    dl1 = ((m2 * c - m1) / x - m12 * dl2) / m11
    return dl1, dl2


def _free_rates(
    x: FloatArray,
    l1: FloatArray,
    l2: FloatArray,
    c: FloatArray,
    s: FloatArray,
    pl: FloatArray,
    m1: FloatArray,
    m2: FloatArray,
    m11: FloatArray,
    m12: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``d(l1, l2, psi)/dx`` of the free part: :func:`_stretch_rates` and the meridian angle's
    rate, from its sine ``s`` and ``pl = pbar l1 l2``."""
    dl1, dl2 = _stretch_rates(x, l1, l2, c, m1, m2, m11, m12)
    return dl1, dl2, (pl - m2 * s / x) / m1


@lru_cache(maxsize=16)
def _jacobian_index(nc: int, nf: int) -> IntArray:
    """Storage positions (:func:`.numerics.lapack_band_index`) of the collocation Jacobian's
    single entries for ``nc`` contact and ``nf`` free nodes, in the order
    :meth:`ClampedMembrane._colloc_jacobian` lists their values: the pole row, the three
    junction rows, the rim row (the interval blocks are written through strided views)."""
    m = 2 * nc + 3 * nf
    f0, r, cl = 2 * nc, 2 * nc - 1, 2 * (nc - 1)
    rows = np.array([0, 0, r, r, r, r + 1, r + 1, r + 1, r + 1, r + 2, m - 1])
    cols = np.array([0, 1, f0, cl, f0 + 1, f0 + 1, cl + 1, cl, f0, f0 + 2, m - 2])
    out = lapack_band_index(m, _BANDS, rows, cols)
    out.flags.writeable = False
    return out


# ---------------------------------------------------------------------------- the membrane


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
    max_scan_pressure_pa, max_scan_height, max_scan_stretch
        Pressure limit of the free-branch scan (Pa) and its stop criteria (apex height over
        ``a``, pole stretch).
    """

    energy: StrainEnergy
    radius_m: float
    thickness_m: float
    ring_core_fraction: float = DEFAULT_RING_CORE_FRACTION
    n_log: int = 40
    n_lin: int = 160
    max_scan_pressure_pa: float = 40.0 * PSI_PA
    max_scan_height: float = 12.0
    max_scan_stretch: float = 8.0

    def __post_init__(self) -> None:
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
        """Small-strain shear modulus of the matrix (Pa)."""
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
    def _xi(self) -> FloatArray:
        return _graded_nodes(self.n_log, self.n_lin)

    @cached_property
    def _xi_contact(self) -> FloatArray:
        return _graded_nodes(max(self.n_log // 2, 10), max(self.n_lin // 3, 20))

    def fibre_density(self, x: ArrayLike) -> FloatArray:
        """Ring density at reference radius fraction ``x`` (0 at the pole, -> 1 outside the core)."""
        out: FloatArray = -np.expm1(-((_f(x) / self.ring_core_fraction) ** 2))
        return out

    def _fibre_scale(self, x: FloatArray) -> FloatArray | float:
        # the energy's fibre multiplier at x: the ring density (never used without rings)
        return self.fibre_density(x) if self.energy.c4_pa else 1.0

    def _derivs(
        self, l1: FloatArray, l2: FloatArray, x: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        m = self.energy.membrane_derivatives(l1, l2, self._fibre_scale(x))
        inv = self._inv_mu
        return (m[0] * inv, m[1] * inv, m[2] * inv, m[3] * inv, m[4] * inv)

    # ---------------------------------------------------------------- the ODE right-hand sides
    def free_rhs(
        self,
        x: FloatArray,
        l1: FloatArray,
        l2: FloatArray,
        psi: FloatArray,
        pbar: FloatArray | float,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Dimensionless free-part right-hand side ``d(l1, l2, psi, drop, volume)/dx``.

        ``x = rho/a``, ``pbar = P a/(mu H)``; ``drop`` is the height below the pole and
        ``volume`` in ``a^3`` (module docstring).
        """
        # _derivs' values, without Wm_22
        m1, m2, m11, m12, _, _ = self._kernel(l1, l2, self._fibre_scale(x))
        c, s = np.cos(psi), np.sin(psi)
        dl1, dl2, dpsi = _free_rates(x, l1, l2, c, s, pbar * l1 * l2, m1, m2, m11, m12)
        dz = l1 * s  # drop below the pole
        dv = np.pi * (x * l2) ** 2 * l1 * s
        return dl1, dl2, dpsi, dz, dv

    def contact_rhs(
        self, x: FloatArray, l1: FloatArray, l2: FloatArray, khead: FloatArray | float
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Dimensionless contact-part right-hand side ``d(l1, l2, drop, volume)/dx`` (the
        meridian follows a sphere of curvature ``khead = a/R``; 0 = plane)."""
        # _derivs' values, without Wm_22
        m1, m2, m11, m12, _, _ = self._kernel(l1, l2, self._fibre_scale(x))
        s = -khead * x * l2
        c = np.sqrt(np.maximum(1.0 - s * s, 0.0))
        dl1, dl2 = _stretch_rates(x, l1, l2, c, m1, m2, m11, m12)
        dz = l1 * s
        dv = np.pi * (x * l2) ** 2 * l1 * s
        return dl1, dl2, dz, dv

    # ---------------------------------------------------------------- batch RK4 shooting
    def _shoot(self, lam0: ArrayLike, pbar: ArrayLike, xc: ArrayLike, khead: ArrayLike) -> _Shot:
        """Integrate a batch of shots from the pole to the rim with fixed-step RK4.

        ``lam0``, ``pbar``, ``xc`` (contact radius fraction, 0 = free), ``khead`` (= a/R_head, 0
        for a plane) broadcast to one length ``B``. A failed (curled, compressed or blown-up)
        shot counts as "rim not reached": residual -1.
        """
        lam0, pbar, xc, khead = (_f(v) for v in np.broadcast_arrays(lam0, pbar, xc, khead))
        n = lam0.shape[0]
        alive = np.ones(n, dtype=bool)
        has_contact = xc > _EPS
        y: tuple[FloatArray, ...] = (lam0.copy(), lam0.copy(), np.zeros(n), np.zeros(n))

        def contact_f(x: FloatArray, yy: tuple[FloatArray, ...]) -> tuple[FloatArray, ...]:
            return self.contact_rhs(x, yy[0], yy[1], khead)

        def contact_ok(yy: tuple[FloatArray, ...]) -> BoolArray:
            l1, l2 = yy[0], yy[1]
            ok: BoolArray = (l1 > 0.05) & (l2 > 0.05) & (l1 < 50.0) & (l2 < 50.0)
            return ok

        if np.any(has_contact):
            # members without contact sit at x = 1 with zero steps (no division by x = 0)
            y, alive = rk4_march(
                contact_f,
                y,
                np.where(has_contact, _EPS, 1.0),
                np.where(has_contact, xc - _EPS, 0.0),
                self._xi_contact,
                alive,
                healthy=contact_ok,
                dead=(1.0, 1.0, None, None),
                mask=has_contact,
            )
        l1, l2, zeta, vol = y
        # contact edge quantities
        x_edge = np.where(has_contact, xc, _EPS)
        m1e, m2e, _, _, _ = self._derivs(l1, l2, x_edge)
        r_edge = np.where(has_contact, xc * l2, 0.0)
        psi = np.where(
            has_contact,
            _psi_edge(khead, r_edge),
            pbar * lam0**2 * _EPS / (m1e + m2e),
        )
        t1_edge = np.where(has_contact, m1e / l2, 0.0)

        def free_f(x: FloatArray, yy: tuple[FloatArray, ...]) -> tuple[FloatArray, ...]:
            return self.free_rhs(x, yy[0], yy[1], yy[2], pbar)

        def free_ok(yy: tuple[FloatArray, ...]) -> BoolArray:
            l1, l2, psi = yy[0], yy[1], yy[2]
            ok: BoolArray = (
                (l1 > 0.05)
                & (l2 > 0.05)
                & (l1 < 50.0)
                & (l2 < 50.0)
                & (np.abs(psi) < _PSI_DEAD)
                & np.isfinite(l1)
                & np.isfinite(l2)
                & np.isfinite(psi)
            )
            return ok

        x0 = np.where(has_contact, xc, _EPS)
        (l1, l2, psi, zeta, vol), alive = rk4_march(
            free_f,
            (l1, l2, psi, zeta, vol),
            x0,
            1.0 - x0,
            self._xi,
            alive,
            healthy=free_ok,
            dead=(1.0, 1.0, 0.0, None, None),
        )
        m1r, _m2r, _, _, _ = self._derivs(l1, l2, np.ones(n))
        t1_rim = m1r / l2
        residual = np.where(alive, l2 - 1.0, -1.0)
        force = pbar * np.pi * r_edge**2 - 2.0 * np.pi * r_edge * t1_edge * np.sin(
            np.where(has_contact, _psi_edge(khead, r_edge), 0.0)
        )
        rim_force = pbar * np.pi - 2.0 * np.pi * t1_rim * np.sin(psi)
        return _Shot(
            residual,
            alive,
            zeta,
            vol,
            np.where(has_contact, force, 0.0),
            np.where(alive, rim_force, np.nan),
            r_edge,
            psi,
        )

    # ---------------------------------------------------------------- batch root finding
    def _solve_pressure(
        self, lam0: ArrayLike, xc: ArrayLike, khead: ArrayLike
    ) -> tuple[FloatArray, _Shot]:
        """Dimensionless pressure that clamps the rim, for given pole stretch and contact radius."""
        lam0, xc, khead = (_f(v).ravel() for v in np.broadcast_arrays(lam0, xc, khead))
        n = lam0.size
        lo = np.zeros(n)
        glo = self._shoot(lam0, lo, xc, khead).residual
        hi = np.full(n, 4.0 * (1.0 + self.energy.c4_pa / self.mu_pa) * (lam0 - 1.0) + 1.0)
        for _ in range(30):
            ghi = self._shoot(lam0, hi, xc, khead).residual
            need = ghi > 0.0
            if not np.any(need):
                break
            lo = np.where(need, hi, lo)
            glo = np.where(need, ghi, glo)
            hi = np.where(need, hi * 2.0, hi)

        def shoot(p: FloatArray, idx: IntArray) -> _Shot:
            return self._shoot(lam0[idx], p, xc[idx], khead[idx])

        p, res = self._illinois_shots(shoot, lo.copy(), hi.copy(), glo, ghi, 1e-12)
        return self._rescue(shoot, p, res, lo, hi)

    @staticmethod
    def _illinois_shots(
        shoot: Callable[[FloatArray, IntArray], _Shot],
        lo: FloatArray,
        hi: FloatArray,
        glo: FloatArray,
        ghi: FloatArray,
        xtol: float,
    ) -> tuple[FloatArray, _Shot]:
        def fun(x: FloatArray, idx: IntArray) -> tuple[FloatArray, tuple[NDArray[Any], ...]]:
            r = shoot(x, idx)
            return r.residual, r.as_tuple()

        u, payload = illinois(fun, lo, hi, glo, ghi, xtol)
        return u, _Shot(*payload)

    def _rescue(
        self,
        shoot: Callable[[FloatArray, IntArray], _Shot],
        u: FloatArray,
        res: _Shot,
        lo: FloatArray,
        hi: FloatArray,
        tol: float = 1e-7,
        n_scan: int = 128,
    ) -> tuple[FloatArray, _Shot]:
        """Re-solve members whose bracketed solve ended on a failed (curled) shot.

        Near a clamped solution of a strongly ring-reinforced membrane the shooting residual is
        steep (sensitivity ~1e4) and curled shots can sit between good ones, so regula falsi may
        converge onto a jump instead of a root. For those members: scan the bracket densely,
        take the last sign change between two surviving shots (the root bordering the
        surviving positive side), zoom in up to three times, and solve there again.
        """
        bad = np.nonzero(~(np.abs(res.residual) <= tol))[0]
        if not bad.size:
            return u, res
        a, b = lo[bad].copy(), hi[bad].copy()
        t = np.linspace(0.0, 1.0, n_scan)
        found = np.zeros(bad.size, dtype=bool)
        for _ in range(3):
            grid = a[:, None] + (b - a)[:, None] * t
            rr = shoot(grid.ravel(), np.repeat(bad, n_scan))
            g = rr.residual.reshape(bad.size, n_scan)
            alive = rr.alive.reshape(bad.size, n_scan)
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
        ga = shoot(a[found], sel).residual
        gb = shoot(b[found], sel).residual

        def sub(v: FloatArray, idx: IntArray) -> _Shot:
            return shoot(v, sel[idx])

        u2, res2 = self._illinois_shots(sub, a[found], b[found], ga, gb, 1e-13)
        u = u.copy()
        u[sel] = u2
        merged = {}
        for fl in fields(res):
            v = getattr(res, fl.name).copy()
            v[sel] = getattr(res2, fl.name)
            merged[fl.name] = v
        return u, _Shot(**merged)

    # ---------------------------------------------------------------- batch collocation (global)
    # The collocation residual and its finite-difference Jacobian are formed with the operations
    # free_rhs / contact_rhs use, in the same order (so the same bits), but only the parts the
    # Newton iteration needs: no drop and volume rates, no Wm_22, the mesh and its fibre
    # density once per solve, and for each perturbed unknown only what it changes (the other
    # stretch's powers, the meridian angle's cosine and sine, or the whole strain energy when
    # only the angle moves).
    @cached_property
    def _inv_mu(self) -> float:
        return 1.0 / self.mu_pa

    def _kernel(
        self,
        l1: FloatArray,
        l2: FloatArray,
        w: FloatArray | float,
        t1: StretchTerms | None = None,
        t2: StretchTerms | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, StretchTerms, StretchTerms]:
        """``_derivs``' first four outputs (bit for bit) from the fibre density ``w``, with the
        stretch terms (:meth:`StrainEnergy.membrane_kernel`)."""
        m1, m2, m11, m12, t1, t2 = self.energy.membrane_kernel(l1, l2, w, t1, t2)
        inv = self._inv_mu
        return m1 * inv, m2 * inv, m11 * inv, m12 * inv, t1, t2

    @cached_property
    def _tc(self) -> FloatArray:
        return _graded_nodes(max(self.n_log // 3, 8), max(self.n_lin // 5, 16))

    @cached_property
    def _tf(self) -> FloatArray:
        return _graded_nodes(max(self.n_log // 2, 12), max(self.n_lin // 2, 40))

    def _meshes(self, xc: FloatArray) -> tuple[BoolArray, FloatArray, FloatArray]:
        contact = xc > _EPS
        x0 = np.where(contact, xc, _EPS)
        xf = x0[:, None] + (1.0 - x0)[:, None] * self._tf
        xk = _EPS + (np.maximum(xc, _EPS) - _EPS)[:, None] * self._tc
        return contact, xk, xf

    def _colloc_mesh(self, xc: FloatArray, khead: FloatArray) -> _CollocMesh:
        """Per-member constants of a collocation solve; ``w`` is the fibre density (as
        ``_derivs`` forms it) at the free nodes followed by the contact nodes (the energy is
        evaluated on both in one call)."""
        contact, xk, xf = self._meshes(xc)
        x = np.concatenate([xf, xk], axis=1)
        # without a fibre term the density is never used
        w = self.fibre_density(x) if self.energy.c4_pa else np.ones_like(x)
        hk, hf = np.diff(xk, axis=1), np.diff(xf, axis=1)
        return _CollocMesh(contact, xk, xf, w, hk, hf, 0.5 * hk, 0.5 * hf, -khead[:, None] * xk)

    def _colloc_residual(
        self,
        pbar: FloatArray,
        xc: FloatArray,
        khead: FloatArray,
        mesh: _CollocMesh,
        C: FloatArray,
        F: FloatArray,
    ) -> tuple[FloatArray, tuple[NDArray[Any], ...], int]:
        """Trapezoidal collocation residuals of a batch, the state its Jacobian starts from, and
        the number of meridional-stretch terms that state starts with (the hoop stretch's
        follow; the two counts differ for an Ogden energy).

        Unknown order: C nodes (l1, l2) ..., F nodes (l1, l2, psi) ...; equation order: pole,
        contact intervals, junction (3), free intervals, rim. Free-only problems keep the
        contact unknowns as slack copies of the pole state."""
        contact, xk, xf, w, _hk, _hf, hhk, hhf, nkx = mesh
        b, nc, nf = C.shape[0], C.shape[1], F.shape[1]
        # stretches of the free nodes, then the contact nodes
        L1 = np.concatenate([F[..., 0], C[..., 0]], axis=1)
        L2 = np.concatenate([F[..., 1], C[..., 1]], axis=1)
        M1, M2, M11, M12, t1, t2 = self._kernel(L1, L2, w)
        l1, l2, psi = L1[:, :nf], L2[:, :nf], F[..., 2]
        m1, m2, m11, m12 = M1[:, :nf], M2[:, :nf], M11[:, :nf], M12[:, :nf]
        c, s = np.cos(psi), np.sin(psi)
        pl = pbar[:, None] * l1 * l2
        dl1, dl2, dpsi = _free_rates(xf, l1, l2, c, s, pl, m1, m2, m11, m12)
        q1, q2 = L1[:, nf:], L2[:, nf:]
        n1, n2, n11, n12 = M1[:, nf:], M2[:, nf:], M11[:, nf:], M12[:, nf:]
        sk = nkx * q2
        ck = np.sqrt(np.maximum(1.0 - sk * sk, 0.0))
        el1, el2 = _stretch_rates(xk, q1, q2, ck, n1, n2, n11, n12)
        R = np.empty((b, 2 * nc + 3 * nf))
        R[:, 0] = q1[:, 0] - q2[:, 0]
        for i, (y, f) in enumerate(((q1, el1), (q2, el2))):
            R[:, 1 + i : 2 * nc - 1 : 2] = y[:, 1:] - y[:, :-1] - hhk * (f[:, 1:] + f[:, :-1])
        psi_series = pl[:, 0] * _EPS / (m1[:, 0] + m2[:, 0])
        psi_edge = np.arcsin(np.clip(-khead * xc * C[:, -1, 1], -1.0, 1.0))
        R[:, 2 * nc - 1] = np.where(contact, F[:, 0, 0] - C[:, -1, 0], F[:, 0, 0] - F[:, 0, 1])
        R[:, 2 * nc] = np.where(contact, F[:, 0, 1] - C[:, -1, 1], C[:, -1, 0] - F[:, 0, 0])
        R[:, 2 * nc + 1] = np.where(contact, F[:, 0, 2] - psi_edge, F[:, 0, 2] - psi_series)
        for i, (y, f) in enumerate(((l1, dl1), (l2, dl2), (psi, dpsi))):
            R[:, 2 * nc + 2 + i : -1 : 3] = y[:, 1:] - y[:, :-1] - hhf * (f[:, 1:] + f[:, :-1])
        R[:, -1] = F[:, -1, 1] - 1.0
        state = (*t1, *t2, dl1, dl2, dpsi, M1, M2, M11, M12, c, s, pl, el1, el2, ck, L1, L2)
        return R, state, len(t1)

    def _colloc_jacobian(
        self,
        pbar: FloatArray,
        mesh: _CollocMesh,
        C: FloatArray,
        F: FloatArray,
        state: tuple[NDArray[Any], ...],
        n_terms: int,
    ) -> FloatArray:
        """Banded Jacobian (LAPACK storage) of :meth:`_colloc_residual` by forward differences
        (steps ``1e-7 max(|l|, 1)`` for stretches, ``1e-7`` for the angle), from its state."""
        contact, xk, xf, w, hk, hf, _hhk, _hhf, nkx = mesh
        *terms, dl1, dl2, dpsi, M1, M2, M11, M12, c, s, pl, el1, el2, ck, L1, L2 = state
        t1, t2 = tuple(terms[:n_terms]), tuple(terms[n_terms:])
        b, nc, nf = C.shape[0], C.shape[1], F.shape[1]
        pcol = pbar[:, None]
        JF = np.empty((b, nf, 3, 3))
        JK = np.empty((b, nc, 2, 2))
        l1, l2, psi, q1, q2 = L1[:, :nf], L2[:, :nf], F[..., 2], L1[:, nf:], L2[:, nf:]
        free0, contact0 = (dl1, dl2, dpsi), (el1, el2)

        def column(J: FloatArray, k: int, rates: tuple[FloatArray, ...], base: Any, d: Any) -> None:
            for i, (new, old) in enumerate(zip(rates, base, strict=True)):
                J[..., i, k] = (new - old) / d

        # the stretches (free and contact nodes in one energy evaluation; the other stretch's
        # terms reused)
        for k, L in enumerate((L1, L2)):
            D = 1e-7 * np.maximum(np.abs(L), 1.0)
            A = L + D
            P = self._kernel(A, L2, w, None, t2) if k == 0 else self._kernel(L1, A, w, t1, None)
            a, d = A[:, :nf], D[:, :nf]
            u1, u2 = (a, l2) if k == 0 else (l1, a)
            p1, p2, p11, p12 = (v[:, :nf] for v in P[:4])
            column(JF, k, _free_rates(xf, u1, u2, c, s, pcol * u1 * u2, p1, p2, p11, p12), free0, d)
            a, d = A[:, nf:], D[:, nf:]
            u1, u2 = (a, q2) if k == 0 else (q1, a)
            if k == 0:
                cu = ck
            else:
                su = nkx * a
                cu = np.sqrt(np.maximum(1.0 - su * su, 0.0))
            p1, p2, p11, p12 = (v[:, nf:] for v in P[:4])
            column(JK, k, _stretch_rates(xk, u1, u2, cu, p1, p2, p11, p12), contact0, d)
        # meridian angle (the strain energy does not change)
        m1, m2, m11, m12 = M1[:, :nf], M2[:, :nf], M11[:, :nf], M12[:, :nf]
        h = 1e-7 * 1.0
        a = psi + h
        column(JF, 2, _free_rates(xf, l1, l2, np.cos(a), np.sin(a), pl, m1, m2, m11, m12), free0, h)
        # assembly: every entry is written once, as 0 + value (as the former per-block adds);
        # the interval blocks through strided views of the storage, one operation per kind
        m = 2 * nc + 3 * nf
        flat = lapack_band_zeros(b, m, _BANDS)

        def blocks(row0: int, col0: int, n: int, d: int) -> FloatArray:
            return lapack_band_blocks(flat, m, _BANDS, row0, col0, n, d)

        trapezoid_blocks(hk, JK, out=(blocks(1, 0, nc - 1, 2), blocks(1, 2, nc - 1, 2)))
        r0, f0 = 2 * nc + 2, 2 * nc
        trapezoid_blocks(hf, JF, out=(blocks(r0, f0, nf - 1, 3), blocks(r0, f0 + 3, nf - 1, 3)))
        ones = np.ones((b, 1))
        cn = np.where(contact, 1.0, 0.0)[:, None]
        vals = np.concatenate(
            [ones, -ones, ones, -cn, -(1 - cn), cn, -cn, 1 - cn, -(1 - cn), ones, ones], axis=1
        )
        flat[:, _jacobian_index(nc, nf)] = vals + 0.0
        return lapack_band_matrix(flat, m, _BANDS)

    def _collocate(
        self,
        pbar: ArrayLike,
        xc: ArrayLike,
        khead: ArrayLike,
        C: FloatArray,
        F: FloatArray,
        tol: float = 1e-10,
        maxit: int = 40,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Damped Newton on the collocation equations for a batch, from the guess ``(C, F)``."""
        pb, xcf, kh = _f(pbar), _f(xc), _f(khead)
        b, nc, nf = pb.size, C.shape[1], F.shape[1]
        mesh = self._colloc_mesh(xcf, kh)
        n_terms = [0]

        def rows_of(rows: IntArray) -> tuple[FloatArray, FloatArray, FloatArray, _CollocMesh]:
            if rows.size == b:  # rows are sorted and distinct: all of them
                return pb, xcf, kh, mesh
            return pb[rows], xcf[rows], kh[rows], mesh.rows(rows)

        def unpack(z: FloatArray) -> tuple[FloatArray, FloatArray]:
            k = z.shape[0]
            return z[:, : 2 * nc].reshape(k, nc, 2), z[:, 2 * nc :].reshape(k, nf, 3)

        def residual(z: FloatArray, rows: IntArray) -> tuple[FloatArray, tuple[NDArray[Any], ...]]:
            zc, zf = unpack(z)
            p, x, k, me = rows_of(rows)
            R, state, n_terms[0] = self._colloc_residual(p, x, k, me, zc, zf)
            return R, state

        def jacobian(z: FloatArray, rows: IntArray, state: tuple[NDArray[Any], ...]) -> FloatArray:
            zc, zf = unpack(z)
            p, _x, _k, me = rows_of(rows)
            return self._colloc_jacobian(p, me, zc, zf, state, n_terms[0])

        def feasible(z: FloatArray) -> BoolArray:
            zc, zf = unpack(z)
            ok: BoolArray = (np.min(zf[..., :2], axis=(1, 2)) > 0.05) & (
                np.min(zc, axis=(1, 2)) > 0.05
            )
            return ok

        z0 = np.concatenate([C.reshape(b, -1), F.reshape(b, -1)], axis=1)
        z, norm = damped_newton_banded(
            residual, jacobian, z0, _BANDS, feasible=feasible, tol=tol, maxit=maxit
        )
        zc, zf = unpack(z)
        return zc, zf, norm

    def _outputs(
        self, pbar: FloatArray, xc: FloatArray, khead: FloatArray, C: FloatArray, F: FloatArray
    ) -> _Solved:
        contact, xk, xf = self._meshes(xc)
        fF = self.free_rhs(xf, F[..., 0], F[..., 1], F[..., 2], pbar[:, None])
        fK = self.contact_rhs(xk, C[..., 0], C[..., 1], khead[:, None])
        hf = np.diff(xf, axis=1)
        hk = np.diff(xk, axis=1)

        def trap(f: FloatArray, h: FloatArray) -> FloatArray:
            out: FloatArray = np.sum(0.5 * h * (f[:, 1:] + f[:, :-1]), axis=1)
            return out

        height = trap(fF[3], hf) + np.where(contact, trap(fK[2], hk), 0.0)
        volume = trap(fF[4], hf) + np.where(contact, trap(fK[3], hk), 0.0)
        l2e = np.where(contact, C[:, -1, 1], 1.0)
        r_edge = np.where(contact, xc * l2e, 0.0)
        m1e, _, _, _, _ = self._derivs(
            np.where(contact, C[:, -1, 0], 1.0), l2e, np.maximum(xc, _EPS)
        )
        psi_e = _psi_edge(khead, r_edge)
        force = pbar * np.pi * r_edge**2 - 2.0 * np.pi * r_edge * (m1e / l2e) * np.sin(psi_e)
        m1r, _, _, _, _ = self._derivs(F[:, -1, 0], F[:, -1, 1], np.ones_like(pbar))
        rim_force = pbar * np.pi - 2.0 * np.pi * (m1r / F[:, -1, 1]) * np.sin(F[:, -1, 2])
        lam0 = np.where(contact, C[:, 0, 0], F[:, 0, 0])
        return _Solved(
            height,
            volume,
            np.where(contact, force, 0.0),
            rim_force,
            r_edge,
            lam0,
            F[:, -1, 1] - 1.0,
        )

    def _guess_free(self, pbar: FloatArray) -> tuple[FloatArray, FloatArray]:
        """A rough free-inflation profile (Foppl-like cap) to start Newton from at low pressure."""
        b = pbar.size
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
    def _profile_of(
        xk: FloatArray, xf: FloatArray, C: FloatArray, F: FloatArray, contact: BoolArray
    ) -> _Profile:
        """(x, l1, l2, psi) of solved profiles on one merged abscissa, for guess transfer."""
        nk = xk.shape[1]
        xs = np.where(
            contact[:, None],
            np.concatenate([xk, xf[:, 1:]], axis=1),
            np.concatenate([np.repeat(xf[:, :1], nk, axis=1), xf[:, 1:]], axis=1),
        )
        ps = np.concatenate([np.zeros_like(C[..., 0]), F[:, 1:, 2]], axis=1)
        l1, l2 = (
            np.where(
                contact[:, None],
                np.concatenate([C[..., k], F[:, 1:, k]], axis=1),
                np.concatenate([np.repeat(F[:, :1, k], nk, axis=1), F[:, 1:, k]], axis=1),
            )
            for k in (0, 1)
        )
        return xs, l1, l2, ps

    def _profile_at(self, xc: FloatArray, C: FloatArray, F: FloatArray) -> _Profile:
        contact, xk, xf = self._meshes(xc)
        return self._profile_of(xk, xf, C, F, contact)

    def _transfer(
        self, prof: _Profile, xc_new: FloatArray, khead: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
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

    def _solve_contact_from(
        self, prof: _Profile, pbar: FloatArray, xc: FloatArray, khead: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        return self._collocate(pbar, xc, khead, *self._transfer(prof, xc, khead))

    # ---------------------------------------------------------------- states from the solvers
    def _state(
        self, pbar: FloatArray, lam0: FloatArray, xc: FloatArray, res: _Shot | _Solved, shape: Any
    ) -> MembraneState:
        ps, fs, a = self.pressure_scale_pa, self.force_scale_n, self.radius_m

        def r(v: ArrayLike) -> FloatArray:
            return _f(v).reshape(shape)

        return MembraneState(
            r(pbar * ps),
            r(lam0),
            r(res.height * a),
            r(res.volume * a**3),
            r(res.contact_radius * a),
            r(xc),
            r(res.force * fs),
            r(res.rim_force * fs),
            r(res.residual),
        )

    def state_from_pole_stretch(
        self,
        pole_stretch: ArrayLike,
        contact_fraction: ArrayLike = 0.0,
        head_radius_m: float = math.inf,
    ) -> MembraneState:
        """Solve for the pressure given the pole stretch (and contact extent); vectorised.

        By RK4 shooting in pressure (Illinois on the rim residual), independent of the
        collocation solver the other methods use.

        Parameters
        ----------
        pole_stretch : array_like
            ``lam0 > 1``.
        contact_fraction : array_like
            Reference radius of the contact patch over ``a`` (0 = free inflation).
        head_radius_m
            Radius of the contacting sphere (``inf`` = plane).
        """
        lam0 = _f(pole_stretch)
        if not np.all(np.isfinite(lam0)) or np.any(lam0 <= 1.0):
            raise InflationDomainError("pole stretch must be > 1 (inflation only)")
        shape = np.broadcast(lam0, np.asarray(contact_fraction)).shape
        kh = self.radius_m / head_radius_m
        p, res = self._solve_pressure(lam0, contact_fraction, kh)
        return self._state(
            p,
            np.broadcast_to(lam0, shape).ravel(),
            _f(np.broadcast_to(contact_fraction, shape)).ravel(),
            res,
            shape,
        )

    # ---------------------------------------------------------------- free inflation
    def _start_free(self, pbar: float) -> tuple[FloatArray, FloatArray]:
        """The collocation solution at the first (tiny) pressure of the free-branch scan."""
        zero = np.zeros(1)
        C, F = self._guess_free(np.array([pbar]))
        C2, F2, nrm = self._collocate(np.array([pbar]), zero, zero, C, F)
        if not nrm[0] <= _NEWTON_TOL and self.energy.c4_pa:
            # stiff rings: start from the bare disc and raise the ring stiffness step by step
            for frac in (0.0, 0.03, 0.1, 0.3, 1.0):
                helper = replace(
                    self,
                    energy=self.energy.with_fibre(
                        frac * self.energy.c4_pa, self.energy.fibre_angle_rad
                    ),
                )
                # same dimensionless pressure scale: mu does not depend on the rings
                C2, F2, nrm = helper._collocate(np.array([pbar]), zero, zero, C, F)
                if not nrm[0] <= _NEWTON_TOL:
                    break
                C, F = C2, F2
        if not nrm[0] <= _NEWTON_TOL:
            raise SolverError(
                "free inflation: the collocation solver did not start (the material is too "
                "soft for the ring stiffness, or the disc too thin)"
            )
        return C2, F2

    @cached_property
    def free_branch(self) -> FreeBranch:
        """Free inflation on the stable branch, by pressure continuation of the collocation solver.

        Pressures grow geometrically from ``1e-4 mu H / a`` (steps halved where Newton fails)
        up to :attr:`max_scan_pressure_pa`, an apex height of ``max_scan_height * a`` or a pole
        stretch of ``max_scan_stretch``, or until the steps shrink below ``1e-5`` relative: there
        the branch has reached its limit point (no equilibrium at a higher pressure).

        Raises
        ------
        SolverError
            The collocation solver cannot start at the smallest pressure.
        """
        ps = self.pressure_scale_pa
        zero = np.zeros(1)
        pbar0 = 1e-4
        C, F = self._start_free(pbar0)
        Sol = tuple[FloatArray, FloatArray, _Solved]

        def solve(p: float, prev: Sol, n_solved: int) -> Sol | None:
            C2, F2, nrm = self._collocate(np.array([p]), zero, zero, prev[0], prev[1], maxit=25)
            # a pole stretch falling with rising pressure is the unstable branch: refuse it
            ok = nrm[0] <= _NEWTON_TOL and (n_solved < 2 or F2[0, 0, 0] >= prev[2].lam0[0] - 1e-12)
            if not ok:
                return None
            return C2, F2, self._outputs(np.array([p]), zero, zero, C2, F2)

        def done(sol: Sol) -> bool:
            out = sol[2]
            return bool(out.height[0] > self.max_scan_height or out.lam0[0] > self.max_scan_stretch)

        start = (C, F, self._outputs(np.array([pbar0]), zero, zero, C, F))
        params, sols, limited = geometric_continuation(
            solve, pbar0, start, self.max_scan_pressure_pa / ps, done=done
        )
        a = self.radius_m
        return FreeBranch(
            np.array(params) * ps,
            np.array([s[2].lam0[0] for s in sols]),
            np.array([s[2].height[0] for s in sols]) * a,
            np.array([s[2].volume[0] for s in sols]) * a**3,
            limited,
            np.array([s[0][0] for s in sols]),
            np.array([s[1][0] for s in sols]),
        )

    @cached_property
    def limit_point(self) -> LimitPoint | None:
        """The limit point (pressure maximum) of free inflation, or ``None`` within the scan.

        Located as the pressure where continuation stops (to ~1e-5 relative); see
        :attr:`free_branch`.
        """
        br = self.free_branch
        if not br.limited:
            return None
        return LimitPoint(float(br.pressure_pa[-1]), float(br.pole_stretch[-1]))

    def _branch_guess(self, pbar: FloatArray) -> tuple[FloatArray, FloatArray]:
        br = self.free_branch
        pb = br.pressure_pa / self.pressure_scale_pa
        k = np.clip(np.searchsorted(pb, pbar, side="right") - 1, 0, pb.size - 1)
        return br.nodes_contact[k], br.nodes_free[k]

    def check_free_pressure(self, pressure_pa: ArrayLike) -> None:
        """Raise :class:`InflationDomainError` unless every pressure is on the stable free branch
        (finite, >= 0 and not above the limit point or the scanned range)."""
        q = _f(pressure_pa)
        br = self.free_branch
        if not np.all(np.isfinite(q)) or np.any(q < 0.0):
            raise InflationDomainError("pressure must be finite and >= 0 (gauge)")
        top = br.pressure_pa[-1]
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

    def solve_free(
        self, pbar: ArrayLike, guess: tuple[FloatArray, FloatArray] | None = None
    ) -> tuple[FloatArray, FloatArray, _Solved]:
        """Collocation solutions of free inflation at dimensionless pressures on the branch.

        Started from ``guess`` (nodal unknowns) or the tabulated branch.

        Raises
        ------
        SolverError
            Newton did not converge for some pressure.
        """
        pb = _f(pbar).ravel()
        C, F = self._branch_guess(pb) if guess is None else guess
        z = np.zeros(pb.size)
        C, F, nrm = self._collocate(pb, z, z, C, F)
        bad = ~(nrm <= _NEWTON_TOL)
        if np.any(bad):
            raise SolverError(
                f"free inflation did not converge at {pb[bad][0] * self.pressure_scale_pa:.6g} Pa"
            )
        return C, F, self._outputs(pb, z, z, C, F)

    def free_state(
        self,
        *,
        pressure_pa: ArrayLike | None = None,
        apex_height_m: ArrayLike | None = None,
        pole_stretch: ArrayLike | None = None,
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
            raise InflationDomainError(
                "give exactly one of pressure_pa, apex_height_m, pole_stretch"
            )
        br = self.free_branch
        ps = self.pressure_scale_pa
        lim = self.limit_point
        target: FloatArray | None
        if pressure_pa is not None:
            q = _f(pressure_pa)
            self.check_free_pressure(q)
            target = None
        else:
            q = _f(apex_height_m if apex_height_m is not None else pole_stretch)  # type: ignore[arg-type]
            name, tab, floor, unit = (
                ("apex height", br.apex_height_m, 0.0, " m")
                if apex_height_m is not None
                else ("pole stretch", br.pole_stretch, 1.0, "")
            )
            if not np.all(np.isfinite(q)) or np.any(q < floor):
                raise InflationDomainError(f"{name} must be finite and >= {floor:g}{unit}")
            if np.any(q > tab[-1]):
                where = (
                    "the limit point"
                    if lim is not None
                    else f"reached at {br.pressure_pa[-1]:.6g} Pa, the end of the solved range"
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
            pbar = np.interp(flat, target, br.pressure_pa / ps)
        zero = (flat == 0.0) if target is None or apex_height_m is not None else (flat == 1.0)
        pbar = np.where(zero, 0.0, pbar)
        out = _Solved(
            np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.ones(n), np.zeros(n)
        )
        idx = np.nonzero(~zero)[0]
        if idx.size:
            pb = np.maximum(pbar[idx], br.pressure_pa[0] / ps)
            _C, _F, res = self.solve_free(pb)
            if target is not None:
                pb, res = self._invert_free(pb, res, flat[idx], apex_height_m is not None)
            pbar[idx] = pb
            for fl in fields(out):
                getattr(out, fl.name)[idx] = getattr(res, fl.name)
        return self._state(pbar, out.lam0, np.zeros(n), out, shape)

    def _invert_free(
        self, pb: FloatArray, res: _Solved, want_si: FloatArray, by_height: bool
    ) -> tuple[FloatArray, _Solved]:
        """Secant iteration in pressure to a wanted apex height (or pole stretch)."""
        br = self.free_branch

        def value(r: _Solved) -> FloatArray:
            return r.height if by_height else r.lam0

        want = want_si / (self.radius_m if by_height else 1.0)
        p0, f0 = pb, value(res) - want
        p1 = pb * (1.0 + 1e-3)
        _C1, _F1, r1 = self.solve_free(p1)
        f1 = value(r1) - want
        for _ in range(30):
            with np.errstate(divide="ignore", invalid="ignore"):
                p2 = np.where(f1 != f0, p1 - f1 * (p1 - p0) / (f1 - f0), p1)
            p2 = np.clip(
                p2,
                0.5 * p1,
                min(1.5 * float(np.max(p1)), br.pressure_pa[-1] / self.pressure_scale_pa),
            )
            _C2, _F2, r2 = self.solve_free(p2)
            p0, f0, p1, f1, res = p1, f1, p2, value(r2) - want, r2
            if np.all(np.abs(f1) <= 1e-11 * np.maximum(np.abs(want), 1.0)):
                break
        return p1, res

    # ---------------------------------------------------------------- contact by collocation
    def _grow_patch(
        self,
        prof: _Profile,
        pbar: FloatArray,
        x_prev: FloatArray | float,
        x: float,
        kh: FloatArray,
        todo: BoolArray,
        what: str,
    ) -> tuple[FloatArray, FloatArray]:
        """Collocation at patch fraction ``x`` from the profile ``prof``; members that fail get a
        half step first (continuation in the patch fraction)."""
        xc = np.full(pbar.size, x)
        C, F, nrm = self._solve_contact_from(prof, pbar, xc, kh)
        fail = todo & ~(nrm <= _NEWTON_TOL)
        if np.any(fail):
            xm = np.where(fail, 0.5 * (_f(x_prev) + x), x)
            Cm, Fm, _nm = self._solve_contact_from(prof, pbar, xm, kh)
            Cr, Fr, nr = self._solve_contact_from(self._profile_at(xm, Cm, Fm), pbar, xc, kh)
            C = np.where(fail[:, None, None], Cr, C)
            F = np.where(fail[:, None, None], Fr, F)
            nrm = np.where(fail, nr, nrm)
        bad = todo & ~(nrm <= _NEWTON_TOL)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise SolverError(
                f"membrane contact did not converge{what} at "
                f"{pbar[i] * self.pressure_scale_pa:.6g} Pa, patch fraction {x:.3g}"
            )
        return C, F

    def contact_sweep(
        self,
        pressure_pa: ArrayLike,
        contact_fractions: ArrayLike,
        head_radius_m: float = math.inf,
    ) -> ContactSweep:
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

        Raises
        ------
        SolverError
            Newton fails for a patch even after a halved step.
        """
        p = _f(pressure_pa).ravel()
        xs = _f(contact_fractions).ravel()
        if np.any(np.diff(xs) <= 0) or xs[0] <= _EPS or xs[-1] >= 1.0:
            raise InflationDomainError("contact fractions must increase within (0, 1)")
        self.check_free_pressure(p)
        pbar = p / self.pressure_scale_pa
        kh = np.full(p.size, self.radius_m / head_radius_m)
        C, F, _ = self.solve_free(pbar)
        prof = self._profile_at(np.zeros(p.size), C, F)
        names = ("height", "force", "rim_force", "contact_radius", "volume", "lam0")
        out = {k: np.empty((p.size, xs.size)) for k in names}
        todo = np.ones(p.size, dtype=bool)
        for j, x in enumerate(xs):
            C, F = self._grow_patch(prof, pbar, xs[j - 1] if j else 0.0, float(x), kh, todo, "")
            xc = np.full(p.size, x)
            res = self._outputs(pbar, xc, kh, C, F)
            for k in names:
                out[k][:, j] = getattr(res, k)
            prof = self._profile_at(xc, C, F)
        a, fs = self.radius_m, self.force_scale_n
        return ContactSweep(
            out["height"] * a,
            out["force"] * fs,
            out["rim_force"] * fs,
            out["contact_radius"] * a,
            out["volume"] * a**3,
            out["lam0"],
        )

    def contact_state(
        self,
        pressure_pa: ArrayLike,
        standoff_m: ArrayLike,
        head_radius_m: float = math.inf,
    ) -> ContactState:
        """Contact states at given pressures and standoffs (vectorised; exact solves).

        Continuation in the patch fraction from the free state until the standoff is passed,
        then an Illinois iteration on the patch fraction. Out of contact (``s >= h(P)``) the
        force is 0.

        Raises
        ------
        InflationDomainError
            A pressure off the stable branch, a non-positive standoff, or a standoff that would
            flatten more than 95 % of the disc.
        SolverError
            The collocation solver fails while growing the patch.
        """
        p, s = np.broadcast_arrays(_f(pressure_pa), _f(standoff_m))
        shape = p.shape
        p, s = p.ravel().copy(), s.ravel().copy()
        self.check_free_pressure(p)
        if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
            raise InflationDomainError("standoff must be finite and > 0", quantity="standoff")
        n = p.size
        free = self.free_state(pressure_pa=p)
        inside = s < free.apex_height_m
        force, rim, crad, frac = (np.zeros(n) for _ in range(4))
        lam, vol = free.pole_stretch.copy(), free.volume_m3.copy()
        warm = None
        idx = np.nonzero(inside)[0]
        if idx.size:
            xm, C, F, res = self._patch_to_standoff(
                p[idx] / self.pressure_scale_pa,
                free.apex_height_m[idx] / self.radius_m,
                s[idx] / self.radius_m,
                np.full(idx.size, self.radius_m / head_radius_m),
            )
            a, fs = self.radius_m, self.force_scale_n
            force[idx] = res.force * fs
            rim[idx] = res.rim_force * fs
            crad[idx] = res.contact_radius * a
            frac[idx] = xm
            lam[idx] = res.lam0
            vol[idx] = res.volume * a**3
            warm = ContactWarmStart(idx, xm, C, F)

        def r(v: FloatArray) -> FloatArray:
            return v.reshape(shape)

        return ContactState(
            r(p),
            r(s),
            r(force),
            r(crad),
            r(lam),
            r(frac),
            r(rim),
            r(vol),
            inside.reshape(shape),
            warm,
        )

    def _patch_to_standoff(
        self, pb: FloatArray, h_free: FloatArray, target: FloatArray, kh: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, _Solved]:
        """Patch fractions whose solved standoff equals ``target`` (all dimensionless)."""
        m = pb.size
        C, F, _ = self.solve_free(pb)
        prof_lo = self._profile_at(np.zeros(m), C, F)
        x_lo, f_lo = np.zeros(m), h_free - target
        x_hi = np.full(m, np.nan)
        f_hi = np.full(m, np.nan)
        steps = np.concatenate([np.linspace(0.03, 0.3, 10), np.linspace(0.33, 0.95, 21)])
        for x in steps:
            todo = np.isnan(x_hi)
            if not np.any(todo):
                break
            C, F = self._grow_patch(
                prof_lo, pb, x_lo, float(x), kh, todo, " while growing the patch"
            )
            xc = np.full(m, x)
            f = self._outputs(pb, xc, kh, C, F).height - target
            prof_new = self._profile_at(xc, C, F)
            passed = todo & (f <= 0.0)
            keep = todo & ~passed
            x_hi = np.where(passed, x, x_hi)
            f_hi = np.where(passed, f, f_hi)
            x_lo = np.where(keep, x, x_lo)
            f_lo = np.where(keep, f, f_lo)
            for a_, b_ in zip(prof_lo, prof_new, strict=True):
                a_[keep] = b_[keep]
        if np.any(np.isnan(x_hi)):
            raise InflationDomainError(
                "standoff too small: the IAB would be flattened over more than 95% of its radius",
                quantity="standoff",
            )
        # Illinois on the patch fraction, every member iterated until all have converged;
        # guesses from the profile on the bracket's small-patch side
        side = np.zeros(m)
        res: _Solved | None = None
        xm = x_lo
        for _ in range(60):
            xm = illinois_candidate(x_lo, x_hi, f_lo, f_hi)
            C, F, nrm = self._solve_contact_from(prof_lo, pb, xm, kh)
            if not np.all(nrm <= _NEWTON_TOL):
                raise SolverError("membrane contact did not converge (patch iteration)")
            res = self._outputs(pb, xm, kh, C, F)
            f = res.height - target
            if np.all(np.abs(f) <= 1e-12):
                break
            x_lo, x_hi, f_lo, f_hi, side, at_hi = illinois_update(
                x_lo, x_hi, f_lo, f_hi, side, xm, f
            )
            prof_new = self._profile_at(xm, C, F)
            for a_, b_ in zip(prof_lo, prof_new, strict=True):
                a_[~at_hi] = b_[~at_hi]
            if np.all(np.abs(x_hi - x_lo) <= 1e-13):
                break
        assert res is not None
        return xm, C, F, res

    # ---------------------------------------------------------------- gas volume (pneumatics)
    def gas_volume(
        self,
        pressure_pa: ArrayLike,
        standoff_m: ArrayLike = math.inf,
        head_radius_m: float = math.inf,
        *,
        rel_step: float = 1e-4,
    ) -> GasVolume:
        """Enclosed gas volume ``V(P, s)`` and compliance ``dV/dP`` at fixed standoff.

        Parameters
        ----------
        pressure_pa : array_like
            Gauge pressures on the stable free branch (Pa), ``> 0``.
        standoff_m : array_like
            Head standoff from the base (m); ``inf`` (default) = free inflation. Broadcast with
            ``pressure_pa``.
        head_radius_m
            Local head radius (``inf`` = plane).
        rel_step
            Relative pressure step of the central difference for ``dV/dP``.

        Returns
        -------
        GasVolume
            Arrays of the broadcast shape.

        Notes
        -----
        ``V`` is the membrane's volume integral ``pi int r^2 dz`` (module docstring, ``dv``
        term) of exact solves; ``dV/dP = (V(P + d) - V(P - d)) / 2d`` with ``d = rel_step P``
        (one batch of exact solves; truncation error ``O(d^2)``). Near first touch the
        derivative jumps (free -> constrained); requests within ``d`` of it see the mean.
        """
        p, s = np.broadcast_arrays(_f(pressure_pa), _f(standoff_m))
        if not np.all(np.isfinite(p)) or np.any(p <= 0.0):
            raise InflationDomainError("pressure must be finite and > 0 (gauge)")
        d = rel_step * p
        pts = np.stack([p, p + d, p - d])
        ss = np.stack([s, s, s])
        free = ~np.isfinite(ss)
        vol = np.empty(pts.shape)
        touch = np.zeros(pts.shape, dtype=bool)
        if np.any(free):
            vol[free] = self.free_state(pressure_pa=pts[free]).volume_m3
        if np.any(~free):
            cs = self.contact_state(pts[~free], ss[~free], head_radius_m)
            vol[~free] = cs.volume_m3
            touch[~free] = cs.in_contact
        return GasVolume(p.copy(), s.copy(), vol[0], (vol[1] - vol[2]) / (2.0 * d), touch[0])

    # ---------------------------------------------------------------- profiles
    def free_profile(self, pressure_pa: float) -> MembraneProfile:
        """The deformed meridian of free inflation at one pressure (collocation nodes)."""
        self.check_free_pressure(np.array([pressure_pa]))
        pbar = (
            np.array([max(pressure_pa, self.free_branch.pressure_pa[0])]) / self.pressure_scale_pa
        )
        _C, F, _out = self.solve_free(pbar)
        _, _xk, xf = self._meshes(np.zeros(1))
        x = xf[0]
        l1, l2, psi = F[0, :, 0], F[0, :, 1], F[0, :, 2]
        fz = self.free_rhs(x, l1, l2, psi, pbar[0])[3]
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
