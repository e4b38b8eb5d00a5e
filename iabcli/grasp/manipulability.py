"""Manipulability of the compliant map ``M`` and of the Plücker lines (docs/architecture.md, "Modelling decisions": grasp).

Pressure scaling: ``δP = D ξ`` with ``‖ξ‖ ≤ 1`` and ``D = diag(ΔP_i)`` (``W = D⁻¹`` in docs/architecture.md's
``‖W δP‖ ≤ 1``); :func:`analyze_contacts <iabcli.grasp.analysis.analyze_contacts>` uses the
half-range ``ΔP_i = (P_max − P_min)/2``, so a single valve's axis spans its full range once.
The motion ellipsoid is ``E = {A ξ : ‖ξ‖ ≤ 1}``, ``A = M D`` (6 × n).

- Translational ellipsoid: the projection of ``E`` onto the translation coordinates,
  ``{A_v ξ}`` with ``A_v = A[0:3]``: every head translation reachable with some accompanying
  rotation. Its semi-axes and directions are the singular values / left singular vectors of
  ``A_v`` [m]. Rotational: likewise with ``A_ω = A[3:6]`` [rad].
- Scalar measures use the commensurate map ``A_s = diag(1/L, 1/L, 1/L, 1, 1, 1) A``
  (translations divided by the characteristic length L): Yoshikawa ``w = √det(A_s A_sᵀ) = Π σ_i``,
  the condition number ``σ_max/σ_min`` and ``σ_min``.
- Force (dual) ellipsoid: the wrench the valves apply to a head held fixed, ``{G S D ξ}``; since
  ``G S = (G K Gᵀ) M`` it is the motion ellipsoid mapped by the head stiffness.
- Kinematic manipulability: the Plücker-line matrix ``P`` (n × 6) maps head twists to normal
  approach speeds; the head twists producible by unit actuator speeds are ``P⁺ ṙ``, ``‖ṙ‖ ≤ 1``,
  whose scaled semi-axes are ``1/σ_i(P_s)``; twists in 𝒩(P) are not constrained by any normal.

All functions are batched over leading layout axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..geometry.arrays import FloatArray
from .matrix import describe_directions


@dataclass(frozen=True)
class Manipulability:
    """Ellipsoid and scalar measures, batched over leading axes ``(...)``.

    Attributes
    ----------
    translational_semi_axes_m : ndarray, shape (..., 3)
        Descending.
    translational_axes : ndarray, shape (..., 3, 3)
        Columns are the unit directions of the semi-axes.
    rotational_semi_axes_rad : ndarray, shape (..., 3)
    rotational_axes : ndarray, shape (..., 3, 3)
    singular_values : ndarray, shape (..., 6)
        Of the commensurate map ``A_s`` (dimensionless, rad-equivalent), descending.
    yoshikawa : ndarray, shape (...)
    condition_number : ndarray, shape (...)
        ``inf`` when ``σ_min = 0``.
    sigma_min : ndarray, shape (...)
    """

    translational_semi_axes_m: FloatArray
    translational_axes: FloatArray
    rotational_semi_axes_rad: FloatArray
    rotational_axes: FloatArray
    singular_values: FloatArray
    yoshikawa: FloatArray
    condition_number: FloatArray
    sigma_min: FloatArray

    @property
    def translational_semi_axes_mm(self) -> FloatArray:
        semi_axes_mm: FloatArray = 1e3 * self.translational_semi_axes_m
        return semi_axes_mm

    @property
    def rotational_semi_axes_deg(self) -> FloatArray:
        semi_axes_deg: FloatArray = np.degrees(self.rotational_semi_axes_rad)
        return semi_axes_deg


def _scaled(m: ArrayLike, pressure_scale_pa: ArrayLike) -> FloatArray:
    mf = np.asarray(m, dtype=float)
    scale = np.asarray(pressure_scale_pa, dtype=float)
    scaled: FloatArray = mf * scale[..., None, :]
    return scaled


def manipulability(
    m: FloatArray, pressure_scale_pa: ArrayLike, length_m: ArrayLike
) -> Manipulability:
    """Manipulability ellipsoids and measures of ``M`` (batched).

    Parameters
    ----------
    m : ndarray, shape (..., 6, n)
        Compliant manipulation map [m/Pa; rad/Pa].
    pressure_scale_pa : array_like, shape (..., n) or (n,)
        ``ΔP_i`` [Pa]: the pressure change that counts as one unit of valve effort.
    length_m : float or array_like, shape (...)
        Characteristic length [m] for the scalar measures.

    Returns
    -------
    Manipulability
    """
    a = _scaled(m, pressure_scale_pa)
    gram = a @ np.swapaxes(a, -1, -2)  # (..., 6, 6)
    st, ut = _axes_from_gram(gram[..., 0:3, 0:3])
    sr, ur = _axes_from_gram(gram[..., 3:6, 3:6])
    length = np.asarray(length_m, dtype=float)
    d = np.ones((*length.shape, 6))
    d[..., 0:3] = 1.0 / length[..., None]
    sv = _singular_values_from_gram(d[..., :, None] * gram * d[..., None, :])
    smin = sv[..., 5]
    with np.errstate(divide="ignore"):
        cond = np.where(smin > 0, sv[..., 0] / np.where(smin > 0, smin, 1.0), np.inf)
    return Manipulability(st, ut, sr, ur, sv, np.prod(sv, axis=-1), cond, smin)


#: Singular values below this fraction of the largest are reported as exactly zero: the
#: Gram-matrix eigenvalues used for speed resolve σ only to about √ε·σ_max ≈ 1.5e-8 σ_max.
ZERO_SV_RTOL = 1e-7


def _axes_from_gram(gram3: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Semi-axes (descending) and directions (columns) from a 3 × 3 Gram block."""
    lam, vec = np.linalg.eigh(gram3)
    lam, vec = lam[..., ::-1], vec[..., :, ::-1]
    sv = np.sqrt(np.maximum(lam, 0.0))
    return np.where(sv > ZERO_SV_RTOL * sv[..., :1], sv, 0.0), vec


