"""Actuator-model protocol used by the grasp analysis, and a smooth analytic reference model.

The grasp core needs, per IAB and at pressure ``P`` [Pa] and standoff ``s`` [m] (distance from
the IAB mount to the head along its axis), the normal contact force and its derivatives. Any
object with the four vectorised methods of :class:`ActuatorModel` serves (the tabulated membrane
model of :mod:`iabcli.mechanics.actuator` does). A model may add ``force_stiffness_gain``, the
force, stiffness and gain at once with the three methods' values (:func:`force_stiffness_gain`
calls it where it exists: the control core's linearisation needs all three at the same states).

:class:`AnalyticDomeActuator` is a closed-form stand-in used by tests and benchmarks when the
membrane model is not wanted: the patch area grows smoothly with the overlap between the free
dome's apex height and the standoff, and the frictionless membrane carries ``F_n = P · area``
(docs/architecture.md, "Modelling decisions": membrane).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class ActuatorModel(Protocol):
    """What the grasp analysis needs from one IAB's force model (all vectorised in P and s)."""

    def normal_force_n(self, pressure_pa: Any, standoff_m: Any) -> Any: ...

    def force_gain_n_per_pa(self, pressure_pa: Any, standoff_m: Any) -> Any: ...

    def normal_stiffness_n_per_m(self, pressure_pa: Any, standoff_m: Any) -> Any: ...

    def contact_radius_m(self, pressure_pa: Any, standoff_m: Any) -> Any: ...


def force_stiffness_gain(
    model: ActuatorModel, pressure_pa: Any, standoff_m: Any
) -> tuple[Any, Any, Any]:
    """``(F, k_n, ∂F/∂P)`` of one model at the same states: the model's own combined
    evaluation (``force_stiffness_gain``, which shares the work of the three and gives their
    values bit for bit) where it has one, else its three methods.

    Parameters
    ----------
    model : ActuatorModel
    pressure_pa, standoff_m : array_like, broadcast together [Pa], [m]

    Returns
    -------
    force_n, stiffness_n_per_m, gain_n_per_pa : :meth:`ActuatorModel.normal_force_n`,
        :meth:`~ActuatorModel.normal_stiffness_n_per_m`, :meth:`~ActuatorModel.force_gain_n_per_pa`
    """
    combined = getattr(model, "force_stiffness_gain", None)
    if combined is not None:
        out: tuple[Any, Any, Any] = combined(pressure_pa, standoff_m)
        return out
    return (
        model.normal_force_n(pressure_pa, standoff_m),
        model.normal_stiffness_n_per_m(pressure_pa, standoff_m),
        model.force_gain_n_per_pa(pressure_pa, standoff_m),
    )


def _shared_calls(actuators: Sequence[ActuatorModel]) -> list[tuple[ActuatorModel, list[int]]]:
    """The contacts grouped by model, for models that evaluate element by element.

    A model whose class sets ``evaluates_elementwise`` (every output element depends only on the
    same input element: the tabulated membrane, the analytic dome) serves all its contacts in
    one vectorised call, with the values of the per-contact calls. Tabulated models are grouped
    by object (one table per IAB type), frozen closed-form models by value; any other model
    (e.g. one that iterates over its whole input) is called per contact.
    """
    groups: dict[object, tuple[ActuatorModel, list[int]]] = {}
    for i, a in enumerate(actuators):
        key: object = ("contact", i)
        if getattr(type(a), "evaluates_elementwise", False):
            key = shared_model_key(a)
        groups.setdefault(key, (a, []))[1].append(i)
    return list(groups.values())


def shared_model_key(model: object) -> object:
    """The key under which IABs share one vectorised call of their model: a frozen closed-form
    model (a few floats) by value, so that equal models built per site are one call; any other
    model (a table) by object."""
    return ("value", model) if isinstance(model, AnalyticDomeActuator) else ("object", id(model))


def _each(
    actuators: Sequence[ActuatorModel], method: str, pressure_pa: ArrayLike, standoff_m: ArrayLike
) -> FloatArray:
    p, s = np.broadcast_arrays(np.asarray(pressure_pa, float), np.asarray(standoff_m, float))
    if p.shape[-1:] != (len(actuators),):
        raise ValueError(f"expected a last axis of {len(actuators)} contacts, got shape {p.shape}")
    groups = _shared_calls(actuators)
    if len(groups) < len(actuators):
        out = np.empty(p.shape)
        try:
            for a, members in groups:
                j = np.asarray(members)
                val = np.asarray(getattr(a, method)(p[..., j], s[..., j]), float)
                out[..., j] = np.broadcast_to(val, (*p.shape[:-1], j.size))
            return out
        except ValueError:
            pass  # outside a model's domain: the per-contact calls below raise the same error
    cols = [
        np.broadcast_to(np.asarray(getattr(a, method)(p[..., i], s[..., i]), float), p.shape[:-1])
        for i, a in enumerate(actuators)
    ]
    return np.stack(cols, axis=-1)


