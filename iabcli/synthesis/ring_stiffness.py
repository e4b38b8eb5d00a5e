"""Ring stiffness as a size-synthesis variable: actuator tables at several ``C4/μ``, interpolated.

The fabric rings add the term ``C4 (I4 − 1)²`` of the paper's eq. 3 to the membrane's strain
energy. Membrane similarity (:mod:`.size_synthesis`) maps one table to every disc radius and
thickness, but not to another ``C4/μ``: that ratio changes the inflated shape. So size synthesis
over the ring stiffness uses a :class:`RingFamily` — tables of one material at one reference
size at a few ring stiffnesses ``C4_0 < C4_1 < …`` (log-spaced) — and interpolates between the
two that bracket ``C4`` (:class:`RingInterpolatedActuator`), linearly in ``log C4``.

The interpolation is done in the tables' own coordinates, at the same standoff *ratio*
``u = s / h(P)`` rather than the same standoff: the free apex height ``h`` itself depends on
``C4`` (softer rings let the dome rise higher), and interpolating at a fixed standoff would mix
a touching and a non-touching dome near first touch. With ``w = (ln C4 − ln C4_j)/(ln C4_{j+1}
− ln C4_j)``:

    ln h(P) = (1 − w) ln h_j(P) + w ln h_{j+1}(P),
    F(P, s) = (1 − w) F_j(P, u h_j) + w F_{j+1}(P, u h_{j+1}),   u = s/h(P),

and the same for the contact radius; the gain ``∂F/∂P`` and stiffness ``−∂F/∂s`` are the exact
derivatives of this ``F`` (chain rule through ``u``, with ``d ln h_j/dP`` by a central difference
of the apex-height spline). At a node (``w = 0``) it is that node's table exactly. Its accuracy
against a table solved directly at an intermediate ``C4`` is tested
(tests/test_synthesis_ring_stiffness.py) and stated in docs/synthesis.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["PressureBandedActuator", "RingFamily", "RingInterpolatedActuator"]


@dataclass(frozen=True)
class PressureBandedActuator:
    """Tables of one IAB over adjoining pressure bands: ``tables[i]`` serves pressures in
    ``[splits[i-1], splits[i])`` (the first from its own minimum, the last to its maximum).

    A table has one deepest indentation ratio ``s/h`` for all its pressures, set by its most
    restrictive row: the rows of a few kPa (a barely inflated dome) and those close to
    ballooning (a dome whose contact force stops growing early) would otherwise forbid the
    standoffs the working range needs. Each band keeps its own. All tables solve the same
    membrane, so they agree at a split to the tables' accuracy.
    """

    tables: tuple[Any, ...]
    splits: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.splits) != len(self.tables) - 1 or list(self.splits) != sorted(self.splits):
            raise ValueError("one ascending split between neighbouring tables")

    @property
    def p_min_pa(self) -> float:
        return float(self.tables[0].p_min_pa)

    @property
    def p_max_pa(self) -> float:
        return float(self.tables[-1].p_max_pa)

    def _call(self, method: str, pressure_pa: Any, *rest: Any) -> np.ndarray:
        arrays = np.broadcast_arrays(
            np.asarray(pressure_pa, float), *(np.asarray(r, float) for r in rest)
        )
        band = np.searchsorted(np.asarray(self.splits, float), arrays[0], side="right")
        out = np.empty(arrays[0].shape)
        for i, table in enumerate(self.tables):
            mask = band == i
            if np.any(mask):
                out[mask] = getattr(table, method)(*(a[mask] for a in arrays))
        return out

    def apex_height_m(self, pressure_pa: Any) -> np.ndarray:
        return self._call("apex_height_m", pressure_pa)

    def normal_force_n(self, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        return self._call("normal_force_n", pressure_pa, standoff_m)

    def force_gain_n_per_pa(self, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        return self._call("force_gain_n_per_pa", pressure_pa, standoff_m)

    def normal_stiffness_n_per_m(self, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        return self._call("normal_stiffness_n_per_m", pressure_pa, standoff_m)

    def contact_radius_m(self, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        return self._call("contact_radius_m", pressure_pa, standoff_m)


@dataclass(frozen=True)
class RingInterpolatedActuator:
    """The actuator at ring stiffness ``c4_pa`` between two tables ``lower`` (at ``c4_lo_pa``) and
    ``upper`` (at ``c4_hi_pa``) of the same material and size (module docs). Vectorised in
    ``(pressure_pa, standoff_m)`` like the tables; a point outside either table's domain raises
    its ``ValueError``."""

    lower: Any
    upper: Any
    c4_lo_pa: float
    c4_hi_pa: float
    c4_pa: float

    @property
    def weight(self) -> float:
        """``w`` of the upper table (0 at ``c4_lo_pa``, 1 at ``c4_hi_pa``)."""
        return math.log(self.c4_pa / self.c4_lo_pa) / math.log(self.c4_hi_pa / self.c4_lo_pa)

    def apex_height_m(self, pressure_pa: Any) -> np.ndarray:
        """Interpolated free apex height ``h(P)`` [m]."""
        w = self.weight
        return np.exp(
            (1 - w) * np.log(self.lower.apex_height_m(pressure_pa))
            + w * np.log(self.upper.apex_height_m(pressure_pa))
        )

    def _parts(self, p: Any, s: Any):
        p, s = np.broadcast_arrays(np.asarray(p, float), np.asarray(s, float))
        w = self.weight
        h_lo, h_hi = self.lower.apex_height_m(p), self.upper.apex_height_m(p)
        h = np.exp((1 - w) * np.log(h_lo) + w * np.log(h_hi))
        # standoffs at the same ratio u = s/h in each table
        return p, w, s * (h_lo / h), s * (h_hi / h), h_lo / h, h_hi / h

    def normal_force_n(self, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        p, w, s_lo, s_hi, _, _ = self._parts(pressure_pa, standoff_m)
        return (1 - w) * self.lower.normal_force_n(p, s_lo) + w * self.upper.normal_force_n(p, s_hi)

    def contact_radius_m(self, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        p, w, s_lo, s_hi, _, _ = self._parts(pressure_pa, standoff_m)
        return (1 - w) * self.lower.contact_radius_m(p, s_lo) + w * self.upper.contact_radius_m(
            p, s_hi
        )

    def normal_stiffness_n_per_m(self, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        # −∂F/∂s = Σ weight · k_j(P, s_j) · ∂s_j/∂s, with ∂s_j/∂s = h_j/h
        p, w, s_lo, s_hi, r_lo, r_hi = self._parts(pressure_pa, standoff_m)
        return (1 - w) * r_lo * self.lower.normal_stiffness_n_per_m(
            p, s_lo
        ) + w * r_hi * self.upper.normal_stiffness_n_per_m(p, s_hi)

    def force_gain_n_per_pa(self, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        # ∂F/∂P|_s = Σ weight · (g_j − k_j ∂s_j/∂P), s_j = s h_j/h, so
        # ∂s_j/∂P = s_j (d ln h_j/dP − d ln h/dP) and d ln h/dP = (1−w) d ln h_lo + w d ln h_hi
        p, w, s_lo, s_hi, _, _ = self._parts(pressure_pa, standoff_m)
        dl_lo, dl_hi = self._dlogh(self.lower, p), self._dlogh(self.upper, p)
        dl = (1 - w) * dl_lo + w * dl_hi
        lo = self.lower.force_gain_n_per_pa(p, s_lo) - self.lower.normal_stiffness_n_per_m(
            p, s_lo
        ) * (s_lo * (dl_lo - dl))
        hi = self.upper.force_gain_n_per_pa(p, s_hi) - self.upper.normal_stiffness_n_per_m(
            p, s_hi
        ) * (s_hi * (dl_hi - dl))
        return (1 - w) * lo + w * hi

    @staticmethod
    def _dlogh(table: Any, p: np.ndarray) -> np.ndarray:
        """``d ln h/dP`` of a table by a central difference (relative step 1e-5, inside its
        pressure range)."""
        d = 1e-5 * p
        up = np.minimum(p + d, table.p_max_pa)
        dn = np.maximum(p - d, table.p_min_pa)
        return (np.log(table.apex_height_m(up)) - np.log(table.apex_height_m(dn))) / (up - dn)


@dataclass(frozen=True)
class RingFamily:
    """Actuator tables of one material at one reference size at several ring stiffnesses.

    Attributes
    ----------
    c4_pa : tuple of float
        Ring stiffnesses of the tables [Pa], ascending.
    tables : tuple
        One actuator model per ``c4_pa`` (a :class:`~iabcli.mechanics.actuator.TabulatedActuator`
        or anything with its methods and ``apex_height_m``, ``p_min_pa``, ``p_max_pa``).
    radius_m, thickness_m : float
        The tables' disc radius and wall thickness [m] (the similarity reference).
    """

    c4_pa: tuple[float, ...]
    tables: tuple[Any, ...]
    radius_m: float
    thickness_m: float

    def __post_init__(self) -> None:
        c4 = np.asarray(self.c4_pa, float)
        if c4.size < 1 or c4.size != len(self.tables):
            raise ValueError("one table per ring stiffness, at least one")
        if np.any(c4 <= 0) or np.any(np.diff(c4) <= 0):
            raise ValueError(f"ring stiffnesses must be positive and ascending, got {self.c4_pa}")

    @property
    def c4_range_pa(self) -> tuple[float, float]:
        return float(self.c4_pa[0]), float(self.c4_pa[-1])

    def at(self, c4_pa: float) -> Any:
        """The reference-size actuator at ring stiffness ``c4_pa`` (a node's table itself, else
        the interpolation between the bracketing nodes).

        Raises
        ------
        ValueError
            ``c4_pa`` outside the tabulated range (no extrapolation).
        """
        c4 = float(c4_pa)
        nodes = self.c4_pa
        lo, hi = nodes[0], nodes[-1]
        if not (lo * (1 - 1e-9) <= c4 <= hi * (1 + 1e-9)):
            raise ValueError(
                f"ring stiffness {c4:.6g} Pa outside the tables [{lo:.6g}, {hi:.6g}] Pa"
            )
        for j, node in enumerate(nodes):
            if abs(c4 - node) <= 1e-9 * node:
                return self.tables[j]
        j = int(np.searchsorted(nodes, c4)) - 1
        return RingInterpolatedActuator(
            self.tables[j], self.tables[j + 1], float(nodes[j]), float(nodes[j + 1]), c4
        )

    def actuator(self, radius_m: float, thickness_m: float, c4_pa: float) -> Any:
        """The actuator of disc radius, thickness and ring stiffness (similarity scaling of
        :meth:`at`)."""
        from .size_synthesis import ScaledActuator

        return ScaledActuator(
            self.at(c4_pa), self.radius_m, self.thickness_m, float(radius_m), float(thickness_m)
        )
