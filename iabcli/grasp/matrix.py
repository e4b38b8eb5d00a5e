"""Grasp matrix, selection matrices, Plücker lines and grasp classes (paper eqs 32, 66–71).

Conventions (docs/conventions.md): head frame with origin at the head reference point; wrenches are
``(f; m)`` with moments about that origin, twists ``(v; ω)``. Contact frame ``i`` is given by the
columns of ``frames[i]`` = (x tangent, y tangent, z = inward normal); its contact force is expressed
in that frame, with components per contact model:

=====================  ===  ==========================
model                  m_c  components
=====================  ===  ==========================
``soft-finger``        4    (f_x, f_y, f_n, m_n)
``point-with-friction`` 3   (f_x, f_y, f_n)
``frictionless``       1    (f_n)
=====================  ===  ==========================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..geometry.arrays import FloatArray, IntArray
from .contact_model import ContactModel, check_model

# check_model is re-exported: closure, analysis and operating import it from here.
__all__ = [
    "CONTACT_MODELS",
    "TWIST_NAMES",
    "WRENCH_NAMES",
    "GraspClasses",
    "actuation_jacobian",
    "axis_words",
    "characteristic_length_m",
    "check_model",
    "contact_dim",
    "describe_directions",
    "grasp_classes",
    "grasp_matrix",
    "grasp_null_space",
    "grasp_rank",
    "normal_index",
    "null_space",
    "plucker_lines",
    "selection_matrix",
    "skew",
    "unresisted_twists",
]

#: The contact model names, in :class:`ContactModel` order.
CONTACT_MODELS = tuple(m.value for m in ContactModel)

#: Anatomical names of the six head-frame twist / wrench coordinates (IEC 61217).
TWIST_NAMES = (
    "translation along x (left–right)",
    "translation along y (superior–inferior)",
    "translation along z (anterior–posterior)",
    "rotation about x (left–right axis)",
    "rotation about y (superior axis)",
    "rotation about z (anterior axis)",
)
WRENCH_NAMES = (
    "force along x (left–right)",
    "force along y (superior–inferior)",
    "force along z (anterior–posterior)",
    "moment about x (left–right axis)",
    "moment about y (superior axis)",
    "moment about z (anterior axis)",
)


def _fmt_vec(x: FloatArray) -> str:
    return "(" + ", ".join(f"{c:.2f}" for c in x) + ")"


_AXIS_WORDS = ("x (left–right)", "y (superior–inferior)", "z (anterior–posterior)")


def contact_dim(model: str) -> int:
    """Number of force components ``m_c`` transmitted by one contact of ``model``."""
    return check_model(model).dim


def normal_index(model: str) -> int:
    """Index of the normal force ``f_n`` inside one contact's force block."""
    return check_model(model).normal_index


def selection_matrix(model: str) -> FloatArray:
    """Selection matrix ``B_i`` of a contact model (paper eq 32, 66).

    Parameters
    ----------
    model
        ``"soft-finger"``, ``"point-with-friction"`` or ``"frictionless"``.

    Returns
    -------
    ndarray, shape (6, m_c)
        Maps the transmitted components (contact frame) to the local contact wrench
        ``(f; m)`` expressed in the contact frame.

    Notes
    -----
    Paper eq 32 writes the soft finger as ``diag(I, n)`` acting on ``(f, τ)``; in the contact frame
    the normal is ``e_z``, so ``B = [[I_3, 0], [0, e_z]]``.
    """
    m = check_model(model)
    if m == ContactModel.SOFT_FINGER:
        b = np.zeros((6, 4))
        b[0:3, 0:3] = np.eye(3)
        b[5, 3] = 1.0
    elif m == ContactModel.POINT_WITH_FRICTION:
        b = np.zeros((6, 3))
        b[0:3, 0:3] = np.eye(3)
    else:
        b = np.zeros((6, 1))
        b[2, 0] = 1.0
    return b