def _singular_values_from_gram(gram: FloatArray) -> FloatArray:
    """Singular values (descending) of a map from its Gram matrix (..., k, k)."""
    lam = np.linalg.eigvalsh(gram)[..., ::-1]
    sv = np.sqrt(np.maximum(lam, 0.0))
    return np.where(sv > ZERO_SV_RTOL * sv[..., :1], sv, 0.0)


@dataclass(frozen=True)
class ForceEllipsoid:
    """The force (dual) ellipsoid ``{G S D ξ : ‖ξ‖ ≤ 1}`` (batched).

    Attributes
    ----------
    force_semi_axes_n : ndarray, shape (..., 3)
    force_axes : ndarray, shape (..., 3, 3)
    moment_semi_axes_nm : ndarray, shape (..., 3)
    moment_axes : ndarray, shape (..., 3, 3)
    """

    force_semi_axes_n: FloatArray
    force_axes: FloatArray
    moment_semi_axes_nm: FloatArray
    moment_axes: FloatArray


def force_ellipsoid(blocked_wrench_map: FloatArray, pressure_scale_pa: ArrayLike) -> ForceEllipsoid:
    """Projections of the blocked-head wrench ellipsoid; ``G S`` (..., 6, n) [N/Pa; N·m/Pa]."""
    a = _scaled(blocked_wrench_map, pressure_scale_pa)
    gram = a @ np.swapaxes(a, -1, -2)
    sf, uf = _axes_from_gram(gram[..., 0:3, 0:3])
    sm, um = _axes_from_gram(gram[..., 3:6, 3:6])
    return ForceEllipsoid(sf, uf, sm, um)


@dataclass(frozen=True)
class KinematicManipulability:
    """Manipulability of the Plücker lines of the contact normals (batched).

    Attributes
    ----------
    singular_values : ndarray, shape (..., 6)
        Of ``P_s = P diag(L, L, L, 1, 1, 1) / L`` — i.e. ``P`` acting on ``(v/L; ω)``, divided by
        ``L`` so it is dimensionless; descending, zero-padded.
    yoshikawa : ndarray, shape (...)
        ``√det(P_sᵀ P_s)``.
    condition_number : ndarray, shape (...)
    rotational_gain : ndarray, shape (...)
        Largest rotation [rad] per unit-norm actuator speed vector [m/s]·L, i.e. the largest
        singular value of the rotational rows of ``P_s⁺``; 0 when all normals pass through the
        origin.
    """

    singular_values: FloatArray
    yoshikawa: FloatArray
    condition_number: FloatArray
    rotational_gain: FloatArray