def normal_forces_n(
    actuators: Sequence[ActuatorModel], pressure_pa: ArrayLike, standoff_m: ArrayLike
) -> FloatArray:
    """Normal contact force ``F_i(P_i, s_i)`` of every contact.

    Parameters
    ----------
    actuators : sequence of n ActuatorModel
    pressure_pa, standoff_m : (..., n) arrays
        Gauge pressures [Pa] and standoffs [m] (broadcast together; the last axis is the contact).

    Returns
    -------
    (..., n) array, N
    """
    return _each(actuators, "normal_force_n", pressure_pa, standoff_m)


def force_gains_n_per_pa(
    actuators: Sequence[ActuatorModel], pressure_pa: ArrayLike, standoff_m: ArrayLike
) -> FloatArray:
    """``∂F_i/∂P_i`` of every contact, (..., n) in N/Pa (arguments as :func:`normal_forces_n`)."""
    return _each(actuators, "force_gain_n_per_pa", pressure_pa, standoff_m)


def normal_stiffnesses_n_per_m(
    actuators: Sequence[ActuatorModel], pressure_pa: ArrayLike, standoff_m: ArrayLike
) -> FloatArray:
    """``−∂F_i/∂s_i`` of every contact, (..., n) in N/m (arguments as :func:`normal_forces_n`)."""
    return _each(actuators, "normal_stiffness_n_per_m", pressure_pa, standoff_m)


def contact_radii_m(
    actuators: Sequence[ActuatorModel], pressure_pa: ArrayLike, standoff_m: ArrayLike
) -> FloatArray:
    """Contact patch radius of every contact, (..., n) in m (arguments as :func:`normal_forces_n`)."""
    return _each(actuators, "contact_radius_m", pressure_pa, standoff_m)


_TYPED = {
    "normal_force_n": normal_forces_n,
    "force_gain_n_per_pa": force_gains_n_per_pa,
    "normal_stiffness_n_per_m": normal_stiffnesses_n_per_m,
    "contact_radius_m": contact_radii_m,
}


def evaluate(
    actuators: Sequence[ActuatorModel], method: str, pressure_pa: ArrayLike, standoff_m: ArrayLike
) -> FloatArray:
    """Deprecated: call :func:`normal_forces_n`, :func:`force_gains_n_per_pa`,
    :func:`normal_stiffnesses_n_per_m` or :func:`contact_radii_m` instead."""
    warnings.warn(
        "grasp.actuators.evaluate(actuators, method, ...) is deprecated; use the typed "
        "functions (normal_forces_n, force_gains_n_per_pa, ...)",
        DeprecationWarning,
        stacklevel=2,
    )
    return _TYPED[method](actuators, pressure_pa, standoff_m)


def _softplus(x: FloatArray) -> FloatArray:
    return np.logaddexp(0.0, x)


def _sigmoid(x: FloatArray) -> FloatArray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


