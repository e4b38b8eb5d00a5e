"""The IAB as a force actuator: normal force on the head as a function of pressure and standoff.

Convention (docs/conventions.md): the standoff ``s`` is the distance, along the IAB axis, from the
IAB's base centre (the plane of the flat disc at rest) to the head surface. The head is locally a
rigid frictionless plane perpendicular to the axis (or a sphere of the local head radius whose
lowest point is on the axis). The IAB touches once its free apex height ``h(P)`` reaches ``s``;
before that the force is exactly zero. In contact the membrane follows the head over a patch of
radius ``c`` and (plane) ``F_n = P pi c^2``.

Two implementations with one interface (all methods broadcast ``pressure_pa`` and ``standoff_m``):

- :class:`MembraneActuator` -- every call solves the membrane boundary-value problem (accurate,
  slow: use for checks and single operating points);
- :class:`TabulatedActuator` -- bicubic splines of the solved force on a (pressure, standoff
  ratio) grid, built once per IAB type; cheap enough for 1e5 evaluations in the hot loops.

Domain: ``P`` in ``[p_min_pa, p_max_pa]`` of the table (gauge), ``s >= u_min h(P)`` where
``u_min`` is the deepest indentation tabulated (``s/h`` of a patch of ``contact_fraction_max``
of the disc). Outside it every method raises :class:`ActuatorDomainError` (no extrapolation).
Inside, the force is C2 in ``P`` and ``s`` while in contact (bicubic), zero out of contact, and
continuous with a slope jump at first touch ``s = h(P)`` (the physical kink).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import ClassVar

import numpy as np
from scipy import interpolate

from ..units import PSI_PA
from .energies import ArrayIn, StrainEnergy
from .errors import InflationDomainError, SolverError
from .membrane import DEFAULT_RING_CORE_FRACTION, ClampedMembrane, ContactState, GasVolume
from .numerics import FloatArray
from .table_cache import TableStore, active_store, build_lock, table_key

__all__ = [
    "DEFAULT_PRESSURE_RANGE_PA",
    "DEFAULT_RING_C4_PA",
    "ActuatorDomainError",
    "ContactState",
    "MembraneActuator",
    "TabulatedActuator",
    "tabulated_actuator",
]

#: Default tabulated pressure range (Pa gauge): 0.3 psi to 16 psi, covering the 3--15 psi band.
DEFAULT_PRESSURE_RANGE_PA = (0.3 * PSI_PA, 16.0 * PSI_PA)

#: Default ring stiffness C4 (Pa) of the fabric reinforcement. Basis: a polyester ring fabric
#: (in-plane tensile modulus ~40 MPa) taking 0.5 mm of the 2.5 mm wall (fraction 0.2), the
#: laser-cut rings covering half of the disc: E_eff ~ 40 MPa x 0.2 x 0.5 = 4 MPa, and the fibre
#: term's small-strain modulus is 4 C4, so C4 = 1 MPa (about 14 times the matrix shear modulus).
#: With it the Dragon Skin 10 IAB of the paper's size has no limit point up to 40 psi, while the
#: same disc without rings balloons (docs/model.md, "Membrane model").
DEFAULT_RING_C4_PA = 1.0e6


class ActuatorDomainError(InflationDomainError):
    """A (pressure, standoff) outside the actuator model's documented domain."""


def _check_pressure(p: FloatArray, lo: float, hi: float) -> None:
    if not np.all(np.isfinite(p)):
        raise ActuatorDomainError("pressure must be finite")
    if np.any(p < lo) or np.any(p > hi):
        bad = float(p[(p < lo) | (p > hi)].flat[0])
        raise ActuatorDomainError(
            f"pressure {bad:.6g} Pa is outside the actuator table [{lo:.6g}, {hi:.6g}] Pa"
        )


