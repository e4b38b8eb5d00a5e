"""Montana's equations of contact for two surfaces rolling and sliding (paper eqs 39–47).

Surface A (the reference body, e.g. the head) is held fixed; surface B (e.g. the IAB dome) moves
with the twist ``(v, ω)``: ``v`` is the velocity of B's material point currently at the contact,
``ω`` its angular velocity, both expressed in A's contact frame ``(x_A, y_A, z_A)`` (``z_A`` the
outward normal of A). B's contact frame is ``x_B = cos ψ x_A − sin ψ y_A``,
``y_B = −sin ψ x_A − cos ψ y_A``, ``z_B = −z_A``, i.e. ``[x_B y_B] = [x_A y_A] R_ψ`` with

    R_ψ = [[cos ψ, −sin ψ], [−sin ψ, −cos ψ]]     (symmetric and its own inverse).

Each surface has an orthogonal chart ``f(u, v)`` with metric ``M = diag(|f_u|, |f_v|)`` (eq 42),
normalised Gauss frame (eq 44), curvature form ``K = [x y]ᵀ ∂n M⁻¹`` and torsion form
``T = yᵀ ∂x M⁻¹`` (eqs 46–47). Differentiating the contact conditions (eq 40) gives, with
``K̃_B = R_ψ K_B R_ψ``, ``v_t = (v_x, v_y)`` and ``ω_t = (ω_y, −ω_x)``:

    M_A α̇_A = (K_A + K̃_B)⁻¹ (ω_t + K̃_B v_t)
    M_B α̇_B = R_ψ (K_A + K̃_B)⁻¹ (ω_t − K_A v_t)
    ψ̇       = −ω_n + T_A M_A α̇_A + T_B M_B α̇_B,     v_z = 0.

Departures from the paper (docs/model/grasp.md): eq 43 prints ``R_ψ`` with ``+cos ψ`` in the
second diagonal entry, which is neither symmetric-involutory nor a reflection as the text claims;
eq 45b has the same sign on the ``v_t`` term as eq 45a, which contradicts its own derivation
(eqs 110–112 vs 116) for a consistent ``v_t``. The signs here follow from the derivation above
and are checked numerically against rigid-body motion of two spheres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from ..geometry.arrays import FloatArray


class Chart(Protocol):
    """An orthogonal surface chart ``f(u, v)``: chart coordinates -> point, shape (3,) [m]."""

    def __call__(self, u: float, v: float, /) -> FloatArray: ...


def r_psi(psi: float) -> FloatArray:
    """``R_ψ`` (2, 2), see module docs."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s], [-s, -c]])


@dataclass(frozen=True)
class SurfaceForms:
    """Local geometry of a surface chart at one point (eqs 42, 44, 46–47).

    Attributes
    ----------
    metric : ndarray (2, 2)
        ``M = diag(|f_u|, |f_v|)`` [m].
    curvature : ndarray (2, 2)
        ``K`` [1/m] in the normalised Gauss frame (positive for a convex surface with outward
        normal).
    torsion : ndarray (2,)
        ``T`` [1/m].
    frame : ndarray (3, 3)
        Columns ``(x, y, n)``.
    point : ndarray (3,)
    """

    metric: FloatArray
    curvature: FloatArray
    torsion: FloatArray
    frame: FloatArray
    point: FloatArray