def kinematic_manipulability(
    plucker: FloatArray, length_m: ArrayLike, rcond: float = 1e-9
) -> KinematicManipulability:
    """Kinematic manipulability of the in-parallel mechanism with inverse Jacobian ``P``.

    Parameters
    ----------
    plucker : ndarray, shape (..., n, 6)
        Rows ``(n_iᵀ, (c_i × n_i)ᵀ)`` (:func:`~iabcli.grasp.matrix.plucker_lines`).
    length_m : float or ndarray (...)

    Returns
    -------
    KinematicManipulability
    """
    p = np.asarray(plucker, dtype=float)
    length = np.asarray(length_m, dtype=float)
    ps = p.copy()
    ps[..., 3:] /= length[..., None, None]
    ptp = np.swapaxes(ps, -1, -2) @ ps
    s = _singular_values_from_gram(ptp)
    keep = s > max(rcond, ZERO_SV_RTOL) * s[..., :1]
    s = np.where(keep, s, 0.0)
    full = np.all(keep, axis=-1)
    # Rotational rows of P⁺: P⁺ P⁺ᵀ = (PᵀP)⁺. Full rank: its rotation block is the inverse of the
    # Schur complement A_ωω − A_ωv A_vv⁻¹ A_vω, so the gain is 1/√λ_min of that 3 × 3 matrix.
    rot = np.zeros(s.shape[:-1])
    if np.any(full):
        af = ptp[full]
        schur = af[:, 3:, 3:] - af[:, 3:, :3] @ np.linalg.solve(af[:, :3, :3], af[:, :3, 3:])
        lmin = np.linalg.eigvalsh(0.5 * (schur + np.swapaxes(schur, -1, -2)))[:, 0]
        rot[full] = 1.0 / np.sqrt(np.maximum(lmin, 1e-300))
    if not np.all(full):
        lam, vec = np.linalg.eigh(ptp[~full])
        kp = lam > (max(rcond, ZERO_SV_RTOL) ** 2) * lam[:, -1:]
        linv = np.where(kp, 1.0 / np.where(kp, lam, 1.0), 0.0)
        pp = (vec * linv[:, None, :]) @ np.swapaxes(vec, -1, -2)
        rot[~full] = np.sqrt(np.maximum(np.linalg.eigvalsh(pp[:, 3:6, 3:6])[:, -1], 0.0))
    with np.errstate(divide="ignore"):
        cond = np.where(s[..., 5] > 0, s[..., 0] / np.where(s[..., 5] > 0, s[..., 5], 1.0), np.inf)
    return KinematicManipulability(s, np.prod(s, axis=-1), cond, rot)


def uncontrollable_dofs(
    m: FloatArray, pressure_scale_pa: ArrayLike, length_m: float, rtol: float = 1e-6
) -> tuple[str, ...]:
    """Names of the head DOFs the valves cannot move (one layout).

    Parameters
    ----------
    m : ndarray, shape (6, n)
    pressure_scale_pa : array_like, shape (n,)
    length_m : float
    rtol : float
        Directions whose commensurate singular value is below ``rtol · σ_max`` count as
        not controllable.

    Returns
    -------
    tuple of str
        e.g. ``("rotation about y (superior axis): not controllable",)``.
    """
    a = _scaled(m, pressure_scale_pa)
    a = a.copy()
    a[0:3] /= length_m
    u, s, _ = np.linalg.svd(a, full_matrices=True)
    s6 = np.zeros(6)
    s6[: min(6, s.size)] = s[:6]
    smax = s6[0] if s6[0] > 0 else 1.0
    weak = u[:, s6 <= rtol * smax]
    # back to physical twist coordinates (v; ω) from (v/L; ω)
    weak = weak.copy()
    weak[0:3] *= length_m
    return tuple(
        f"{name}: not controllable" for name in describe_directions(weak, length_m, "twist")
    )


def unconstrained_by_normals(
    plucker: FloatArray, length_m: float, rtol: float = 1e-9
) -> tuple[str, ...]:
    """Head twists that move no contact along its normal (𝒩(P)), named anatomically."""
    p = np.asarray(plucker, dtype=float).copy()
    p[:, 3:] /= length_m
    _, s, vt = np.linalg.svd(p, full_matrices=True)
    s6 = np.zeros(6)
    s6[: min(6, s.size)] = s[:6]
    null = vt[s6 <= rtol * max(s6[0], 1e-300)].T.copy()
    null[3:] /= length_m
    return describe_directions(null, length_m, "twist")
