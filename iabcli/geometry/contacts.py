"""Contacts of IABs with the head: cast each IAB's inflation ray onto the head surface.

An IAB with base centre ``mount`` and unit inflation direction ``axis`` touches the head where
the ray ``mount + s * axis`` (s > 0) first meets the surface. There we report the contact
point, the *inward* unit normal (the direction the IAB pushes, docs/conventions.md, "Contacts"), a
contact frame, the standoff s and the head's principal curvatures.

Contact frame (deterministic tangent choice)
--------------------------------------------
The frame R_i has columns (x, y, z): z = inward unit normal; x = the head's superior axis
+y = (0, 1, 0) projected onto the tangent plane and normalised; y = z cross x (right-handed).
Where the normal is within ~0.06 deg of +-y (the vertex or the chin underside seen exactly
along y, |n_y| > 1 - 5e-7) the patient's-left axis +x is projected instead. +y is the
reference because the IAB sites of a head support (neck, occiput, forehead, chin, temples) have
normals nearly perpendicular to it, so x is well conditioned and points "up the head" there.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .arrays import BoolArray, FloatArray, IntArray
from .head import HeadModel, _frozen

__all__ = [
    "ON_SURFACE_TOLERANCE_M",
    "ContactError",
    "Contacts",
    "SiteContacts",
    "SiteStatus",
    "contact_frames",
    "contacts_from_rays",
    "site_contacts",
]

#: A mount closer than this to the head surface (along its axis) counts as lying on it, m.
ON_SURFACE_TOLERANCE_M = 1e-6

_REFERENCE_AXIS = np.array([0.0, 1.0, 0.0])
_FALLBACK_AXIS = np.array([1.0, 0.0, 0.0])
_PARALLEL_LIMIT = 1e-3  # |tangent projection of the reference| below this -> fallback


class ContactError(ValueError):
    """An IAB has no valid contact with the head.

    Attributes
    ----------
    index : int
        Position of the IAB in the input arrays (the layout's ``iabs`` list).
    iab_id : str
        The IAB's id.
    reason : str
        What is wrong, without the IAB's name (e.g. "ray misses the head").

    ``str(err)`` is ``"IAB '<id>' <reason>"``, e.g. ``"IAB 'neck-L' ray misses the head"``.
    """

    def __init__(self, index: int, iab_id: str, message: str):
        self.index = int(index)
        self.iab_id = str(iab_id)
        self.reason = message
        super().__init__(f"IAB '{self.iab_id}' {message}")


class SiteStatus(enum.IntEnum):
    """Outcome of casting one site's ray onto the head."""

    OK = 0
    MISSES = 1  #: the ray does not meet the head
    INSIDE = 2  #: the mount lies inside the head
    ON_SURFACE = 3  #: the mount lies on the head surface (standoff ~ 0)
    BAD_AXIS = 4  #: the axis is zero or not finite


_REASONS = {
    SiteStatus.MISSES: "ray misses the head",
    SiteStatus.INSIDE: "mount lies inside the head",
    SiteStatus.ON_SURFACE: "mount lies on the head surface (standoff 0); it needs a standoff > 0",
    SiteStatus.BAD_AXIS: "axis must be a finite non-zero vector",
}


def contact_frames(inward_normals: ArrayLike) -> FloatArray:
    """Contact frames from inward normals (deterministic tangent choice, see module doc).

    Parameters
    ----------
    inward_normals : array_like, shape (..., 3)
        Unit inward normals.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rotation matrices whose columns are (x tangent, y tangent, z = inward normal).
    """
    z = np.asarray(inward_normals, dtype=float)
    shape = z.shape[:-1]
    z = z.reshape(-1, 3)
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    x = _REFERENCE_AXIS - (z @ _REFERENCE_AXIS)[:, None] * z
    xn = np.linalg.norm(x, axis=1)
    weak = xn < _PARALLEL_LIMIT
    if np.any(weak):
        x[weak] = _FALLBACK_AXIS - (z[weak] @ _FALLBACK_AXIS)[:, None] * z[weak]
        xn[weak] = np.linalg.norm(x[weak], axis=1)
    x /= xn[:, None]
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2).reshape((*shape, 3, 3))