def surface_forms(chart: Chart, u: float, v: float, h: float = 1e-5) -> SurfaceForms:
    """Forms of an orthogonal chart ``chart(u, v) -> (3,)`` by central differences.

    The normal is ``x × y`` (the chart's orientation must make it outward).
    """

    def frame_at(
        a: float, b: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        fu = (chart(a + h, b) - chart(a - h, b)) / (2 * h)
        fv = (chart(a, b + h) - chart(a, b - h)) / (2 * h)
        x = fu / np.linalg.norm(fu)
        y = fv / np.linalg.norm(fv)
        return fu, fv, x, y, np.cross(x, y)

    fu, fv, x, y, nrm = frame_at(u, v)
    metric = np.diag([np.linalg.norm(fu), np.linalg.norm(fv)])
    hh = 10.0 * h
    _, _, xu1, _, nu1 = frame_at(u + hh, v)
    _, _, xu0, _, nu0 = frame_at(u - hh, v)
    _, _, xv1, _, nv1 = frame_at(u, v + hh)
    _, _, xv0, _, nv0 = frame_at(u, v - hh)
    dn = np.column_stack([(nu1 - nu0) / (2 * hh), (nv1 - nv0) / (2 * hh)])
    dx = np.column_stack([(xu1 - xu0) / (2 * hh), (xv1 - xv0) / (2 * hh)])
    minv = np.diag(1.0 / np.diag(metric))
    k = np.vstack([x, y]) @ dn @ minv
    t = y @ dx @ minv
    return SurfaceForms(metric, k, t, np.column_stack([x, y, nrm]), chart(u, v))


def sphere_chart(radius_m: float) -> Chart:
    """Chart ``f(u, v) = r (cos u cos v, sin u cos v, sin v)`` (u longitude, v latitude)."""

    def f(u: float, v: float, /) -> FloatArray:
        point: FloatArray = radius_m * np.array(
            [np.cos(u) * np.cos(v), np.sin(u) * np.cos(v), np.sin(v)]
        )
        return point

    return f


def sphere_forms(radius_m: float, u: float, v: float) -> SurfaceForms:
    """Closed-form forms of :func:`sphere_chart`: ``M = diag(r cos v, r)``, ``K = I/r``,
    ``T = (tan v / r, 0)``."""
    cu, su, cv, sv = np.cos(u), np.sin(u), np.cos(v), np.sin(v)
    x = np.array([-su, cu, 0.0])
    y = np.array([-cu * sv, -su * sv, cv])
    n = np.array([cu * cv, su * cv, sv])
    return SurfaceForms(
        np.diag([radius_m * cv, radius_m]),
        np.eye(2) / radius_m,
        np.array([np.tan(v) / radius_m, 0.0]),
        np.column_stack([x, y, n]),
        radius_m * n,
    )


def plane_forms(u: float, v: float) -> SurfaceForms:
    """Forms of the plane chart ``f(u, v) = (u, v, 0)``: ``M = I``, ``K = 0``, ``T = 0``."""
    return SurfaceForms(np.eye(2), np.zeros((2, 2)), np.zeros(2), np.eye(3), np.array([u, v, 0.0]))


@dataclass(frozen=True)
class ContactRates:
    """Rates of the contact coordinates ``η = (α_A, α_B, ψ)`` (eq 45).

    Attributes
    ----------
    alpha_a_dot : ndarray (2,)
        Chart-coordinate rates on A [1/s in chart units].
    alpha_b_dot : ndarray (2,)
    psi_dot : float
        [rad/s]
    arc_rate_a : ndarray (2,)
        ``M_A α̇_A``: the contact point's velocity over A in A's frame [m/s].
    arc_rate_b : ndarray (2,)
    """

    alpha_a_dot: FloatArray
    alpha_b_dot: FloatArray
    psi_dot: float
    arc_rate_a: FloatArray
    arc_rate_b: FloatArray


def contact_rates(
    a: SurfaceForms, b: SurfaceForms, psi: float, v: ArrayLike, omega: ArrayLike
) -> ContactRates:
    """Montana's equations of contact (see module docs).

    Parameters
    ----------
    a, b : SurfaceForms
        Forms of the fixed surface A and the moving surface B at the contact.
    psi : float
        Angle between the contact frames [rad].
    v, omega : array_like (3,)
        Twist of B relative to A in A's contact frame [m/s, rad/s]; ``v[2]`` must be 0 for the
        contact to persist.

    Returns
    -------
    ContactRates
    """
    vel = np.asarray(v, dtype=float)
    w = np.asarray(omega, dtype=float)
    rp = r_psi(psi)
    kb = rp @ b.curvature @ rp
    rel = a.curvature + kb
    vt = vel[0:2]
    wt = np.array([w[1], -w[0]])
    arc_a = np.linalg.solve(rel, wt + kb @ vt)
    arc_b = rp @ np.linalg.solve(rel, wt - a.curvature @ vt)
    psi_dot = -w[2] + float(a.torsion @ arc_a) + float(b.torsion @ arc_b)
    alpha_a_dot = np.asarray(np.linalg.solve(a.metric, arc_a), dtype=float)
    alpha_b_dot = np.asarray(np.linalg.solve(b.metric, arc_b), dtype=float)
    return ContactRates(alpha_a_dot, alpha_b_dot, psi_dot, arc_a, arc_b)


def rolling_speed_ratio(radius_a_m: float, radius_b_m: float) -> float:
    """Closed form: for pure rolling (``v = 0``) of sphere B on sphere A, the contact point moves
    over either surface at ``|ω| r_A r_B / (r_A + r_B)`` [m/s per rad/s] (``r_A → ∞``: a plane,
    ``|ω| r_B``)."""
    if np.isinf(radius_a_m):
        return float(radius_b_m)
    return float(radius_a_m * radius_b_m / (radius_a_m + radius_b_m))