class _TableBuilder:
    """Solves the contact problem on a (pressure, contact fraction) grid (collocation sweep)."""

    def __init__(
        self,
        membrane: ClampedMembrane,
        p_lo: float,
        p_hi: float,
        head_radius_m: float,
        n_p: int,
        n_x: int,
        x_max: float,
    ):
        self.m = membrane
        self.head_radius_m = head_radius_m
        lim = membrane.limit_point
        if lim is not None and lim.pressure_pa <= p_hi:
            raise ActuatorDomainError(
                f"the IAB snaps through at {lim.pressure_pa:.6g} Pa (pole stretch "
                f"{lim.stretch:.4g}), below the required maximum pressure {p_hi:.6g} Pa; add ring "
                f"reinforcement (ring_c4) or lower the pressure range"
            )
        top = membrane.free_branch.pressure_pa[-1]
        if top < p_hi:
            raise ActuatorDomainError(
                f"free inflation is solved only up to {top:.6g} Pa (the IAB "
                f"balloons); lower the pressure range below it"
            )
        self.p = np.geomspace(p_lo, p_hi, n_p)
        # Graded at both ends: towards first touch, where the patch grows fastest, and towards
        # the deepest indentation, where the force saturates (F(u) bends sharply, so the
        # stiffness -dF/ds is small and a coarse end spacing made its relative error ~30 %).
        # g(t) = 1 - (1 - t^1.5)^1.5 ~ 1.5 t^1.5 at touch and has g'(1) = 0 at the deep end.
        t = np.linspace(0.0, 1.0, n_x)
        self.x = x_max * (1.0 - (1.0 - t**1.5) ** 1.5)
        free = membrane.free_state(pressure_pa=self.p)
        self.h = free.apex_height_m
        self.lam_free = free.pole_stretch
        self.vol_free = free.volume_m3

    def solve(self) -> dict[str, FloatArray]:
        sw = self.m.contact_sweep(self.p, self.x[1:], self.head_radius_m)

        def col(v: FloatArray, f: FloatArray) -> FloatArray:
            return np.concatenate([f[:, None], v], axis=1)

        zeros = np.zeros(self.p.size)
        return {
            "s": col(sw.standoff_m, self.h),
            "force": col(sw.normal_force_n, zeros),
            "crad": col(sw.contact_radius_m, zeros),
            "vol": col(sw.volume_m3, self.vol_free),
            "rim": col(sw.rim_force_n, zeros),
            "lam": col(sw.pole_stretch, self.lam_free),
            "x": np.broadcast_to(self.x, (self.p.size, self.x.size)),
        }