@dataclass(frozen=True)
class AnalyticDomeActuator:
    """Closed-form IAB contact model (smooth, monotone in P, decreasing in s).

    ``h(P) = h_max (1 − exp(−P/P_h))`` is the free apex height, ``x = (h(P) − s)/δ_c`` the
    overlap in units of ``δ_c``, ``φ(x) = sp(x)/(1 + sp(x))`` (``sp`` = softplus) the fraction of
    the disc in contact, area ``A = π a² φ``, ``F_n = P A``, ``c = √(A/π)``.

    Parameters
    ----------
    disc_radius_m : float
        ``a``.
    max_height_m : float
        ``h_max``.
    height_pressure_pa : float
        ``P_h``.
    overlap_scale_m : float
        ``δ_c``.
    """

    disc_radius_m: float = 0.0275
    max_height_m: float = 0.03
    height_pressure_pa: float = 40e3
    overlap_scale_m: float = 0.004
    #: closed forms, element by element: contacts sharing an equal model are one call
    evaluates_elementwise: ClassVar[bool] = True

    @property
    def _area0_m2(self) -> float:
        """The disc's area ``π a²``."""
        return np.pi * self.disc_radius_m**2

    def _force_parts(
        self, p: Any, s: Any
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(P, exp(−P/P_h), x, sp(x), φ)``: what the force needs (the hold bisections call the
        force alone tens of times a layout)."""
        p = np.asarray(p, dtype=float)
        s = np.asarray(s, dtype=float)
        e = np.exp(-p / self.height_pressure_pa)
        x = (self.max_height_m * (1.0 - e) - s) / self.overlap_scale_m
        sp = _softplus(x)
        return p, e, x, sp, sp / (1.0 + sp)

    def _parts(self, p: Any, s: Any) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(P, dh/dP, φ, dφ/dx)``: :meth:`_force_parts` and the derivatives."""
        p, e, x, sp, phi = self._force_parts(p, s)
        dh = self.max_height_m * e / self.height_pressure_pa
        dphi = _sigmoid(x) / (1.0 + sp) ** 2
        return p, dh, phi, dphi

    def _force(self, p: FloatArray, phi: FloatArray) -> FloatArray:
        """``F_n = P π a² φ``."""
        out: FloatArray = p * self._area0_m2 * phi
        return out

    def _stiffness(self, p: FloatArray, dphi: FloatArray) -> FloatArray:
        """``k_n = −∂F_n/∂s = P π a² φ'(x) / δ_c``."""
        out: FloatArray = p * self._area0_m2 * dphi / self.overlap_scale_m
        return out

    def _gain(self, p: FloatArray, dh: FloatArray, phi: FloatArray, dphi: FloatArray) -> FloatArray:
        """``∂F_n/∂P = π a² φ + P π a² φ'(x) h'(P) / δ_c``."""
        a0 = self._area0_m2
        out: FloatArray = a0 * phi + p * a0 * dphi * dh / self.overlap_scale_m
        return out

    def normal_force_n(self, pressure_pa: Any, standoff_m: Any) -> FloatArray:
        p, _, _, _, phi = self._force_parts(pressure_pa, standoff_m)
        return self._force(p, phi)

    def force_gain_n_per_pa(self, pressure_pa: Any, standoff_m: Any) -> FloatArray:
        return self._gain(*self._parts(pressure_pa, standoff_m))

    def normal_stiffness_n_per_m(self, pressure_pa: Any, standoff_m: Any) -> FloatArray:
        p, _, _, dphi = self._parts(pressure_pa, standoff_m)
        return self._stiffness(p, dphi)

    def contact_radius_m(self, pressure_pa: Any, standoff_m: Any) -> FloatArray:
        phi = self._force_parts(pressure_pa, standoff_m)[4]
        return np.sqrt(self._area0_m2 * phi / np.pi)

    def force_stiffness_gain(
        self, pressure_pa: Any, standoff_m: Any
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The three methods' values from one evaluation of the closed forms."""
        p, dh, phi, dphi = self._parts(pressure_pa, standoff_m)
        return self._force(p, phi), self._stiffness(p, dphi), self._gain(p, dh, phi, dphi)


def _evaluates(act: ActuatorModel, p: float, s: float) -> bool:
    try:
        return bool(np.isfinite(float(act.normal_force_n(p, s))))
    except ValueError:  # e.g. mechanics.actuator.ActuatorDomainError (a ValueError)
        return False


def usable_pressure_range(
    actuators: Sequence[ActuatorModel],
    standoff_m: ArrayLike,
    p_min_pa: ArrayLike,
    p_max_pa: ArrayLike,
    iterations: int = 40,
) -> tuple[FloatArray, FloatArray]:
    """Per-contact pressure limits shrunk to where each actuator model is defined.

    A tabulated model refuses pressures outside its table and indentations deeper than it
    solved (``ActuatorDomainError``, a ``ValueError``). Where ``P_max`` (or ``P_min``) is outside
    the model's domain at the contact's standoff, the limit is moved inwards by bisection to the
    last pressure the model accepts.

    Parameters
    ----------
    actuators : sequence of ActuatorModel, length n
    standoff_m : ndarray (n,)
    p_min_pa, p_max_pa : float or ndarray (n,)

    Returns
    -------
    lo, hi : ndarray (n,)
        Usable limits [Pa]; ``lo > hi`` (both NaN) where no pressure in range is accepted.
    """
    s = np.asarray(standoff_m, dtype=float)
    n = s.shape[0]
    lo = np.broadcast_to(np.asarray(p_min_pa, float), (n,)).copy()
    hi = np.broadcast_to(np.asarray(p_max_pa, float), (n,)).copy()
    for i, act in enumerate(actuators):
        ok_lo, ok_hi = _evaluates(act, lo[i], s[i]), _evaluates(act, hi[i], s[i])
        if ok_lo and ok_hi:
            continue
        if not ok_lo and not ok_hi:
            mid = 0.5 * (lo[i] + hi[i])
            if not _evaluates(act, mid, s[i]):
                lo[i] = hi[i] = np.nan
                continue
            a_lo, a_hi = mid, mid
        else:
            a_lo = a_hi = lo[i] if ok_lo else hi[i]
        if not ok_hi:  # largest accepted pressure in [a_hi, hi]
            good, bad = a_hi, hi[i]
            for _ in range(iterations):
                m = 0.5 * (good + bad)
                good, bad = (m, bad) if _evaluates(act, m, s[i]) else (good, m)
            hi[i] = good
        if not ok_lo:  # smallest accepted pressure in [lo, a_lo]
            good, bad = a_lo, lo[i]
            for _ in range(iterations):
                m = 0.5 * (good + bad)
                good, bad = (m, bad) if _evaluates(act, m, s[i]) else (good, m)
            lo[i] = good
    return lo, hi


@dataclass(frozen=True)
class PassiveSupport:
    """Force model of a passive support (headrest, cushion): the actuator protocol with no
    pressure input.

    The support's surface sits ``free_height_m`` from its mount along its axis; the head
    indents it by ``δ = free_height_m − s`` at standoff ``s``, and it pushes back with the
    force–indentation curve ``F(δ)`` (piecewise linear through ``(0, 0)`` and the table points,
    extended with the last slope; 0 for ``δ ≤ 0``). A linear support is the table
    ``[(0, 0), (1 m, k)]``.

    Attributes
    ----------
    free_height_m : float
    indentation_m, force_n : tuple of float
        Table points (increasing indentation, non-decreasing force), without ``(0, 0)``.
    radius_m : float
        Radius of the contact patch (``√(area/π)``), m.
    """

    free_height_m: float
    indentation_m: tuple[float, ...]
    force_n: tuple[float, ...]
    radius_m: float

    def _curve(self, standoff_m: Any) -> tuple[FloatArray, FloatArray]:
        x = np.concatenate([[0.0], self.indentation_m])
        f = np.concatenate([[0.0], self.force_n])
        d = self.free_height_m - np.asarray(standoff_m, dtype=float)
        slope_end = (f[-1] - f[-2]) / (x[-1] - x[-2])
        force = np.where(d > x[-1], f[-1] + slope_end * (d - x[-1]), np.interp(d, x, f))
        k = np.searchsorted(x, np.clip(d, 0.0, None), side="right") - 1
        slopes = np.diff(f) / np.diff(x)
        slope = np.where(d > 0, slopes[np.clip(k, 0, slopes.size - 1)], 0.0)
        return np.where(d > 0, force, 0.0), slope

    def normal_force_n(self, pressure_pa: Any, standoff_m: Any) -> FloatArray:
        p = np.asarray(pressure_pa, dtype=float)
        return np.broadcast_to(
            self._curve(standoff_m)[0], np.broadcast_shapes(p.shape, np.shape(standoff_m))
        ).copy()

    def force_gain_n_per_pa(self, pressure_pa: Any, standoff_m: Any) -> FloatArray:
        return np.zeros(np.broadcast_shapes(np.shape(pressure_pa), np.shape(standoff_m)))

    def normal_stiffness_n_per_m(self, pressure_pa: Any, standoff_m: Any) -> FloatArray:
        p = np.asarray(pressure_pa, dtype=float)
        return np.broadcast_to(
            self._curve(standoff_m)[1], np.broadcast_shapes(p.shape, np.shape(standoff_m))
        ).copy()

    def contact_radius_m(self, pressure_pa: Any, standoff_m: Any) -> FloatArray:
        return np.full(
            np.broadcast_shapes(np.shape(pressure_pa), np.shape(standoff_m)), self.radius_m
        )

    def force_stiffness_gain(
        self, pressure_pa: Any, standoff_m: Any
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The three methods' values from one evaluation of the curve (the gain is 0)."""
        p = np.asarray(pressure_pa, dtype=float)
        force, slope = self._curve(standoff_m)
        shape = np.broadcast_shapes(p.shape, np.shape(standoff_m))
        return (
            np.broadcast_to(force, shape).copy(),
            np.broadcast_to(slope, shape).copy(),
            np.zeros(shape),
        )