@dataclass(frozen=True)
class SiteContacts:
    """Contacts of many candidate sites (any leading batch shape ``B``), never raising.

    Every array field is NaN where ``status != SiteStatus.OK``.

    Attributes
    ----------
    status : ndarray of int, shape B
        :class:`SiteStatus` codes.
    mounts_m : ndarray, shape B + (3,)
        Mount (IAB base centre) positions, m.
    axes : ndarray, shape B + (3,)
        Unit inflation directions.
    points_m : ndarray, shape B + (3,)
        Contact points on the head surface, m.
    normals : ndarray, shape B + (3,)
        Inward unit surface normals at the contacts.
    frames : ndarray, shape B + (3, 3)
        Contact frames, columns (x, y, z = inward normal).
    standoff_m : ndarray, shape B
        Distance from the mount to the contact along the axis, m.
    axis_normal_cos : ndarray, shape B
        cos of the angle between the axis and the inward normal (1 = head-on, ~0 = grazing).
    k1, k2 : ndarray, shape B
        Principal curvatures of the head at the contact, 1/m, convex-positive, k1 >= k2.
    d1, d2 : ndarray, shape B + (3,)
        Unit principal directions (tangent to the head).
    """

    status: IntArray
    mounts_m: FloatArray
    axes: FloatArray
    points_m: FloatArray
    normals: FloatArray
    frames: FloatArray
    standoff_m: FloatArray
    axis_normal_cos: FloatArray
    k1: FloatArray
    k2: FloatArray
    d1: FloatArray
    d2: FloatArray

    @property
    def ok(self) -> BoolArray:
        """Boolean mask of sites with a valid contact, shape B."""
        ok: BoolArray = self.status == SiteStatus.OK
        return ok


@dataclass(frozen=True)
class Contacts:
    """Contacts of the n IABs of one layout with the head (all fields valid).

    Attributes
    ----------
    ids : tuple of str, length n
        IAB ids, in input order.
    mounts_m : ndarray, shape (n, 3)
        Mount positions, m (head frame).
    axes : ndarray, shape (n, 3)
        Unit inflation directions.
    points_m : ndarray, shape (n, 3)
        Contact points on the head surface, m.
    normals : ndarray, shape (n, 3)
        Inward unit surface normals at the contacts (the direction each IAB pushes).
    frames : ndarray, shape (n, 3, 3)
        Contact frames R_i, columns (x tangent, y tangent, z = inward normal); see the
        module docstring for the tangent choice.
    standoff_m : ndarray, shape (n,)
        Distance from mount to contact along the unit axis, m.
    axis_normal_cos : ndarray, shape (n,)
        cos of the angle between axis and inward normal.
    k1, k2 : ndarray, shape (n,)
        Principal curvatures of the head at the contacts, 1/m, convex-positive, k1 >= k2.
    d1, d2 : ndarray, shape (n, 3)
        Unit principal directions.
    """

    ids: tuple[str, ...]
    mounts_m: FloatArray
    axes: FloatArray
    points_m: FloatArray
    normals: FloatArray
    frames: FloatArray
    standoff_m: FloatArray
    axis_normal_cos: FloatArray
    k1: FloatArray
    k2: FloatArray
    d1: FloatArray
    d2: FloatArray

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def curvature_forms(self) -> FloatArray:
        """Head curvature form in each contact frame's tangent basis (x, y), shape (n, 2, 2), 1/m.

        K_i = sum_j k_j (e_j e_j^T) with e_j the principal directions expressed in (x_i, y_i);
        convex-positive (Montana's curvature form of the head at the contact, eqs 39-47).
        """
        xy = self.frames[:, :, :2]  # (n, 3, 2)
        e1 = np.einsum("nij,ni->nj", xy, self.d1)
        e2 = np.einsum("nij,ni->nj", xy, self.d2)
        forms: FloatArray = (
            self.k1[:, None, None] * e1[:, :, None] * e1[:, None, :]
            + self.k2[:, None, None] * e2[:, :, None] * e2[:, None, :]
        )
        return forms