@dataclass(frozen=True)
class TabulatedActuator:
    """Fast actuator model: bicubic splines of the solved contact problem.

    Build with :meth:`build` (or the cached :func:`tabulated_actuator`).

    Attributes
    ----------
    p_min_pa, p_max_pa
        Tabulated pressure range (Pa gauge).
    u_min
        Smallest tabulated standoff ratio ``s / h(P)``.
    equilibrium_rel_error
        Largest disagreement, over the solved grid, between the force on the head and the
        clamp's reaction, relative to ``P pi a^2`` (a discretisation check of the solutions).
    """

    #: Every output element depends only on the same element of the inputs (spline lookups),
    #: so the grasp core evaluates all contacts that share this table in one call.
    evaluates_elementwise: ClassVar[bool] = True

    membrane: ClampedMembrane
    head_radius_m: float
    p_min_pa: float
    p_max_pa: float
    u_min: float
    _h: interpolate.CubicSpline = field(repr=False)
    _touch: interpolate.CubicSpline = field(repr=False)
    _force: interpolate.RectBivariateSpline = field(repr=False)
    _crad: interpolate.RectBivariateSpline = field(repr=False)
    _vol: interpolate.RectBivariateSpline = field(repr=False)
    _lam: interpolate.RectBivariateSpline = field(repr=False)
    _xc: interpolate.RectBivariateSpline = field(repr=False)
    grid: dict[str, FloatArray] = field(repr=False, default_factory=dict)
    equilibrium_rel_error: float = math.nan

    @classmethod
    def build(
        cls,
        energy: StrainEnergy,
        radius_m: float,
        thickness_m: float,
        ring_c4_pa: float = DEFAULT_RING_C4_PA,
        *,
        pressure_range_pa: tuple[float, float] = DEFAULT_PRESSURE_RANGE_PA,
        head_radius_m: float = math.inf,
        ring_core_fraction: float = DEFAULT_RING_CORE_FRACTION,
        n_pressure: int = 24,
        n_contact: int = 26,
        contact_fraction_max: float = 0.95,
        n_standoff: int = 48,
        store: TableStore | None = None,
    ) -> TabulatedActuator:
        """Solve the membrane on a grid and fit the splines (a few seconds), or load the solved
        grid from ``store`` (:mod:`.table_cache`) when it holds this table.

        Parameters
        ----------
        energy
            Matrix strain energy (its own fibre term is replaced by the rings).
        radius_m, thickness_m
            Disc radius and thickness (m).
        ring_c4_pa
            Hoop-ring stiffness ``C4`` (Pa); 0 = unreinforced.
        pressure_range_pa
            ``(P_min, P_max)`` tabulated (Pa gauge). ``P_max`` must lie below the limit point.
        head_radius_m
            Local head radius (``inf`` = plane).
        n_pressure, n_contact, n_standoff
            Grid sizes: pressures (geometric), patch fractions solved, standoff ratios resampled.
        contact_fraction_max
            Deepest indentation solved (patch reference radius over ``a``).
        store
            Where solved grids are kept (``None``: always solve). A stored grid gives a table
            that evaluates bit-identically to a freshly solved one.

        Raises
        ------
        ActuatorDomainError
            The IAB snaps through below ``P_max`` or cannot reach it.
        """
        p_lo, p_hi = (float(v) for v in pressure_range_pa)
        if not (0.0 < p_lo < p_hi):
            raise ActuatorDomainError(
                f"pressure range must satisfy 0 < min < max (got {p_lo:g}, {p_hi:g} Pa)"
            )
        mem = ClampedMembrane(
            energy.with_fibre(ring_c4_pa, math.pi / 2),
            radius_m,
            thickness_m,
            ring_core_fraction=ring_core_fraction,
        )
        key = table_key(
            {
                "energy": _energy_key(mem.energy),
                "radius_m": float(radius_m),
                "thickness_m": float(thickness_m),
                "pressure_range_pa": (p_lo, p_hi),
                "head_radius_m": float(head_radius_m),
                "ring_core_fraction": float(ring_core_fraction),
                "grid": (n_pressure, n_contact, float(contact_fraction_max), n_standoff),
            }
        )
        arrays = store.load(key) if store is not None else None
        if arrays is None or not _complete(arrays):
            with build_lock(store, key):
                # another process may have solved it while this one waited for the lock
                arrays = store.load(key) if store is not None else None
                if arrays is None or not _complete(arrays):
                    arrays = _solve_table(
                        mem,
                        p_lo,
                        p_hi,
                        head_radius_m,
                        n_pressure,
                        n_contact,
                        contact_fraction_max,
                        n_standoff,
                    )
                    if store is not None:
                        store.save(key, arrays)
        return cls._from_arrays(mem, float(head_radius_m), arrays)

    @classmethod
    def _from_arrays(
        cls, mem: ClampedMembrane, head_radius_m: float, t: dict[str, np.ndarray]
    ) -> TabulatedActuator:
        """The splines of a solved grid (:func:`_solve_table`)."""
        lp, ug = t["log_pressure"], t["standoff_ratio"]

        def spl(v: FloatArray) -> interpolate.RectBivariateSpline:
            return interpolate.RectBivariateSpline(lp, ug, v, kx=3, ky=3)

        return cls(
            mem,
            head_radius_m,
            float(t["pressure_range_pa"][0]),
            float(t["pressure_range_pa"][1]),
            float(t["u_min"][0]),
            interpolate.CubicSpline(lp, t["log_apex_height"]),
            interpolate.CubicSpline(t["log_apex_height"], lp),
            spl(t["force"]),
            spl(t["contact_radius"]),
            spl(t["volume"]),
            spl(t["pole_stretch"]),
            spl(t["contact_fraction"]),
            grid={k[5:]: t[k] for k in _GRID_KEYS},
            equilibrium_rel_error=float(t["equilibrium_rel_error"][0]),
        )

    # ------------------------------------------------------------------ evaluation helpers
    def _prep(
        self, pressure_pa: ArrayIn, standoff_m: ArrayIn
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        p = np.asarray(pressure_pa, dtype=float)
        s = np.asarray(standoff_m, dtype=float)
        if p.shape != s.shape:  # (broadcast_arrays returns equal-shaped inputs as they are)
            p, s = np.broadcast_arrays(p, s)
        # The hot path (the control loop evaluates a few contacts ~1e5 times): four reductions
        # decide that everything is inside the domain (a NaN fails every comparison); anything
        # else takes the checks below, which raise the precise error in their order.
        if p.size and self.p_min_pa <= p.min() and p.max() <= self.p_max_pa:
            lp = np.log(p)
            h = np.exp(self._h(lp))  # finite and positive: u is finite where s is
            u = s / h
            if u.min() >= self.u_min and u.max() < math.inf:
                return p, s, lp, h, u
        _check_pressure(p, self.p_min_pa, self.p_max_pa)
        if not np.all(np.isfinite(s)):
            raise ActuatorDomainError("standoff must be finite")
        lp = np.log(p)
        h = np.exp(self._h(lp))
        u = s / h
        if np.any(u < self.u_min):
            k = np.argmax((u < self.u_min).ravel())
            raise ActuatorDomainError(
                f"standoff {float(s.flat[k]):.6g} m at {float(p.flat[k]):.6g} Pa is below the "
                f"table's deepest indentation ({self.u_min * float(h.flat[k]):.6g} m = "
                f"{self.u_min:.3f} x free apex height)"
            )
        return p, s, lp, h, u

    @cached_property
    def _force_scale_n(self) -> float:
        """The membrane's force scale ``mu H a`` (N), read once (the same float every time)."""
        return float(self.membrane.force_scale_n)

    def _ev(
        self,
        spline: interpolate.RectBivariateSpline,
        lp: FloatArray,
        u: FloatArray,
        dx: int = 0,
        dy: int = 0,
    ) -> FloatArray:
        return self._evs(spline, lp, u, ((dx, dy),))[0]

    def _evs(
        self,
        spline: interpolate.RectBivariateSpline,
        lp: FloatArray,
        u: FloatArray,
        orders: tuple[tuple[int, int], ...],
    ) -> list[FloatArray]:
        """The spline's derivatives of the given ``(dx, dy)`` orders where touching (``u < 1``),
        0 elsewhere; the mask and the gather done once for all of them."""
        inside = u < 1.0
        if u.size and inside.all():  # every contact touching (the usual case): no gather, scatter
            return [spline.ev(lp, u, dx=dx, dy=dy) for dx, dy in orders]
        outs = [np.zeros(u.shape) for _ in orders]
        if inside.any():
            li, ui = lp[inside], u[inside]
            for out, (dx, dy) in zip(outs, orders, strict=True):
                out[inside] = spline.ev(li, ui, dx=dx, dy=dy)
        return outs

    def _gain(
        self, p: FloatArray, lp: FloatArray, u: FloatArray, f_lp: FloatArray, f_u: FloatArray
    ) -> FloatArray:
        """``dF/dP`` from the force spline's derivatives ``F_lnP``, ``F_u``:
        ``F(ln P, u = s/h(P))``, ``dF/dP = (F_lnP − F_u u dln h/dln P) / P``."""
        out: FloatArray = (f_lp - f_u * u * self._h(lp, 1)) / p * self._force_scale_n
        return out

    # ------------------------------------------------------------------ the actuator interface
    def apex_height_m(self, pressure_pa: ArrayIn) -> FloatArray:
        """Free apex height ``h(P)`` (m); vectorised."""
        p = np.asarray(pressure_pa, dtype=float)
        _check_pressure(p, self.p_min_pa, self.p_max_pa)
        out: FloatArray = np.exp(self._h(np.log(p)))
        return out

    def touch_pressure_pa(self, standoff_m: ArrayIn) -> FloatArray:
        """Pressure (Pa) at which the free apex first reaches the standoff ``s``.

        ``nan`` where ``s`` is outside the heights reached within the tabulated pressure range
        (below ``h(p_min)`` or above ``h(p_max)``); vectorised.
        """
        s = np.asarray(standoff_m, dtype=float)
        hmin, hmax = (
            float(np.exp(self._h(math.log(self.p_min_pa)))),
            float(np.exp(self._h(math.log(self.p_max_pa)))),
        )
        ok = (s >= hmin) & (s <= hmax)
        out = np.full(s.shape, np.nan)
        if np.any(ok):
            lp = self._touch(np.log(s[ok]))
            # polish the inverse spline against the forward one (two Newton steps)
            for _ in range(2):
                f = self._h(lp) - np.log(s[ok])
                lp = lp - f / self._h(lp, 1)
            out[ok] = np.exp(lp)
        return out

    def normal_force_n(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """Normal force on the head (N), 0 before touching; broadcast over both inputs."""
        _p, _s, lp, _h, u = self._prep(pressure_pa, standoff_m)
        return self._ev(self._force, lp, u) * self._force_scale_n

    def contact_radius_m(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """Deformed contact-patch radius ``c`` (m), 0 before touching."""
        _p, _s, lp, _h, u = self._prep(pressure_pa, standoff_m)
        return np.maximum(self._ev(self._crad, lp, u), 0.0) * self.membrane.radius_m

    def volume_m3(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """Enclosed volume (m^3) at the pressure and standoff (free volume when not touching)."""
        _p, _s, lp, _h, u = self._prep(pressure_pa, standoff_m)
        out = self._ev(self._vol, lp, np.minimum(u, 1.0 - 1e-12)) * self.membrane.radius_m**3
        return out

    def gas_volume(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> GasVolume:
        """Enclosed gas volume and its pressure derivative at fixed standoff (tabulated).

        Parameters
        ----------
        pressure_pa, standoff_m : array_like
            Broadcast together; the standoff may exceed the free apex height (then the volume is
            the free volume ``V(P)``).

        Returns
        -------
        GasVolume
            ``volume_m3`` and ``dvolume_dpressure_m3_per_pa`` (m^3/Pa) of the broadcast shape.

        Notes
        -----
        With the table's variables ``V(ln P, u)``, ``u = s / h(P)``: in contact
        ``dV/dP = (V_lnP - V_u u dln h/dln P) / P``; free (``u >= 1``, the ``u = 1`` column)
        ``dV/dP = V_lnP / P``. Same interface as :meth:`ClampedMembrane.gas_volume`.
        """
        p, s, lp, _h, u = self._prep(pressure_pa, standoff_m)
        a3 = self.membrane.radius_m**3
        inside = u < 1.0
        uc = np.minimum(u, 1.0 - 1e-12)
        v = self._vol.ev(lp, uc) * a3
        v_lp = self._vol.ev(lp, uc, dx=1) * a3
        v_u = np.where(inside, self._vol.ev(lp, uc, dy=1), 0.0) * a3
        dv = (v_lp - v_u * u * self._h(lp, 1)) / p
        return GasVolume(p, s, np.asarray(v), np.asarray(dv), inside)

    def normal_stiffness_n_per_m(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """``k_n = -dF_n/ds`` at fixed pressure (N/m), 0 before touching."""
        _p, _s, lp, h, u = self._prep(pressure_pa, standoff_m)
        return -self._ev(self._force, lp, u, dy=1) / h * self._force_scale_n

    def force_gain_n_per_pa(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """``dF_n/dP`` at fixed standoff (N/Pa), 0 before touching."""
        p, _s, lp, _h, u = self._prep(pressure_pa, standoff_m)
        f_lp, f_u = self._evs(self._force, lp, u, ((1, 0), (0, 1)))
        return self._gain(p, lp, u, f_lp, f_u)

    def force_stiffness_gain(
        self, pressure_pa: ArrayIn, standoff_m: ArrayIn
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`normal_force_n`, :meth:`normal_stiffness_n_per_m` and
        :meth:`force_gain_n_per_pa` at once, bit for bit the three calls' values.

        One domain check and apex-height spline for the three, and the ``∂F/∂u`` spline shared
        by the stiffness and the gain (the schedule QP's linearisation needs all three at the
        same states every step).

        Returns
        -------
        force_n, stiffness_n_per_m, gain_n_per_pa : arrays of the broadcast shape
        """
        p, _s, lp, h, u = self._prep(pressure_pa, standoff_m)
        f, f_u, f_lp = self._evs(self._force, lp, u, ((0, 0), (0, 1), (1, 0)))
        fs = self._force_scale_n
        # the three methods' expressions, operation for operation
        return f * fs, -f_u / h * fs, self._gain(p, lp, u, f_lp, f_u)

    def contact_state(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> ContactState:
        """All tabulated quantities at once (pole stretch and patch fraction interpolated)."""
        p, s, lp, _h, u = self._prep(pressure_pa, standoff_m)
        fs, a = self.membrane.force_scale_n, self.membrane.radius_m
        inside = u < 1.0
        lam = np.where(inside, self._ev(self._lam, lp, u), 0.0)
        free = ~inside
        if np.any(free):
            lam[free] = np.nan  # free states: solve with ClampedMembrane.free_state if needed
        f = self._ev(self._force, lp, u) * fs
        return ContactState(
            p,
            s,
            f,
            np.maximum(self._ev(self._crad, lp, u), 0.0) * a,
            lam,
            np.maximum(self._ev(self._xc, lp, u), 0.0),
            f,
            self._ev(self._vol, lp, np.minimum(u, 1 - 1e-12)) * a**3,
            inside,
        )


#: Keys of the stored grid that :attr:`TabulatedActuator.grid` exposes (without ``grid_``).
_GRID_KEYS = (
    "grid_pressure_pa",
    "grid_standoff_ratio",
    "grid_apex_height_m",
    "grid_solved_standoff_m",
    "grid_solved_force_n",
    "grid_solved_rim_force_n",
    "grid_contact_fraction",
)
_TABLE_KEYS = (
    "pressure_range_pa",
    "u_min",
    "log_pressure",
    "standoff_ratio",
    "log_apex_height",
    "force",
    "contact_radius",
    "volume",
    "pole_stretch",
    "contact_fraction",
    "equilibrium_rel_error",
    *_GRID_KEYS,
)


def _complete(arrays: dict[str, np.ndarray]) -> bool:
    return all(k in arrays for k in _TABLE_KEYS)


def _energy_key(energy: StrainEnergy) -> tuple[object, ...]:
    return (
        energy.model,
        energy.c1_terms,
        energy.c2_terms,
        energy.ogden_mu,
        energy.ogden_alpha,
        energy.c4_pa,
        energy.fibre_angle_rad,
    )


def _solve_table(
    mem: ClampedMembrane,
    p_lo: float,
    p_hi: float,
    head_radius_m: float,
    n_pressure: int,
    n_contact: int,
    contact_fraction_max: float,
    n_standoff: int,
) -> dict[str, np.ndarray]:
    """Solve the contact problem on the grid and resample it on the standoff-ratio grid; the
    arrays (dimensionless fields) from which :meth:`TabulatedActuator._from_arrays` fits the
    splines."""
    radius_m = mem.radius_m
    b = _TableBuilder(mem, p_lo, p_hi, head_radius_m, n_pressure, n_contact, contact_fraction_max)
    t = b.solve()
    u = t["s"] / b.h[:, None]
    # Deep indentations where the force stops growing (the pressed patch's hoop stretch
    # collapses; a real membrane would wrinkle there) are outside the model: each row is
    # used up to its force maximum and the table's u_min is the shallowest such end.
    ends = []
    for i in range(u.shape[0]):
        f = t["force"][i]
        j = int(np.argmax(f))
        if np.any(np.diff(u[i, : j + 1]) >= 0.0):
            raise SolverError(
                "standoff is not monotone in the contact patch size; the "
                "table cannot be built for this IAB"
            )
        ends.append(j)
    if min(ends) < 4:
        raise SolverError(
            "the contact force stops growing right after touch; the table "
            "cannot be built for this IAB"
        )
    # a head below the base plane (s <= 0) is unphysical even where a sphere could reach it
    u_min = max(float(max(u[i, j] for i, j in enumerate(ends))), 0.02)
    # Chebyshev-spaced: dense at first touch (u = 1) and at the deepest indentation
    ug = u_min + (1.0 - u_min) * 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, n_standoff)))
    # resample each pressure row from the solved patch sizes onto the common u grid
    fields = {k: np.empty((b.p.size, ug.size)) for k in ("force", "crad", "vol", "lam", "x")}
    for i in range(b.p.size):
        j = ends[i] + 1
        ui = u[i, :j][::-1]
        for k, row in fields.items():
            row[i] = interpolate.CubicSpline(ui, np.asarray(t[k])[i, :j][::-1])(ug)
    fs = mem.force_scale_n
    return {
        "pressure_range_pa": np.array([p_lo, p_hi]),
        "u_min": np.array([u_min]),
        "log_pressure": np.log(b.p),
        "standoff_ratio": ug,
        "log_apex_height": np.log(b.h),
        "force": fields["force"] / fs,
        "contact_radius": fields["crad"] / radius_m,
        "volume": fields["vol"] / radius_m**3,
        "pole_stretch": fields["lam"],
        "contact_fraction": fields["x"],
        "equilibrium_rel_error": np.array(
            [np.max(np.abs(t["rim"] - t["force"]) / (b.p[:, None] * math.pi * radius_m**2))]
        ),
        "grid_pressure_pa": b.p,
        "grid_standoff_ratio": ug,
        "grid_apex_height_m": b.h,
        "grid_solved_standoff_m": t["s"],
        "grid_solved_force_n": t["force"],
        "grid_solved_rim_force_n": t["rim"],
        "grid_contact_fraction": b.x,
    }


@lru_cache(maxsize=64)
def tabulated_actuator(
    energy: StrainEnergy,
    radius_m: float,
    thickness_m: float,
    ring_c4_pa: float = DEFAULT_RING_C4_PA,
    pressure_range_pa: tuple[float, float] = DEFAULT_PRESSURE_RANGE_PA,
    head_radius_m: float = math.inf,
) -> TabulatedActuator:
    """Cached :meth:`TabulatedActuator.build` (one table per IAB type and head radius): in
    memory for the process, and in the store the boundary installed
    (:func:`.table_cache.active_store`; on disk across runs for the CLI, :mod:`iabcli.cache`)."""
    return TabulatedActuator.build(
        energy,
        radius_m,
        thickness_m,
        ring_c4_pa,
        pressure_range_pa=(float(pressure_range_pa[0]), float(pressure_range_pa[1])),
        head_radius_m=head_radius_m,
        store=active_store(),
    )


@dataclass(frozen=True)
class MembraneActuator:
    """Full actuator model: every evaluation solves the membrane contact problem.

    Contact states come from :meth:`ClampedMembrane.contact_state` (collocation, continuation in
    the patch size from the free state, then a secant iteration to the standoff) on a mesh 1.5 times
    as fine as the table's. Derivatives are central differences of solved states (relative
    step ``1e-4`` in ``P`` and ``s``).
    """

    energy: StrainEnergy
    radius_m: float
    thickness_m: float
    ring_c4_pa: float = DEFAULT_RING_C4_PA
    head_radius_m: float = math.inf
    ring_core_fraction: float = DEFAULT_RING_CORE_FRACTION
    n_log: int = 60
    n_lin: int = 240

    @cached_property
    def membrane(self) -> ClampedMembrane:
        return ClampedMembrane(
            self.energy.with_fibre(self.ring_c4_pa, math.pi / 2),
            self.radius_m,
            self.thickness_m,
            ring_core_fraction=self.ring_core_fraction,
            n_log=self.n_log,
            n_lin=self.n_lin,
        )

    def free_apex_height_m(self, pressure_pa: ArrayIn) -> FloatArray:
        """Free apex height (m) at each pressure (exact solve)."""
        return self.membrane.free_state(pressure_pa=pressure_pa).apex_height_m

    def touch_pressure_pa(self, standoff_m: ArrayIn) -> FloatArray:
        """Pressure (Pa) at which the free apex height equals ``s`` (exact solve)."""
        return self.membrane.free_state(apex_height_m=standoff_m).pressure_pa

    def solve(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> ContactState:
        """Solve contact states for broadcast arrays of pressure and standoff."""
        p, s = np.broadcast_arrays(
            np.asarray(pressure_pa, dtype=float), np.asarray(standoff_m, dtype=float)
        )
        try:
            return self.membrane.contact_state(p, s, self.head_radius_m)
        except InflationDomainError as exc:
            raise ActuatorDomainError(str(exc)) from None

    def normal_force_n(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """Normal force (N), exact solve."""
        return self.solve(pressure_pa, standoff_m).normal_force_n

    def contact_radius_m(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """Contact patch radius (m), exact solve."""
        return self.solve(pressure_pa, standoff_m).contact_radius_m

    def force_gain_n_per_pa(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """``dF/dP`` (N/Pa) by a central difference of exact solves (one batch)."""
        p, s = np.broadcast_arrays(np.asarray(pressure_pa, float), np.asarray(standoff_m, float))
        d = 1e-4 * p
        f = self.normal_force_n(np.stack([p + d, p - d]), np.stack([s, s]))
        out: FloatArray = (f[0] - f[1]) / (2.0 * d)
        return out

    def normal_stiffness_n_per_m(self, pressure_pa: ArrayIn, standoff_m: ArrayIn) -> FloatArray:
        """``-dF/ds`` (N/m) by a central difference of exact solves (one batch)."""
        p, s = np.broadcast_arrays(np.asarray(pressure_pa, float), np.asarray(standoff_m, float))
        d = 1e-4 * np.maximum(s, 1e-4)
        f = self.normal_force_n(np.stack([p, p]), np.stack([s + d, s - d]))
        out: FloatArray = -(f[0] - f[1]) / (2.0 * d)
        return out