def skew(v: FloatArray) -> FloatArray:
    """Cross-product matrices ``v̂`` with ``v̂ w = v × w``; shape (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def grasp_matrix(points_m: FloatArray, frames: FloatArray, model: str) -> FloatArray:
    """Grasp matrix ``G`` mapping contact forces to the head wrench (paper eqs 66–67).

    Parameters
    ----------
    points_m : ndarray, shape (..., n, 3)
        Contact points in the head frame [m]; leading axes are layouts.
    frames : ndarray, shape (..., n, 3, 3)
        Contact frames; columns (x tangent, y tangent, z inward normal), orthonormal.
    model
        Contact model.

    Returns
    -------
    ndarray, shape (..., 6, n·m_c)
        ``G = [G_1 … G_n]``, ``G_i = [[R_i, 0], [ĉ_i R_i, R_i]] B_i``; wrench (f [N]; m [N·m])
        about the head origin from the stacked contact forces.

    Notes
    -----
    The paper's eq 66 omits the rotation ``R_i`` of the contact frame (it writes
    ``[[I, 0], [ŵ(r), I]] B_i``); with forces expressed in contact frames it is required.
    """
    c = np.asarray(points_m, dtype=float)
    r = np.asarray(frames, dtype=float)
    m = check_model(model)
    # G_i = [[R B_f], [ĉ R B_f + R B_m]] with B = [B_f; B_m]; built column by column (the
    # selections only pick frame columns), which is much cheaper than forming the adjoint.
    n = c.shape[-2]
    cols = (0, 1, 2) if m != ContactModel.FRICTIONLESS else (2,)
    mc = contact_dim(m)
    out = np.zeros((*c.shape[:-2], 6, n, mc))  # contiguous: reshapes for free
    ct = np.swapaxes(c, -1, -2)  # (..., 3, n)
    for j, col in enumerate(cols):
        rc = r[..., :, :, col]  # (..., n, 3)
        rt = np.swapaxes(rc, -1, -2)  # (..., 3, n)
        out[..., 0:3, :, j] = rt
        out[..., 3, :, j] = ct[..., 1, :] * rt[..., 2, :] - ct[..., 2, :] * rt[..., 1, :]
        out[..., 4, :, j] = ct[..., 2, :] * rt[..., 0, :] - ct[..., 0, :] * rt[..., 2, :]
        out[..., 5, :, j] = ct[..., 0, :] * rt[..., 1, :] - ct[..., 1, :] * rt[..., 0, :]
    if m == ContactModel.SOFT_FINGER:
        out[..., 3:6, :, 3] = np.swapaxes(r[..., :, :, 2], -1, -2)
    return out.reshape((*c.shape[:-2], 6, n * mc))


def characteristic_length_m(points_m: FloatArray) -> FloatArray:
    """RMS distance of the contacts from the head origin [m]; shape (..., n, 3) -> (...).

    Used to make wrenches ``(f; m/L)`` and twists ``(v/L; ω)`` commensurate, so that ranks and
    condition numbers do not depend on the unit of length.
    """
    c = np.asarray(points_m, dtype=float)
    rms: FloatArray = np.sqrt(np.mean(np.sum(c * c, axis=-1), axis=-1))
    return rms


def _wrench_scaling(length_m: ArrayLike) -> FloatArray:
    length = np.asarray(length_m, dtype=float)
    s = np.ones((*length.shape, 6))
    s[..., 3:] = 1.0 / np.maximum(length, 1e-300)[..., None]
    return s


def grasp_rank(g: FloatArray, length_m: ArrayLike, rtol: float = 1e-9) -> IntArray:
    """Rank of ``G`` with moments scaled by ``1/length_m``; batched over leading axes.

    Parameters
    ----------
    g : ndarray, shape (..., 6, N)
    length_m : float or ndarray, shape (...)
        Characteristic length [m] (see :func:`characteristic_length_m`).
    rtol
        Singular values below ``rtol · σ_max`` count as zero.

    Returns
    -------
    ndarray of int, shape (...)
    """
    gs = g * _wrench_scaling(length_m)[..., :, None]
    sv = np.linalg.svd(gs, compute_uv=False)
    rank: IntArray = np.sum(sv > rtol * np.maximum(sv[..., :1], 1e-300), axis=-1)
    return rank


def null_space(a: FloatArray, rtol: float = 1e-9) -> FloatArray:
    """Orthonormal basis of the null space of ``a`` (shape (r, N)) -> (N, N − rank)."""
    a = np.asarray(a, dtype=float)
    _u, s, vt = np.linalg.svd(a)
    tol = rtol * (s[0] if s.size else 0.0)
    rank = int(np.sum(s > tol))
    return vt[rank:].T.copy()


def grasp_null_space(g: FloatArray, length_m: float, rtol: float = 1e-9) -> FloatArray:
    """Orthonormal basis of 𝒩(G) (the internal forces, paper §VI-A); (6, N) -> (N, N − rank)."""
    return null_space(g * _wrench_scaling(length_m)[:, None], rtol)


def unresisted_twists(g: FloatArray, length_m: float, rtol: float = 1e-9) -> FloatArray:
    """Basis of 𝒩(Gᵀ) as physical twists ``(v [m/s]; ω [rad/s])``, shape (6, d).

    These head motions move no contact coordinate; no contact force can resist them.
    Returned columns are normalised in the scaled metric ``(v/L; ω)``.
    """
    s = _wrench_scaling(length_m)
    # Gᵀ ξ = 0 with ξ = (v; ω);  scaled wrench rows ↔ scaled twist (v/L... ) is the same scaling.
    basis = null_space((g * s[:, None]).T, rtol)  # in the dual (scaled-wrench) coordinates
    # If Gs = S G with S = diag(1, 1/L), then Gsᵀ η = 0 ⇔ Gᵀ (S η) = 0.
    twist: FloatArray = s[:, None] * basis
    return twist


def plucker_lines(points_m: FloatArray, normals: FloatArray) -> FloatArray:
    """Plücker lines of the contact normals: rows ``(n_iᵀ, (c_i × n_i)ᵀ)``.

    Parameters
    ----------
    points_m : ndarray, shape (..., n, 3)
        Contact points [m].
    normals : ndarray, shape (..., n, 3)
        Inward unit normals.

    Returns
    -------
    ndarray, shape (..., n, 6)
        The inverse Jacobian of the in-parallel mechanism: the normal approach speed of contact
        ``i`` under a head twist ``(v; ω)`` is ``row_i · (v; ω)`` (docs/architecture.md, "Modelling decisions": grasp).
    """
    c = np.asarray(points_m, dtype=float)
    nrm = np.asarray(normals, dtype=float)
    return np.concatenate([nrm, np.cross(c, nrm)], axis=-1)


def actuation_jacobian(frames: FloatArray, model: str, axes: ArrayLike | None = None) -> FloatArray:
    """Hand Jacobian ``J`` (paper eqs 64–65, 70): actuator rates -> contact twists (contact frame).

    Each IAB is a one-input actuator; a unit inflation rate moves its dome along its axis.

    Parameters
    ----------
    frames : ndarray, shape (n, 3, 3)
    model
    axes : ndarray, shape (n, 3), optional
        Inflation directions (unit, towards the head); the contact normals when omitted.

    Returns
    -------
    ndarray, shape (n·m_c, n)
        Block diagonal; block ``i`` is ``B_iᵀ (R_iᵀ a_i; 0)``.
    """
    r = np.asarray(frames, dtype=float)
    n = r.shape[0]
    a = r[:, :, 2] if axes is None else np.asarray(axes, dtype=float)
    b = selection_matrix(model)
    mc = b.shape[1]
    local = np.einsum("nji,nj->ni", r, a)  # R_iᵀ a_i, (n, 3)
    twist = np.concatenate([local, np.zeros((n, 3))], axis=1)
    blocks = twist @ b  # (n, m_c)
    j = np.zeros((n * mc, n))
    for i in range(n):
        j[i * mc : (i + 1) * mc, i] = blocks[i]
    return j


def describe_directions(
    basis: FloatArray, length_m: float, kind: str = "twist", tol: float = 1e-6
) -> tuple[str, ...]:
    """Name the directions spanned by ``basis`` in anatomical words.

    Parameters
    ----------
    basis : ndarray, shape (6, d)
        Twists ``(v; ω)`` or wrenches ``(f; m)`` spanning a subspace (any basis).
    length_m
        Characteristic length [m] that makes translation and rotation commensurate.
    kind
        ``"twist"`` or ``"wrench"``.
    tol
        A coordinate axis whose projection onto the subspace has norm ≥ 1 − tol is named alone.

    Returns
    -------
    tuple of str
        One entry per dimension: coordinate axes first (``"rotation about y (superior axis)"``),
        then any remaining combined directions (``"rotation about (0.71, 0.00, 0.71)"``,
        ``"screw: translation along (…) with rotation about (…)"``).
    """
    b = np.asarray(basis, dtype=float)
    if b.ndim != 2 or b.shape[1] == 0:
        return ()
    s = _wrench_scaling(length_m) if kind == "wrench" else 1.0 / _wrench_scaling(length_m)
    # Twists scale as (v/L; ω), wrenches as (f; m/L).
    q, _ = np.linalg.qr(b * s[:, None])
    sv = np.linalg.svd(q, compute_uv=False)
    q = q[:, sv > 1e-12] if sv.size else q
    names = TWIST_NAMES if kind == "twist" else WRENCH_NAMES
    out: list[str] = []
    found = []
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1.0
        if np.linalg.norm(q.T @ e) >= 1.0 - tol:
            out.append(names[j])
            found.append(e)
    dim = q.shape[1]
    if found:
        # What is left of the subspace once the named axes are removed has dimension
        # dim − k exactly: keep that many leading singular directions of the residue. A
        # threshold would also count the √tol-sized residues each nearly-contained axis leaves,
        # and name more directions than the subspace has.
        out, found = out[:dim], found[:dim]
        f = np.array(found).T
        u, _, _ = np.linalg.svd(q - f @ (f.T @ q), full_matrices=False)
        rest = u[:, : dim - len(found)]
    else:
        rest = q
    lin, ang = (
        ("translation along", "rotation about")
        if kind == "twist"
        else ("force along", "moment about")
    )
    for k in range(rest.shape[1]):
        v = rest[:, k]
        t, w = v[:3], v[3:]
        nt, nw = float(np.linalg.norm(t)), float(np.linalg.norm(w))
        sign = 1.0 if (v[np.argmax(np.abs(v))] >= 0) else -1.0
        t, w = sign * t, sign * w
        if nw < 1e-6 * max(nt, 1e-300):
            out.append(f"{lin} {_fmt_vec(t / nt)}")
        elif nt < 1e-6 * nw:
            out.append(f"{ang} {_fmt_vec(w / nw)}")
        else:
            out.append(f"screw: {lin} {_fmt_vec(t / nt)} with {ang} {_fmt_vec(w / nw)}")
    return tuple(out)


def axis_words(index: int) -> str:
    """Anatomical name of head-frame axis ``index`` (0, 1, 2)."""
    return _AXIS_WORDS[index]


@dataclass(frozen=True)
class GraspClasses:
    """Grasp classes after Prattichizzo & Trinkle (Springer Handbook of Robotics, ch. 28).

    Attributes
    ----------
    rank_g : int
        Rank of ``G`` (moments scaled by the characteristic length).
    null_space_dim : int
        dim 𝒩(G): number of independent internal forces.
    graspable : bool
        𝒩(G) ≠ {0}: internal (squeeze) forces exist.
    indeterminate : bool
        𝒩(Gᵀ) ≠ {0} (rank G < 6): head twists that no contact detects or resists.
    unresisted : tuple of str
        Names of the twists spanning 𝒩(Gᵀ).
    redundant : bool
        𝒩(J) ≠ {0}: actuator motions that move no contact.
    defective : bool
        𝒩(Jᵀ) ≠ {0}: contact force components no actuator produces (friction reactions).
    hyperstatic : bool
        𝒩(G) ∩ 𝒩(Jᵀ) ≠ {0}: internal forces the actuators cannot generate; they are set by
        the contact compliance alone (statically indeterminate).
    hyperstatic_dim : int
    labels : tuple of str
        The classes that hold, e.g. ``("graspable", "defective", "hyperstatic")``.
    """

    rank_g: int
    null_space_dim: int
    graspable: bool
    indeterminate: bool
    unresisted: tuple[str, ...]
    redundant: bool
    defective: bool
    hyperstatic: bool
    hyperstatic_dim: int
    labels: tuple[str, ...]


def grasp_classes(
    g: FloatArray, j: FloatArray, length_m: float, rtol: float = 1e-9
) -> GraspClasses:
    """Classify a grasp from ``G`` (6, N) and the actuation Jacobian ``J`` (N, n_a).

    Notes
    -----
    Definitions (Prattichizzo & Trinkle 2008, Table 28.3) with the hand Jacobian replaced by
    :func:`actuation_jacobian` (one input per IAB): graspable 𝒩(G) ≠ 0; indeterminate 𝒩(Gᵀ) ≠ 0;
    redundant 𝒩(J) ≠ 0; defective 𝒩(Jᵀ) ≠ 0; hyperstatic 𝒩(G) ∩ 𝒩(Jᵀ) ≠ 0. The intersection is
    computed as the null space of the stacked ``[G_s; Jᵀ]``.
    """
    rank = int(grasp_rank(g, length_m, rtol))
    ng = g.shape[1] - rank
    nt = unresisted_twists(g, length_m, rtol)
    jn = null_space(j, rtol).shape[1]
    jtn = null_space(j.T, rtol).shape[1]
    gs = g * _wrench_scaling(length_m)[:, None]
    jt = j.T / max(float(np.linalg.norm(j)), 1e-300) * max(float(np.linalg.norm(gs)), 1e-300)
    hyper = null_space(np.vstack([gs, jt]), rtol).shape[1]
    labels = []
    flags = {
        "graspable": ng > 0,
        "indeterminate": rank < 6,
        "redundant": jn > 0,
        "defective": jtn > 0,
        "hyperstatic": hyper > 0,
    }
    for k in ("graspable", "indeterminate", "redundant", "defective", "hyperstatic"):
        if flags[k]:
            labels.append(k)
    return GraspClasses(
        rank_g=rank,
        null_space_dim=ng,
        graspable=flags["graspable"],
        indeterminate=flags["indeterminate"],
        unresisted=describe_directions(nt, length_m, "twist"),
        redundant=flags["redundant"],
        defective=flags["defective"],
        hyperstatic=flags["hyperstatic"],
        hyperstatic_dim=hyper,
        labels=tuple(labels),
    )
