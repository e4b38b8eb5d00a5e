"""Incompressible hyperelastic strain energies with an optional fibre (ring) term.

Every energy is written as a function of the three principal stretches treated as independent
variables, ``W(l1, l2, l3)``; incompressibility (``l1 l2 l3 = 1``) enters through the hydrostatic
pressure of the Cauchy stress ``sigma_i = l_i dW/dl_i - p`` (paper eq 24) or, for membranes and
spheres, by eliminating one stretch. Axis 1 is the meridian, axis 2 the hoop direction and axis 3
the thickness (normal) direction of a shell; fibres lie in the tangent plane (1, 2).

Models (parameters in Pa, see :func:`make_energy`):

- ``neo-hookean``: ``W = mu/2 (I1 - 3)``
- ``mooney-rivlin``: ``W = C10 (I1 - 3) + C01 (I2 - 3)``; the paper's eq 2 writes
  ``C1/2 (I1 - 3) + C2/2 (I2 - 3)``, i.e. ``C10 = C1/2``, ``C01 = C2/2``, ``mu = 2 (C10 + C01)``
- ``yeoh``: ``W = C10 (I1-3) + C20 (I1-3)^2 + C30 (I1-3)^3``
- ``ogden``: ``W = sum_p mu_p/alpha_p (l1^a_p + l2^a_p + l3^a_p - 3)``, ``mu = sum mu_p alpha_p / 2``
- fibre term (paper eq 3): ``C4/2 (I4 - 1)^2`` when ``I4 > 1`` and zero otherwise (fibres carry no
  compression), ``I4 = cos^2(g) l1^2 + sin^2(g) l2^2`` for fibres at angle ``g`` from the meridian.
  Two symmetric families ``+-g`` (the paper's M and M', eq 5) have equal ``I4`` under every
  deformation used here (principal axes along meridian and hoop), so ``C4`` is the stiffness of
  the pair together. ``g = 90 deg`` are the hoop rings of the IAB (the CCOARSE property).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import MechanicsError

FloatArray = NDArray[np.float64]
#: Numeric input: an array (any real dtype) or a scalar.
ArrayIn = NDArray[Any] | float
#: Per-stretch terms of :meth:`StrainEnergy.membrane_kernel` (opaque, model-specific).
StretchTerms = tuple[FloatArray, ...]
#: Terms of ``l1`` and ``l2`` to reuse (``None``: compute them), and the model kernels' result
#: ``(Wm_1, Wm_2, Wm_11, Wm_12, Wm_22 or None, terms of l1, terms of l2)``.
_Terms = tuple[StretchTerms | None, StretchTerms | None]
_KernelOut = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray | None, StretchTerms, StretchTerms
]

__all__ = [
    "CHECK_MAX_STRETCH",
    "MODELS",
    "StrainEnergy",
    "StrainEnergyError",
    "make_energy",
]

MODELS = ("neo-hookean", "mooney-rivlin", "yeoh", "ogden")

#: Largest equibiaxial / planar stretch up to which :func:`make_energy` checks that inflation
#: pressures stay positive and wall tensions increase. Elastomer IABs rupture well below it.
CHECK_MAX_STRETCH = 6.0


class StrainEnergyError(MechanicsError):
    """An invalid strain-energy parameter set (the loader / CLI adds the location)."""


def _as_float(name: str, value: object) -> float:
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise StrainEnergyError(f"{name} must be a number in Pa (got {value!r})") from None
    if not math.isfinite(out):
        raise StrainEnergyError(f"{name} must be finite (got {value!r})")
    return out


def _as_list(name: str, value: object) -> tuple[float, ...]:
    if isinstance(value, (int, float)):
        value = [value]
    try:
        items = [float(v) for v in value]  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise StrainEnergyError(f"{name} must be a list of numbers (got {value!r})") from None
    if not items or not all(math.isfinite(v) for v in items):
        raise StrainEnergyError(
            f"{name} must be a non-empty list of finite numbers (got {value!r})"
        )
    return tuple(items)


@dataclass(frozen=True)
class StrainEnergy:
    """An incompressible strain energy ``W(l1, l2, l3)`` plus the fibre term.

    Build it with :func:`make_energy` (which validates it); the constructor does not check.

    Attributes
    ----------
    model
        One of :data:`MODELS`.
    c1_terms
        Coefficients ``a_k`` (Pa) of ``sum_k a_k (I1 - 3)^k``, ``k = 1, 2, 3`` (invariant models).
    c2_terms
        Coefficient (Pa) of ``(I2 - 3)`` (Mooney–Rivlin ``C01``).
    ogden_mu, ogden_alpha
        Ogden coefficients ``mu_p`` (Pa) and exponents ``alpha_p`` (empty for other models).
    c4_pa
        Fibre stiffness ``C4`` (Pa); 0 for none.
    fibre_angle_rad
        Fibre angle from the meridian (rad); ``pi/2`` = hoop rings.
    """

    model: str
    c1_terms: tuple[float, float, float] = (0.0, 0.0, 0.0)
    c2_terms: float = 0.0
    ogden_mu: tuple[float, ...] = ()
    ogden_alpha: tuple[float, ...] = ()
    c4_pa: float = 0.0
    fibre_angle_rad: float = math.pi / 2
    params: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

    # ---------------------------------------------------------------- scalars
    @property
    def shear_modulus_pa(self) -> float:
        """Initial (small-strain) shear modulus ``mu`` of the matrix (Pa); ``E = 3 mu``."""
        if self.model == "ogden":
            return 0.5 * float(
                sum(m * a for m, a in zip(self.ogden_mu, self.ogden_alpha, strict=False))
            )
        return 2.0 * (self.c1_terms[0] + self.c2_terms)

    @property
    def fibre_weights(self) -> tuple[float, float]:
        """``(cos^2 g, sin^2 g)``: the fibre's share of the meridional and hoop stretch."""
        c = math.cos(self.fibre_angle_rad) ** 2
        return (c, 1.0 - c)

    def with_fibre(self, c4_pa: float, fibre_angle_rad: float = math.pi / 2) -> StrainEnergy:
        """The same matrix with a different fibre term (validated as :func:`make_energy` does)."""
        out = StrainEnergy(
            self.model,
            self.c1_terms,
            self.c2_terms,
            self.ogden_mu,
            self.ogden_alpha,
            float(c4_pa),
            float(fibre_angle_rad),
            dict(self.params),
        )
        _validate(out)
        return out

    # ---------------------------------------------------------------- invariant helpers
    def _f1(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        a1, a2, a3 = self.c1_terms
        d1 = a1 + 2.0 * a2 * x + 3.0 * a3 * x * x
        d2 = 2.0 * a2 + 6.0 * a3 * x
        return d1, d2

    def _fibre(self, i4: FloatArray, scale: ArrayIn = 1.0) -> tuple[FloatArray, FloatArray]:
        taut = i4 > 1.0
        sc = np.asarray(scale, dtype=float)
        h1 = np.where(taut, self.c4_pa * (i4 - 1.0), 0.0) * sc
        h2 = np.where(taut, self.c4_pa, 0.0) * sc
        return h1, h2

    # ---------------------------------------------------------------- energy and derivatives
    def energy(
        self, l1: ArrayIn, l2: ArrayIn, l3: ArrayIn, fibre_scale: ArrayIn = 1.0
    ) -> FloatArray:
        """Strain energy per unit reference volume (J/m^3) at principal stretches (broadcast)."""
        l1, l2, l3 = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (l1, l2, l3)))
        w: FloatArray
        if self.model == "ogden":
            w = np.zeros(l1.shape) + sum(
                m / a * (l1**a + l2**a + l3**a - 3.0)
                for m, a in zip(self.ogden_mu, self.ogden_alpha, strict=False)
            )
        else:
            x = l1**2 + l2**2 + l3**2 - 3.0
            y = l1**-2 + l2**-2 + l3**-2 - 3.0
            a1, a2, a3 = self.c1_terms
            w = a1 * x + a2 * x**2 + a3 * x**3 + self.c2_terms * y
        if self.c4_pa:
            m1, m2 = self.fibre_weights
            i4 = m1 * l1**2 + m2 * l2**2
            w = w + 0.5 * self.c4_pa * np.where(i4 > 1.0, (i4 - 1.0) ** 2, 0.0) * fibre_scale
        return w

    def partials(
        self, l1: ArrayIn, l2: ArrayIn, l3: ArrayIn, fibre_scale: ArrayIn = 1.0
    ) -> tuple[tuple[FloatArray, ...], tuple[FloatArray, ...]]:
        """First and second partial derivatives of ``W`` in the independent stretches.

        Parameters
        ----------
        l1, l2, l3 : array_like
            Principal stretches (broadcast together), shape ``(...)``.
        fibre_scale : array_like
            Multiplier of the fibre term (its local density), broadcast with the stretches.

        Returns
        -------
        grad : tuple of 3 ndarray
            ``(W_1, W_2, W_3)`` in Pa.
        hess : tuple of 6 ndarray
            ``(W_11, W_22, W_33, W_12, W_13, W_23)`` in Pa.
        """
        ls = [np.asarray(v, dtype=float) for v in np.broadcast_arrays(l1, l2, l3)]
        zero = np.zeros_like(ls[0])
        g = [zero.copy(), zero.copy(), zero.copy()]
        hd = [zero.copy(), zero.copy(), zero.copy()]
        ho = {(0, 1): zero.copy(), (0, 2): zero.copy(), (1, 2): zero.copy()}
        if self.model == "ogden":
            for m, a in zip(self.ogden_mu, self.ogden_alpha, strict=False):
                for i in range(3):
                    g[i] = g[i] + m * ls[i] ** (a - 1.0)
                    hd[i] = hd[i] + m * (a - 1.0) * ls[i] ** (a - 2.0)
        else:
            x = ls[0] ** 2 + ls[1] ** 2 + ls[2] ** 2 - 3.0
            f1, f2 = self._f1(x)
            c01 = self.c2_terms
            for i in range(3):
                g[i] = 2.0 * f1 * ls[i] - 2.0 * c01 * ls[i] ** -3
                hd[i] = 4.0 * f2 * ls[i] ** 2 + 2.0 * f1 + 6.0 * c01 * ls[i] ** -4
            for i, j in ho:
                ho[(i, j)] = 4.0 * f2 * ls[i] * ls[j]
        if self.c4_pa:
            fw: tuple[float, float, float] = (*self.fibre_weights, 0.0)
            i4 = fw[0] * ls[0] ** 2 + fw[1] * ls[1] ** 2
            h1, h2 = self._fibre(i4, fibre_scale)
            for i in range(2):
                g[i] = g[i] + 2.0 * h1 * fw[i] * ls[i]
                hd[i] = hd[i] + 4.0 * h2 * fw[i] ** 2 * ls[i] ** 2 + 2.0 * h1 * fw[i]
            ho[(0, 1)] = ho[(0, 1)] + 4.0 * h2 * fw[0] * fw[1] * ls[0] * ls[1]
        return tuple(g), (hd[0], hd[1], hd[2], ho[(0, 1)], ho[(0, 2)], ho[(1, 2)])

    def principal_stress_pa(
        self, l1: ArrayIn, l2: ArrayIn, l3: ArrayIn, hydrostatic_pa: ArrayIn = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Principal Cauchy stresses ``sigma_i = l_i W_i - p`` (Pa), corrected paper eq 25/26.

        Returns a tuple of three arrays broadcast from the inputs.
        """
        (w1, w2, w3), _ = self.partials(l1, l2, l3)
        p = np.asarray(hydrostatic_pa, dtype=float)
        return (np.asarray(l1) * w1 - p, np.asarray(l2) * w2 - p, np.asarray(l3) * w3 - p)

    # ---------------------------------------------------------------- membrane (plane stress)
    def membrane_derivatives(
        self, l1: ArrayIn, l2: ArrayIn, fibre_scale: ArrayIn = 1.0
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Derivatives of the plane-stress energy ``Wm(l1, l2) = W(l1, l2, 1/(l1 l2))``.

        Parameters
        ----------
        l1, l2 : array_like
            Meridional and hoop stretch, broadcast together.
        fibre_scale : array_like
            Local multiplier of the fibre term.

        Returns
        -------
        tuple of 5 ndarray
            ``(Wm_1, Wm_2, Wm_11, Wm_12, Wm_22)`` in Pa. The Cauchy tensions of a membrane of
            reference thickness ``H`` are ``t1 = H Wm_1 / l2`` and ``t2 = H Wm_2 / l1`` (N/m).
        """
        a, b = np.broadcast_arrays(np.asarray(l1, dtype=float), np.asarray(l2, dtype=float))
        kernel = self._kernel_ogden if self.model == "ogden" else self._kernel_invariant
        m1, m2, m11, m12, m22, _, _ = kernel(a, b, fibre_scale, (None, None), True)
        assert m22 is not None
        return m1, m2, m11, m12, m22

    def membrane_kernel(
        self,
        l1: FloatArray,
        l2: FloatArray,
        fibre_scale: ArrayIn = 1.0,
        terms1: tuple[FloatArray, ...] | None = None,
        terms2: tuple[FloatArray, ...] | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, StretchTerms, StretchTerms]:
        """``(Wm_1, Wm_2, Wm_11, Wm_12)`` of :meth:`membrane_derivatives`, bit for bit, and the
        per-stretch terms they were built from, for solvers that vary one stretch at a time.

        Parameters
        ----------
        l1, l2 : ndarray
            Meridional and hoop stretch, one shape (float arrays).
        fibre_scale : array_like
            Local multiplier of the fibre term, broadcast with the stretches.
        terms1, terms2
            The terms this method returned for the same ``l1`` (resp. ``l2``) array, to reuse
            (``None``: compute them). Only valid for the identical stretch values and fibre
            scale.

        Returns
        -------
        (Wm_1, Wm_2, Wm_11, Wm_12, terms1, terms2)
            Derivatives in Pa (``Wm_22`` is not formed), and the terms of ``l1`` and ``l2``.

        Notes
        -----
        The same operations in the same order as :meth:`membrane_derivatives` (so the same bits),
        minus ``Wm_22`` and the powers only it needs. A finite-difference Jacobian perturbs one
        stretch at a time; the other stretch's powers (the costly part of an Ogden energy, two
        fractional powers per stretch and term) are then reused instead of recomputed.
        """
        # as membrane_derivatives: float arrays (0-d for scalars), so that every fractional
        # power is numpy's array power (a numpy scalar's power may round differently)
        a = np.asarray(l1, dtype=float)
        b = np.asarray(l2, dtype=float)
        kernel = self._kernel_ogden if self.model == "ogden" else self._kernel_invariant
        m1, m2, m11, m12, _, t1, t2 = kernel(a, b, fibre_scale, (terms1, terms2), False)
        return m1, m2, m11, m12, t1, t2

    def _ogden_terms(self, lam: FloatArray, second: bool, weight: float) -> StretchTerms:
        # per Ogden term mu_p lam^(a_p - 1) and, if `second`, mu_p (a_p - 1) lam^(a_p - 2); with
        # fibres then the fibre-weighted lam^2 and lam^2
        out: list[FloatArray] = []
        for m, a in zip(self.ogden_mu, self.ogden_alpha, strict=False):
            out.append(m * lam ** (a - 1.0))
            if second:
                out.append(m * (a - 1.0) * lam ** (a - 2.0))
        if self.c4_pa:
            sq = lam**2
            out += [weight * sq, sq]
        return tuple(out)

    def _kernel_ogden(
        self, l1: FloatArray, l2: FloatArray, fibre_scale: ArrayIn, terms: _Terms, hoop: bool
    ) -> _KernelOut:
        terms1, terms2 = terms
        # The generic chain rule through partials() of W(l1, l2, 1/(l1 l2)) (the tests' reference)
        # bit for bit: the same operations in the same order, without the zero arrays it starts
        # from and without the
        # terms that are exactly zero for an Ogden matrix (W_13 = W_23 = 0, and W_12 = 0 without
        # fibres; adding +-0 to a number leaves it unchanged), and Wm_22 (with W_22, which only
        # it needs) only when `hoop`. The membrane solvers call this in their innermost loop on
        # small arrays, where each array operation costs more than its arithmetic; terms of an
        # unchanged stretch are reused (membrane_kernel).
        fib = bool(self.c4_pa)
        f0, f1 = self.fibre_weights
        if terms1 is None:
            terms1 = self._ogden_terms(l1, True, f0)
        if terms2 is None:
            terms2 = self._ogden_terms(l2, hoop, f1)
        l12 = l1 * l2
        l3 = np.asarray(1.0 / l12)  # an array (a numpy scalar's power may round differently)
        step2 = 2 if hoop else 1
        w1: Any = None
        w22: Any = None
        for k, (m, a) in enumerate(zip(self.ogden_mu, self.ogden_alpha, strict=False)):
            t1, t11, t2 = terms1[2 * k], terms1[2 * k + 1], terms2[step2 * k]
            t22: Any = terms2[2 * k + 1] if hoop else None
            t3 = m * l3 ** (a - 1.0)
            t33 = m * (a - 1.0) * l3 ** (a - 2.0)
            if w1 is None:
                w1, w2, w3, w11, w22, w33 = t1, t2, t3, t11, t22, t33
            else:
                w1, w2, w3 = w1 + t1, w2 + t2, w3 + t3
                w11, w33 = w11 + t11, w33 + t33
                w22 = None if t22 is None else w22 + t22
        w12: Any = None
        if fib:
            i4 = terms1[-2] + terms2[-2]
            h1, h2 = self._fibre(i4, fibre_scale)
            g1 = 2.0 * h1
            g0 = g1 * f0
            q2 = 4.0 * h2
            w1 = w1 + g0 * l1
            w11 = w11 + q2 * f0**2 * terms1[-1] + g0
            w2 = w2 + g1 * f1 * l2
            if hoop:
                w22 = w22 + q2 * f1**2 * terms2[-1] + g1 * f1
            w12 = q2 * f0 * f1 * l1 * l2
        n3 = -l3
        a1 = n3 / l1
        a2 = n3 / l2
        m1 = w1 + w3 * a1
        m2 = w2 + w3 * a2
        m11 = w11 + w33 * a1 * a1 + w3 * 2.0 * l3 / (l1 * l1)
        m22 = w22 + w33 * a2 * a2 + w3 * 2.0 * l3 / (l2 * l2) if hoop else None
        m12 = w33 * a1 * a2 if w12 is None else w12 + w33 * a1 * a2
        m12 = m12 + w3 * l3 / l12
        return m1, m2, m11, m12, m22, terms1, terms2

    def _kernel_invariant(
        self, l1: FloatArray, l2: FloatArray, fibre_scale: ArrayIn, terms: _Terms, hoop: bool
    ) -> _KernelOut:
        terms1, terms2 = terms
        # The same result as the generic chain rule, written in (l1, l2) directly (the membrane
        # solvers call this in their inner loop, so fewer array operations matter); Wm_22 only
        # when `hoop`; reusing 1/l, l^2 (Yeoh terms) and the fibre-weighted l^2 (fibres) of an
        # unchanged stretch: terms (1/l, [l^2], [w l^2])
        c, s = self.fibre_weights
        a1, a2, a3 = self.c1_terms
        higher, fib = bool(a2 or a3), bool(self.c4_pa)

        def make(lam: FloatArray, weight: float) -> StretchTerms:
            out = [1.0 / lam]
            if higher:
                out.append(lam * lam)
            if fib:
                out.append(weight * lam * lam)
            return tuple(out)

        if terms1 is None:
            terms1 = make(l1, c)
        if terms2 is None:
            terms2 = make(l2, s)
        i1, i2 = terms1[0], terms2[0]
        q = (i1 * i2) ** 2  # l3^2
        qa, qb = q * i1, q * i2
        d1 = 2.0 * (l1 - qa)  # dI1/dl1
        d2 = 2.0 * (l2 - qb)
        f1: FloatArray | float
        f2: FloatArray | float
        if higher:
            x = terms1[1] + terms2[1] + q - 3.0
            f1 = a1 + x * (2.0 * a2 + 3.0 * a3 * x)
            f2 = 2.0 * a2 + 6.0 * a3 * x
        else:
            f1, f2 = a1, 0.0
        m1 = f1 * d1
        m2 = f1 * d2
        m11 = f2 * d1 * d1 + f1 * (2.0 + 6.0 * qa * i1)
        m22 = f2 * d2 * d2 + f1 * (2.0 + 6.0 * qb * i2) if hoop else None
        m12 = f2 * d1 * d2 + f1 * 4.0 * q * i1 * i2
        c01 = self.c2_terms
        if c01:
            l12 = l1 * l2
            m1 = m1 + c01 * 2.0 * (l12 * l2 - i1**3)
            m2 = m2 + c01 * 2.0 * (l12 * l1 - i2**3)
            m11 = m11 + c01 * (6.0 * i1**4 + 2.0 * l2 * l2)
            if m22 is not None:
                m22 = m22 + c01 * (6.0 * i2**4 + 2.0 * l1 * l1)
            m12 = m12 + c01 * 4.0 * l12
        if fib:
            i4 = terms1[-1] + terms2[-1]
            h1, h2 = self._fibre(i4, fibre_scale)
            if c:
                m1 = m1 + 2.0 * h1 * c * l1
                m11 = m11 + 4.0 * h2 * c * c * l1 * l1 + 2.0 * h1 * c
            if s:
                m2 = m2 + 2.0 * h1 * s * l2
                if m22 is not None:
                    m22 = m22 + 4.0 * h2 * s * s * l2 * l2 + 2.0 * h1 * s
            if c and s:
                m12 = m12 + 4.0 * h2 * c * s * l1 * l2
        return m1, m2, m11, m12, m22, terms1, terms2

    # ---------------------------------------------------------------- sphere (equibiaxial)
    def sphere_tension(self, lam: ArrayIn) -> FloatArray:
        """``dWs/dlam`` for ``Ws(lam) = W(lam, lam, lam^-2)`` (Pa), shape of ``lam``."""
        lam = np.asarray(lam, dtype=float)
        return self.sphere_integrand(lam) * (lam**3 - 1.0)

    def sphere_tension_derivative(self, lam: ArrayIn) -> FloatArray:
        """``d^2 Ws / dlam^2`` (Pa), shape of ``lam``."""
        lam = np.asarray(lam, dtype=float)
        l3 = lam**-2
        (_w1, _w2, w3), (w11, w22, w33, w12, w13, w23) = self.partials(lam, lam, l3)
        d3 = -2.0 * lam**-3
        return w11 + w22 + 2.0 * w12 + 2.0 * d3 * (w13 + w23) + d3 * d3 * w33 + 6.0 * lam**-4 * w3

    def sphere_integrand(self, lam: ArrayIn) -> FloatArray:
        """``Ws'(lam) / (lam^3 - 1)`` (Pa), the radial-equilibrium integrand, without cancellation.

        The quotient has a removable singularity at ``lam = 1``; each model's factor
        ``(lam^3 - 1)`` is divided out analytically so the integrand is accurate near 1.
        """
        lam = np.asarray(lam, dtype=float)
        if self.model == "ogden":
            out = np.zeros_like(lam)
            ln = np.log(lam)
            den = np.expm1(3.0 * ln)
            small = np.abs(ln) < 1e-12
            for m, a in zip(self.ogden_mu, self.ogden_alpha, strict=False):
                with np.errstate(invalid="ignore", divide="ignore"):
                    ratio = np.where(small, a, np.expm1(3.0 * a * ln) / np.where(small, 1.0, den))
                out = out + 2.0 * m * lam ** (-2.0 * a - 1.0) * ratio
        else:
            inv = 1.0 / lam
            inv2 = inv * inv
            a1, a2, a3 = self.c1_terms
            f1: FloatArray | float
            if a2 or a3:
                x = 2.0 * lam * lam + inv2 * inv2 - 3.0
                f1 = a1 + x * (2.0 * a2 + 3.0 * a3 * x)
            else:
                f1 = a1
            out = (lam * lam * lam + 1.0) * (inv2 * inv) * (4.0 * f1 * inv2 + 4.0 * self.c2_terms)
        if self.c4_pa:
            # In the equibiaxial state I4 = lam^2 for every fibre angle in the tangent plane.
            out = out + np.where(
                lam > 1.0, 2.0 * self.c4_pa * lam * (lam + 1.0) / (lam**2 + lam + 1.0), 0.0
            )
        return out

    def describe(self) -> str:
        """A short human description, e.g. ``yeoh C10=36 kPa C20=250 Pa ...``."""
        if self.model == "ogden":
            core = "ogden " + " ".join(
                f"mu{k + 1}={m:.4g} Pa alpha{k + 1}={a:.4g}"
                for k, (m, a) in enumerate(zip(self.ogden_mu, self.ogden_alpha, strict=False))
            )
        elif self.model == "neo-hookean":
            core = f"neo-hookean mu={self.shear_modulus_pa:.4g} Pa"
        elif self.model == "mooney-rivlin":
            core = f"mooney-rivlin C10={self.c1_terms[0]:.4g} Pa C01={self.c2_terms:.4g} Pa"
        else:
            a1, a2, a3 = self.c1_terms
            core = f"yeoh C10={a1:.4g} Pa C20={a2:.4g} Pa C30={a3:.4g} Pa"
        if self.c4_pa:
            core += (
                f" + fibre C4={self.c4_pa:.4g} Pa at {math.degrees(self.fibre_angle_rad):.4g} deg"
            )
        return core


_KEYS = {
    "neo-hookean": ({"mu"}, set()),
    "mooney-rivlin": (set(), {"c10", "c01", "c1", "c2"}),
    "yeoh": ({"c10"}, {"c20", "c30"}),
    "ogden": ({"mu", "alpha"}, set()),
}
_FIBRE_KEYS = {"c4", "fibre_angle"}


def make_energy(
    model: str,
    params: dict[str, Any],
    *,
    c4_pa: float | None = None,
    fibre_angle_rad: float | None = None,
    check_max_stretch: float = CHECK_MAX_STRETCH,
) -> StrainEnergy:
    """Build and validate a strain energy.

    Parameters
    ----------
    model
        ``"neo-hookean"`` (``mu``), ``"mooney-rivlin"`` (``c10``, ``c01``; or the paper's ``c1``,
        ``c2`` with ``C10 = C1/2``, ``C01 = C2/2``), ``"yeoh"`` (``c10``, optional ``c20``,
        ``c30``) or ``"ogden"`` (``mu``: list, ``alpha``: list). Case-insensitive keys.
    params
        Parameter values in Pa (Ogden exponents dimensionless). May also hold the fibre term
        ``c4`` (Pa) and ``fibre_angle`` (rad from the meridian; default ``pi/2``, hoop rings).
    c4_pa, fibre_angle_rad
        Fibre term given separately (overrides ``params``).
    check_max_stretch
        Upper end of the stretch range over which inflation is checked.

    Returns
    -------
    StrainEnergy

    Raises
    ------
    StrainEnergyError
        Unknown model or key, missing or non-finite values, non-positive shear modulus, a
        Mooney–Rivlin ``C01 < 0`` (uniaxial fits; the inflation pressure turns negative), or any
        set whose equibiaxial or planar wall tension is not positive and increasing for stretches
        in ``(1, check_max_stretch]`` (a negative or non-monotone inflation pressure before the
        geometric limit point).

    Notes
    -----
    Paper eqs 2–4; docs/model.md "Material".
    """
    if not isinstance(model, str) or model.lower() not in MODELS:
        raise StrainEnergyError(
            f"unknown material model {model!r} (expected one of {', '.join(MODELS)})"
        )
    model = model.lower()
    if not isinstance(params, dict):
        raise StrainEnergyError(f"material parameters must be a mapping (got {params!r})")
    p = {str(k).lower(): v for k, v in params.items()}
    required, optional = _KEYS[model]
    unknown = set(p) - required - optional - _FIBRE_KEYS
    if unknown:
        allowed = sorted(required | optional | _FIBRE_KEYS)
        raise StrainEnergyError(
            f"unknown parameter(s) {', '.join(sorted(unknown))} for {model} "
            f"(expected {', '.join(allowed)})"
        )
    missing = required - set(p)
    if missing:
        raise StrainEnergyError(f"{model} needs parameter(s) {', '.join(sorted(missing))}")
    c4 = _as_float("c4", p.get("c4", 0.0)) if c4_pa is None else _as_float("c4", c4_pa)
    ang = (
        _as_float("fibre_angle", p.get("fibre_angle", math.pi / 2))
        if fibre_angle_rad is None
        else _as_float("fibre_angle", fibre_angle_rad)
    )
    kw: dict[str, Any] = {"c4_pa": c4, "fibre_angle_rad": ang, "params": dict(params)}
    if model == "neo-hookean":
        mu_nh = _as_float("mu", p["mu"])
        energy = StrainEnergy(model, c1_terms=(mu_nh / 2.0, 0.0, 0.0), **kw)
    elif model == "mooney-rivlin":
        has_c = {"c1", "c2"} & set(p)
        has_ij = {"c10", "c01"} & set(p)
        if has_c and has_ij:
            raise StrainEnergyError(
                "give mooney-rivlin either c10, c01 or the paper's c1, c2, not both"
            )
        if has_c:
            if "c1" not in p:
                raise StrainEnergyError("mooney-rivlin needs c1 (with c2)")
            c10 = _as_float("c1", p["c1"]) / 2.0
            c01 = _as_float("c2", p.get("c2", 0.0)) / 2.0
        else:
            if "c10" not in p:
                raise StrainEnergyError("mooney-rivlin needs c10 (and c01)")
            c10 = _as_float("c10", p["c10"])
            c01 = _as_float("c01", p.get("c01", 0.0))
        if c01 < 0.0:
            # equibiaxial wall tension ~ (lam - lam^-5)(C10 + C01 lam^2): negative beyond this stretch
            lam = (c10 / -c01) ** 0.5 if c10 > 0 else 0.0
            where = (
                f"above an equibiaxial stretch of {lam:.3g}"
                if lam > 1.0
                else "at every stretch (C10 + C01 < 0)"
            )
            raise StrainEnergyError(
                f"mooney-rivlin C01 = {c01:.4g} Pa < 0 (a uniaxial fit) makes the inflation "
                f"pressure negative {where}; use C01 >= 0 or a yeoh/ogden fit"
            )
        energy = StrainEnergy(model, c1_terms=(c10, 0.0, 0.0), c2_terms=c01, **kw)
    elif model == "yeoh":
        energy = StrainEnergy(
            model,
            c1_terms=(
                _as_float("c10", p["c10"]),
                _as_float("c20", p.get("c20", 0.0)),
                _as_float("c30", p.get("c30", 0.0)),
            ),
            **kw,
        )
    else:
        mu = _as_list("mu", p["mu"])
        alpha = _as_list("alpha", p["alpha"])
        if len(mu) != len(alpha):
            raise StrainEnergyError(
                f"ogden mu and alpha must have the same length (got {len(mu)} and {len(alpha)})"
            )
        if any(a == 0.0 for a in alpha):
            raise StrainEnergyError("ogden alpha values must be non-zero")
        energy = StrainEnergy(model, ogden_mu=mu, ogden_alpha=alpha, **kw)
    _validate(energy, check_max_stretch)
    return energy


def _validate(energy: StrainEnergy, max_stretch: float = CHECK_MAX_STRETCH) -> None:
    mu = energy.shear_modulus_pa
    if not mu > 0.0:
        raise StrainEnergyError(
            f"{energy.model}: the initial shear modulus must be positive (got {mu:.4g} Pa)"
        )
    if energy.c4_pa < 0.0:
        raise StrainEnergyError(f"fibre stiffness c4 must be >= 0 (got {energy.c4_pa:.4g} Pa)")
    lam = np.linspace(1.0, max_stretch, 2001)[1:]
    # Equibiaxial (sphere, membrane pole): thin-sphere pressure ~ lam^-2 Ws'(lam) must be positive
    # and the wall tension Ws' must increase (else the pressure curve dips before its limit point).
    tension = energy.sphere_tension(lam)
    bad = np.nonzero(~(tension > 0.0))[0]
    if bad.size:
        raise StrainEnergyError(
            f"{energy.describe()}: inflation pressure is not positive at equibiaxial stretch "
            f"{lam[bad[0]]:.3g} (expected a positive wall tension up to stretch {max_stretch:g})"
        )
    slope = energy.sphere_tension_derivative(lam)
    bad = np.nonzero(~(slope > 0.0))[0]
    if bad.size:
        raise StrainEnergyError(
            f"{energy.describe()}: the equibiaxial wall tension decreases at stretch "
            f"{lam[bad[0]]:.3g} (material softening makes the inflation curve non-monotone; "
            f"expected increasing tension up to stretch {max_stretch:g})"
        )
    # Planar tension (the clamped rim: hoop stretch 1) must also be positive and increasing.
    m1, _, m11, _, _ = energy.membrane_derivatives(lam, np.ones_like(lam))
    bad = np.nonzero(~((m1 > 0.0) & (m11 > 0.0)))[0]
    if bad.size:
        raise StrainEnergyError(
            f"{energy.describe()}: planar (strip) tension is not positive and increasing at "
            f"stretch {lam[bad[0]]:.3g} (expected up to stretch {max_stretch:g})"
        )