def site_contacts(head: HeadModel, mounts_m: ArrayLike, axes: ArrayLike) -> SiteContacts:
    """Cast the rays of many sites onto the head at once; failures are reported, not raised.

    Parameters
    ----------
    head : HeadModel
        Ellipsoid or mesh head.
    mounts_m : array_like, shape B + (3,)
        Mount positions (IAB base centres), m, head frame; B any batch shape, e.g. (n,) for
        one layout or (m, n) for m layouts.
    axes : array_like, shape B + (3,)
        Inflation directions (towards the head; normalised here).

    Returns
    -------
    SiteContacts
        Per-site status and contact data (NaN where the status is not OK).
    """
    mounts = np.asarray(mounts_m, dtype=float)
    ax = np.asarray(axes, dtype=float)
    if mounts.shape[-1:] != (3,) or ax.shape != mounts.shape:
        raise ValueError(
            f"mounts_m and axes must both have shape (..., 3), got {mounts.shape} and {ax.shape}"
        )
    shape = mounts.shape[:-1]
    o = mounts.reshape(-1, 3)
    d = ax.reshape(-1, 3)
    count = len(o)
    status = np.full(count, SiteStatus.OK, dtype=np.int64)
    norm = np.linalg.norm(d, axis=1)
    good_axis = np.isfinite(norm) & (norm > 0.0) & np.all(np.isfinite(o), axis=1)
    status[~good_axis] = SiteStatus.BAD_AXIS
    unit = np.full_like(d, np.nan)
    unit[good_axis] = d[good_axis] / norm[good_axis, None]

    points = np.full((count, 3), np.nan)
    normals = np.full((count, 3), np.nan)
    frames = np.full((count, 3, 3), np.nan)
    standoff = np.full(count, np.nan)
    cosines = np.full(count, np.nan)
    k1 = np.full(count, np.nan)
    k2 = np.full(count, np.nan)
    d1 = np.full((count, 3), np.nan)
    d2 = np.full((count, 3), np.nan)

    live = np.flatnonzero(good_axis)
    if len(live):
        inside = head.contains(o[live])
        status[live[inside]] = SiteStatus.INSIDE
        live = live[~inside]
    if len(live):
        # Cast from a point ON_SURFACE_TOLERANCE_M behind the mount, so that a mount on the
        # surface shows up as a hit at |s| < tolerance instead of the far side of the head.
        tol = ON_SURFACE_TOLERANCE_M
        hits = head.ray_cast(o[live] - tol * unit[live], unit[live])
        status[live[~hits.hit]] = SiteStatus.MISSES
        near = hits.hit & (hits.t_m - tol < tol)
        status[live[near]] = SiteStatus.ON_SURFACE
        keep = hits.hit & ~near
        idx = live[keep]
        if len(idx):
            points[idx] = hits.points_m[keep]
            inward = -hits.normals[keep]
            normals[idx] = inward
            frames[idx] = contact_frames(inward)
            standoff[idx] = hits.t_m[keep] - tol
            cosines[idx] = np.sum(unit[idx] * inward, axis=1)
            curv = head.principal_curvatures(points[idx])
            k1[idx], k2[idx], d1[idx], d2[idx] = curv.k1, curv.k2, curv.d1, curv.d2

    def out(a: FloatArray, tail: tuple[int, ...] = ()) -> FloatArray:
        return _frozen(a.reshape(shape + tail))

    return SiteContacts(
        status=_frozen(status.reshape(shape)),
        mounts_m=out(o.copy(), (3,)),
        axes=out(unit, (3,)),
        points_m=out(points, (3,)),
        normals=out(normals, (3,)),
        frames=out(frames, (3, 3)),
        standoff_m=out(standoff),
        axis_normal_cos=out(cosines),
        k1=out(k1),
        k2=out(k2),
        d1=out(d1, (3,)),
        d2=out(d2, (3,)),
    )


def contacts_from_rays(
    head: HeadModel, mounts_m: ArrayLike, axes: ArrayLike, ids: Sequence[str]
) -> Contacts:
    """Contacts of one layout's IABs with the head.

    Parameters
    ----------
    head : HeadModel
        Ellipsoid or mesh head.
    mounts_m : array_like, shape (n, 3)
        IAB base centres, m, head frame.
    axes : array_like, shape (n, 3)
        Inflation directions, towards the head (normalised here).
    ids : sequence of str, length n
        IAB ids (used in error messages).

    Returns
    -------
    Contacts

    Raises
    ------
    ContactError
        For the first IAB (in input order) whose ray misses the head, whose mount lies inside
        the head or on its surface, or whose axis is zero / not finite; e.g.
        ``IAB 'neck-L' ray misses the head``, ``IAB 'chin' mount lies inside the head``.
    ValueError
        If the array shapes and the number of ids disagree.
    """
    mounts = np.asarray(mounts_m, dtype=float)
    ax = np.asarray(axes, dtype=float)
    ids = tuple(str(i) for i in ids)
    if (
        mounts.ndim != 2
        or mounts.shape[1] != 3
        or ax.shape != mounts.shape
        or len(ids) != len(mounts)
    ):
        raise ValueError(
            f"need mounts_m (n, 3), axes (n, 3) and n ids; got {mounts.shape}, {ax.shape}, {len(ids)} ids"
        )
    sites = site_contacts(head, mounts, ax)
    bad = np.flatnonzero(sites.status != SiteStatus.OK)
    if len(bad):
        i = int(bad[0])
        raise ContactError(i, ids[i], _REASONS[SiteStatus(int(sites.status[i]))])
    return Contacts(
        ids=ids,
        mounts_m=sites.mounts_m,
        axes=sites.axes,
        points_m=sites.points_m,
        normals=sites.normals,
        frames=sites.frames,
        standoff_m=sites.standoff_m,
        axis_normal_cos=sites.axis_normal_cos,
        k1=sites.k1,
        k2=sites.k2,
        d1=sites.d1,
        d2=sites.d2,
    )
