"""Linearised compliant grasp model at an operating point (docs/architecture.md, "Modelling decisions": grasp; paper eqs 67–73).

Each contact ``i`` is a spring between the head and its IAB with stiffness
``K_i = diag(k_t, k_t, k_n, k_τ)`` (soft finger; ``diag(k_t, k_t, k_n)`` for point with friction,
``k_n`` for frictionless) in its contact frame, and a one-input actuator whose pressure changes the
normal force by ``S_i = ∂f_i/∂P_i = g_i e_n``. A small head twist ``δu = (δd; δθ)`` moves the head's
contact point by ``G_iᵀ δu`` (eq 69), so ``δf = S δP − K Gᵀ δu``; the head stays in equilibrium
(``G δf = 0``), hence

    δu = (G K Gᵀ)⁻¹ G S δP ≡ M δP,       δf = (I − K Gᵀ (G K Gᵀ)⁻¹ G) S δP.

The paper's rigid manipulation constraint ``Gᵀ ζ̇ = J ṙ`` (eq 73) is the limit ``K → ∞``.

Dome stiffness model (docs/model/grasp.md, "Contact stiffness"): the patch sticks to the skin and
the dome resists tangential and torsional motion like an incompressible elastic contact of the
same patch radius ``c`` (Mindlin 1949; Lubkin 1951; Johnson, *Contact Mechanics*, §7.2):

    k_t = κ_t k_n,  κ_t = 2(1 − ν)/(2 − ν) = 2/3 for ν = 1/2
                    (k_n = 4 G c/(1 − ν), k_t = 8 G c/(2 − ν)),
    k_τ = κ_τ k_t c²,  κ_τ = (2/3)(2 − ν) = 1 for ν = 1/2  (k_τ = 16 G c³/3 over k_t = 16 G c/3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..geometry.arrays import FloatArray, IntArray
from .contact_model import ContactModel
from .matrix import contact_dim, describe_directions, normal_index

#: Tangential-to-normal stiffness ratio of an incompressible (ν = 1/2) stuck contact (Mindlin).
TANGENTIAL_RATIO = 2.0 / 3.0
#: k_τ / (k_t c²) of an incompressible stuck circular contact (Lubkin / Mindlin).
TORSION_FACTOR = 1.0


def contact_stiffness(
    normal_stiffness_n_per_m: ArrayLike,
    contact_radius_m: ArrayLike,
    model: str,
    tangential_ratio: float = TANGENTIAL_RATIO,
    torsion_factor: float = TORSION_FACTOR,
) -> FloatArray:
    """Diagonal of the stacked contact stiffness ``K`` from the dome model.

    Parameters
    ----------
    normal_stiffness_n_per_m : array_like, shape (..., n)
        ``k_n = −∂F_n/∂s`` [N/m] from the actuator model.
    contact_radius_m : array_like, shape (..., n)
        Patch radius ``c`` [m].
    model : str
    tangential_ratio, torsion_factor
        ``κ_t`` and ``κ_τ`` (module docs).

    Returns
    -------
    ndarray, shape (..., n·m_c)
        Per contact ``(k_t, k_t, k_n, k_τ)`` [N/m, N/m, N/m, N·m/rad] (soft finger),
        ``(k_t, k_t, k_n)`` or ``(k_n)``.
    """
    kn = np.asarray(normal_stiffness_n_per_m, dtype=float)
    c = np.broadcast_to(np.asarray(contact_radius_m, dtype=float), kn.shape)
    kt = tangential_ratio * kn
    if model == ContactModel.SOFT_FINGER:
        blocks = np.stack([kt, kt, kn, torsion_factor * kt * c * c], axis=-1)
    elif model == ContactModel.POINT_WITH_FRICTION:
        blocks = np.stack([kt, kt, kn], axis=-1)
    else:
        contact_dim(model)
        blocks = kn[..., None]
    return blocks.reshape((*kn.shape[:-1], -1))


def actuation_matrix(force_gain_n_per_pa: ArrayLike, model: str) -> FloatArray:
    """Actuation matrix ``S = ∂f/∂P`` with the gain on each contact's normal component.

    Parameters
    ----------
    force_gain_n_per_pa : array_like, shape (..., n)
        ``∂F_n/∂P`` [N/Pa] at the operating point.
    model : str

    Returns
    -------
    ndarray, shape (..., n·m_c, n)
    """
    gain = np.asarray(force_gain_n_per_pa, dtype=float)
    n = gain.shape[-1]
    mc, ni = contact_dim(model), normal_index(model)
    s = np.zeros((*gain.shape[:-1], n * mc, n))
    idx = np.arange(n)
    s[..., idx * mc + ni, idx] = gain
    return s


def _twist_scale(length_m: ArrayLike) -> FloatArray:
    length = np.asarray(length_m, dtype=float)
    d = np.ones((*length.shape, 6))
    d[..., 3:] = 1.0 / length[..., None]
    return d


def head_compliance(
    g: FloatArray, k_diag: FloatArray, length_m: ArrayLike, rcond: float = 1e-10
) -> tuple[FloatArray, FloatArray, IntArray]:
    """Head stiffness ``H = G K Gᵀ`` and compliance ``H⁺``; batched.

    Parameters
    ----------
    g : ndarray, shape (..., 6, N)
    k_diag : ndarray, shape (..., N)
    length_m : float or ndarray (...)
        Characteristic length [m]; the pseudo-inverse is taken in the commensurate metric
        (wrench (f; m/L), twist (v/L; ω)) so its cut-off does not depend on units.
    rcond : float

    Returns
    -------
    stiffness : ndarray, shape (..., 6, 6)
        [N/m, N/rad; N, N·m/rad] blocks.
    compliance : ndarray, shape (..., 6, 6)
        ``H⁻¹`` (pseudo-inverse when singular).
    rank : ndarray of int, shape (...)
    """
    h = (g * k_diag[..., None, :]) @ np.swapaxes(g, -1, -2)
    d = _twist_scale(length_m)
    hs = d[..., :, None] * h * d[..., None, :]
    lam, vec = np.linalg.eigh(hs)  # H_s is symmetric positive semi-definite
    keep = lam > rcond * np.max(lam, axis=-1, keepdims=True)
    linv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    hs_pinv = (vec * linv[..., None, :]) @ np.swapaxes(vec, -1, -2)
    comp: FloatArray = d[..., :, None] * hs_pinv * d[..., None, :]
    rank: IntArray = np.sum(keep, axis=-1)
    return h, comp, rank


def manipulation_map(
    g: FloatArray, k_diag: FloatArray, s: FloatArray, length_m: ArrayLike
) -> FloatArray:
    """Compliant manipulation map ``M = (G K Gᵀ)⁻¹ G S`` (..., 6, n) [m/Pa, rad/Pa]; batched."""
    gf = np.asarray(g, dtype=float)
    return _manipulation_from_blocked(gf, k_diag, gf @ s, length_m)


def manipulation_map_from_gains(
    g: FloatArray,
    k_diag: FloatArray,
    force_gain_n_per_pa: ArrayLike,
    model: str,
    length_m: ArrayLike,
) -> FloatArray:
    """:func:`manipulation_map` with ``S`` given by its gains (batched screening fast path).

    ``G S`` is then a column selection of ``G`` (the normal columns) times the gains.
    """
    gf = np.asarray(g, dtype=float)
    mc, ni = contact_dim(model), normal_index(model)
    gs = gf[..., :, ni::mc] * np.asarray(force_gain_n_per_pa, dtype=float)[..., None, :]
    return _manipulation_from_blocked(gf, k_diag, gs, length_m)


def _manipulation_from_blocked(
    g: FloatArray, k_diag: FloatArray, gs: FloatArray, length_m: ArrayLike
) -> FloatArray:
    h = (g * k_diag[..., None, :]) @ np.swapaxes(g, -1, -2)
    d = _twist_scale(length_m)
    hs = d[..., :, None] * h * d[..., None, :]
    rhs = d[..., :, None] * gs
    # Fast path for screening many layouts: Cholesky proves H_s positive definite; layouts whose
    # factor has a pivot below 1e-5 of the largest (condition ≳ 1e10) or that fail to factor get
    # the pseudo-inverse of head_compliance instead.
    try:
        chol = np.linalg.cholesky(hs)
        diag = np.diagonal(chol, axis1=-2, axis2=-1)
        bad = np.min(diag, axis=-1) < 1e-5 * np.max(diag, axis=-1)
        factored = True
    except np.linalg.LinAlgError:
        factored, bad = False, np.ones(hs.shape[:-2], dtype=bool)
    if factored and not np.any(bad):
        solved: FloatArray = d[..., :, None] * np.linalg.solve(hs, rhs)
        return solved
    _, comp, _ = head_compliance(g, k_diag, length_m)
    out = comp @ gs
    if factored:
        good = ~bad
        out[good] = (d[..., :, None] * np.linalg.solve(hs, rhs))[good]
    return out


@dataclass(frozen=True)
class LinearModel:
    """The linearised compliant model at an operating point.

    Attributes
    ----------
    stiffness_diag : ndarray, shape (N,)
        Diagonal of ``K`` (contact frames), N = n·m_c.
    actuation : ndarray, shape (N, n)
        ``S`` [N/Pa] (normal rows) .
    head_stiffness : ndarray, shape (6, 6)
        ``G K Gᵀ``.
    head_compliance : ndarray, shape (6, 6)
        ``(G K Gᵀ)⁻¹`` [m/N, …]; pseudo-inverse if singular.
    manipulation : ndarray, shape (6, n)
        ``M`` [m/Pa; rad/Pa].
    internal_force_map : ndarray, shape (N, n)
        ``(I − K Gᵀ (G K Gᵀ)⁻¹ G) S`` [N/Pa, N·m/Pa].
    blocked_wrench_map : ndarray, shape (6, n)
        ``G S``: the wrench the valves apply to a head held fixed [N/Pa; N·m/Pa].
    stiffness_rank : int
        Rank of ``G K Gᵀ`` (< 6: the head is not held elastically in every direction).
    unresisted : tuple of str
        Twists with no elastic restoring wrench.
    """

    stiffness_diag: FloatArray
    actuation: FloatArray
    head_stiffness: FloatArray
    head_compliance: FloatArray
    manipulation: FloatArray
    internal_force_map: FloatArray
    blocked_wrench_map: FloatArray
    stiffness_rank: int
    unresisted: tuple[str, ...]


def linear_model(
    g: FloatArray,
    model: str,
    normal_stiffness_n_per_m: ArrayLike,
    force_gain_n_per_pa: ArrayLike,
    contact_radius_m: ArrayLike,
    length_m: float,
    tangential_ratio: float = TANGENTIAL_RATIO,
    torsion_factor: float = TORSION_FACTOR,
) -> LinearModel:
    """Build ``K``, ``S``, ``M``, the head compliance and the internal-force map of one layout.

    Parameters
    ----------
    g : ndarray, shape (6, n·m_c)
        Grasp matrix at the operating point.
    model : str
    normal_stiffness_n_per_m, force_gain_n_per_pa, contact_radius_m : array_like, shape (n,)
        From the actuator model at the operating pressures and standoffs.
    length_m : float
        Characteristic length [m].

    Returns
    -------
    LinearModel
    """
    k = contact_stiffness(
        normal_stiffness_n_per_m, contact_radius_m, model, tangential_ratio, torsion_factor
    )
    s = actuation_matrix(force_gain_n_per_pa, model)
    h, comp, rank = head_compliance(g, k, length_m)
    gs = g @ s
    m = comp @ gs
    internal = s - (k[:, None] * g.T) @ m
    unresisted: tuple[str, ...] = ()
    if int(rank) < 6:
        d = _twist_scale(length_m)
        hs = d[:, None] * h * d[None, :]
        u, sv, _ = np.linalg.svd(hs, hermitian=True)
        null = u[:, sv <= 1e-10 * sv[0]] * d[:, None]
        unresisted = describe_directions(null, length_m, "twist")
    return LinearModel(k, s, h, comp, m, internal, gs, int(rank), unresisted)
