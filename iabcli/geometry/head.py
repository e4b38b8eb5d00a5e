"""Head models: an analytic ellipsoid and a closed triangle mesh.

Both models live in the head frame (IEC 61217 patient coordinates: +x towards the patient's
left, +y superior, +z anterior; origin at the head reference point; metres) and share one
interface, :class:`HeadModel`: ray casting, inside test, outward surface normals, principal
curvatures, volume, inertia about the head origin and a bounding radius.

Sign convention for curvature (both models): principal curvatures are measured against the
*outward* normal and are **positive where the surface is convex** (a sphere of radius R has
k1 = k2 = +1/R); k1 >= k2. Principal directions d1, d2 are unit tangent vectors with
(d1, d2, n_outward) right-handed.

Default head dimensions
-----------------------
:data:`DEFAULT_HEAD_SEMI_AXES_M` = (0.075, 0.100, 0.095) m: an adult head as an ellipsoid,
semi-axes 7.5 cm left-right (x), 10 cm superior-inferior (y) and 9.5 cm anterior-posterior
(z), i.e. head breadth 15 cm, height 20 cm, length 19 cm (typical adult anthropometry: head
breadth 14-16 cm, glabella-opisthocranion length 18-20 cm).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .arrays import BoolArray, FloatArray, IntArray

if TYPE_CHECKING:
    import trimesh

# trimesh and scipy.spatial are imported by the mesh head only: an ellipsoid head (most layouts)
# never pays for them.

__all__ = [
    "DEFAULT_HEAD_CENTRE_M",
    "DEFAULT_HEAD_SEMI_AXES_M",
    "Curvatures",
    "EllipsoidHead",
    "HeadModel",
    "HeadModelError",
    "MeshHead",
    "RayHits",
]

#: Adult head as an ellipsoid, semi-axes (x left-right, y superior-inferior, z anterior-posterior), m.
DEFAULT_HEAD_SEMI_AXES_M: tuple[float, float, float] = (0.075, 0.100, 0.095)
#: Default ellipsoid centre in the head frame, m (the head reference point is the centre).
DEFAULT_HEAD_CENTRE_M: tuple[float, float, float] = (0.0, 0.0, 0.0)

# Rays and points are processed in chunks so that (rays x faces) temporaries stay ~ tens of MB.
_PAIR_BUDGET = 400_000
# A quartic graph has 15 coefficients; 24 points keep the local fit over-determined.
_FIT_MIN_POINTS = 24

_Scalar = TypeVar("_Scalar", bound=np.generic)


class HeadModelError(ValueError):
    """A head model cannot be built (bad dimensions, unreadable or non-watertight mesh)."""


def _frozen(a: NDArray[_Scalar]) -> NDArray[_Scalar]:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _as_points(points: ArrayLike, name: str = "points") -> tuple[FloatArray, tuple[int, ...]]:
    p = np.asarray(points, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {p.shape}")
    return p.reshape(-1, 3), p.shape[:-1]


def _unit(v: FloatArray, name: str) -> FloatArray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    if not np.all(np.isfinite(norm)) or np.any(norm == 0.0):
        raise ValueError(f"{name} must be finite and non-zero")
    unit: FloatArray = v / norm
    return unit


def _tangent_basis(normals: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Any orthonormal tangent pair (t1, t2) with (t1, t2, n) right-handed; shapes (n, 3)."""
    # Pick the coordinate axis least aligned with n, so the cross product is well conditioned.
    helper = np.zeros_like(normals)
    helper[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    t1 = np.cross(helper, normals)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return t1, t2


def _principal_from_forms(
    first: FloatArray, second: FloatArray, t1: FloatArray, t2: FloatArray, n_out: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Principal curvatures/directions from the fundamental forms in a tangent basis.

    ``first`` (n, 2, 2) is the metric and ``second`` (n, 2, 2) the convex-positive second
    fundamental form, both in the parameter basis whose images are close to (t1, t2). Solves
    the generalised symmetric eigenproblem second v = k first v through a Cholesky factor.
    """
    chol = np.linalg.cholesky(first)
    chol_inv = np.linalg.inv(chol)
    sym = chol_inv @ second @ np.swapaxes(chol_inv, 1, 2)
    sym = 0.5 * (sym + np.swapaxes(sym, 1, 2))
    k, y = np.linalg.eigh(sym)  # ascending
    v = np.swapaxes(chol_inv, 1, 2) @ y  # parameter-space eigenvectors
    k1, k2 = k[:, 1], k[:, 0]
    d1 = v[:, 0, 1, None] * t1 + v[:, 1, 1, None] * t2
    d1 -= np.sum(d1 * n_out, axis=1, keepdims=True) * n_out
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    d2 = np.cross(n_out, d1)
    return k1, k2, d1, d2


@dataclass(frozen=True)
class RayHits:
    """First intersections of rays with a head surface.

    Attributes
    ----------
    hit : ndarray of bool, shape (...)
        True where the ray meets the surface at some t > 0.
    t_m : ndarray, shape (...)
        Distance along the *unit* ray direction to the first hit, m; ``inf`` on a miss.
    points_m : ndarray, shape (..., 3)
        Hit points in the head frame, m; NaN on a miss.
    normals : ndarray, shape (..., 3)
        Outward unit surface normals at the hits; NaN on a miss.

    Unpacks as ``hit, t_m, points_m, normals = head.ray_cast(o, d)``.
    """

    hit: BoolArray
    t_m: FloatArray
    points_m: FloatArray
    normals: FloatArray

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.hit, self.t_m, self.points_m, self.normals))


@dataclass(frozen=True)
class Curvatures:
    """Principal curvatures and directions at surface points (convex-positive, k1 >= k2).

    Attributes
    ----------
    k1, k2 : ndarray, shape (...)
        Principal curvatures, 1/m, k1 >= k2, positive where the surface is convex.
    d1, d2 : ndarray, shape (..., 3)
        Unit principal directions (tangent), (d1, d2, outward normal) right-handed.

    Unpacks as ``k1, k2, d1, d2 = head.principal_curvatures(p)``.
    """

    k1: FloatArray
    k2: FloatArray
    d1: FloatArray
    d2: FloatArray

    def __iter__(self) -> Iterator[FloatArray]:
        return iter((self.k1, self.k2, self.d1, self.d2))


class HeadModel:
    """Common interface of head models (all lengths in m, head frame).

    Methods taking points or rays accept any leading batch shape ``(..., 3)`` and return
    arrays with the same leading shape.
    """

    def ray_cast(self, origins_m: ArrayLike, directions: ArrayLike) -> RayHits:
        """First intersection (t > 0) of each ray ``origin + t * unit(direction)``.

        Parameters
        ----------
        origins_m : array_like, shape (..., 3)
            Ray origins, m.
        directions : array_like, shape (..., 3)
            Ray directions (any non-zero length; normalised internally).

        Returns
        -------
        RayHits
            ``hit`` (...), ``t_m`` (...) in m, ``points_m`` (..., 3), outward ``normals`` (..., 3).
        """
        o, shape = _as_points(origins_m, "origins_m")
        d, dshape = _as_points(directions, "directions")
        if dshape != shape:
            o, d = (
                x.reshape(-1, 3)
                for x in np.broadcast_arrays(o.reshape((*shape, 3)), d.reshape((*dshape, 3)))
            )
            shape = np.broadcast_shapes(shape, dshape)
        d = _unit(d, "directions")
        hit, t, p, n = self._ray_cast(o, d)
        return RayHits(
            hit=_frozen(hit.reshape(shape)),
            t_m=_frozen(t.reshape(shape)),
            points_m=_frozen(p.reshape((*shape, 3))),
            normals=_frozen(n.reshape((*shape, 3))),
        )

    def contains(self, points_m: ArrayLike) -> BoolArray:
        """Whether each point lies strictly inside the head.

        Parameters
        ----------
        points_m : array_like, shape (..., 3)
            Points in the head frame, m.

        Returns
        -------
        ndarray of bool, shape (...)
        """
        p, shape = _as_points(points_m, "points_m")
        return self._contains(p).reshape(shape)

    def normals(self, points_m: ArrayLike) -> FloatArray:
        """Outward unit surface normals at surface points.

        Parameters
        ----------
        points_m : array_like, shape (..., 3)
            Points on (or near) the surface, m. Off-surface points are first mapped onto the
            surface (see the subclass).

        Returns
        -------
        ndarray, shape (..., 3)
        """
        p, shape = _as_points(points_m, "points_m")
        return self._normals(p).reshape((*shape, 3))

    def principal_curvatures(self, points_m: ArrayLike) -> Curvatures:
        """Principal curvatures (convex-positive, 1/m) and directions at surface points.

        Parameters
        ----------
        points_m : array_like, shape (..., 3)
            Points on (or near) the surface, m.

        Returns
        -------
        Curvatures
            ``k1``, ``k2`` (...) in 1/m with k1 >= k2; ``d1``, ``d2`` (..., 3) unit tangents.
        """
        p, shape = _as_points(points_m, "points_m")
        if len(p) == 0:
            z = np.zeros(shape)
            return Curvatures(z, z.copy(), np.zeros((*shape, 3)), np.zeros((*shape, 3)))
        k1, k2, d1, d2 = self._curvatures(p)
        return Curvatures(
            k1=_frozen(k1.reshape(shape)),
            k2=_frozen(k2.reshape(shape)),
            d1=_frozen(d1.reshape((*shape, 3))),
            d2=_frozen(d2.reshape((*shape, 3))),
        )

    @property
    def volume_m3(self) -> float:
        """Enclosed volume, m^3."""
        raise NotImplementedError

    @property
    def centre_of_volume_m(self) -> FloatArray:
        """Centroid of the enclosed volume (centre of mass at uniform density), shape (3,), m."""
        raise NotImplementedError

    def _inertia_about_centroid_per_kg(self) -> FloatArray:
        raise NotImplementedError

    def inertia_tensor(self, mass_kg: float) -> FloatArray:
        """Inertia tensor of the solid head at uniform density, about the head origin.

        Parameters
        ----------
        mass_kg : float
            Head mass, kg (> 0).

        Returns
        -------
        ndarray, shape (3, 3)
            Inertia tensor in kg m^2, head-frame axes, about the origin (0, 0, 0) — not about
            the centre of mass; parallel-axis term m (|c|^2 I - c c^T) included.
        """
        mass_kg = float(mass_kg)
        if not np.isfinite(mass_kg) or mass_kg <= 0.0:
            raise ValueError(f"mass_kg must be positive and finite, got {mass_kg}")
        c = self.centre_of_volume_m
        shift = np.dot(c, c) * np.eye(3) - np.outer(c, c)
        inertia = mass_kg * (self._inertia_about_centroid_per_kg() + shift)
        symmetric: FloatArray = 0.5 * (inertia + inertia.T)
        return symmetric

    @property
    def bounding_radius_m(self) -> float:
        """Radius of a sphere about the head origin that contains the whole head, m."""
        raise NotImplementedError

    # -- subclass hooks on flat (n, 3) arrays -------------------------------------------------
    def _ray_cast(
        self, o: FloatArray, d: FloatArray
    ) -> tuple[BoolArray, FloatArray, FloatArray, FloatArray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _contains(self, p: FloatArray) -> BoolArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _normals(self, p: FloatArray) -> FloatArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _curvatures(
        self, p: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:  # pragma: no cover - abstract
        raise NotImplementedError


class EllipsoidHead(HeadModel):
    """Axis-aligned ellipsoid head, sum(((x - c) / a)^2) = 1.

    Parameters
    ----------
    semi_axes_m : array_like, shape (3,)
        Semi-axes (a_x, a_y, a_z), m, all > 0. See :data:`DEFAULT_HEAD_SEMI_AXES_M`.
    centre_m : array_like, shape (3,)
        Centre in the head frame, m.

    Notes
    -----
    Normals and curvatures follow from the implicit function F(x) = sum(((x - c)/a)^2) - 1:
    n = grad F / |grad F| and the shape operator S = P H P / |grad F| on the tangent plane
    (P = I - n n^T, H = Hessian of F = diag(2 / a^2)), whose tangent eigenvalues are the
    convex-positive principal curvatures (docs/model/geometry.md). A point off the surface is
    first mapped radially about the centre onto the surface.
    """

    def __init__(
        self,
        semi_axes_m: ArrayLike = DEFAULT_HEAD_SEMI_AXES_M,
        centre_m: ArrayLike = DEFAULT_HEAD_CENTRE_M,
    ) -> None:
        a = np.asarray(semi_axes_m, dtype=float)
        c = np.asarray(centre_m, dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a <= 0.0):
            raise HeadModelError(
                f"ellipsoid semi-axes must be 3 positive lengths, got {a.tolist()}"
            )
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise HeadModelError(f"ellipsoid centre must be 3 finite coordinates, got {c.tolist()}")
        self.semi_axes_m = _frozen(a)
        self.centre_m = _frozen(c)

    def __repr__(self) -> str:
        return f"EllipsoidHead(semi_axes_m={self.semi_axes_m.tolist()}, centre_m={self.centre_m.tolist()})"

    def _ray_cast(
        self, o: FloatArray, d: FloatArray
    ) -> tuple[BoolArray, FloatArray, FloatArray, FloatArray]:
        a, c = self.semi_axes_m, self.centre_m
        oo = (o - c) / a
        dd = d / a
        qa = np.sum(dd * dd, axis=1)
        qb = 2.0 * np.sum(oo * dd, axis=1)
        qc = np.sum(oo * oo, axis=1) - 1.0
        disc = qb * qb - 4.0 * qa * qc
        hit = disc >= 0.0
        sq = np.sqrt(np.where(hit, disc, 0.0))
        # Numerically stable pair of roots: q = -(b + sign(b) sqrt(disc)) / 2, t = q/a and c/q.
        q = -0.5 * (qb + np.where(qb >= 0.0, sq, -sq))
        with np.errstate(divide="ignore", invalid="ignore"):
            r1 = q / qa
            r2 = np.where(q != 0.0, qc / q, -r1)
        t_lo, t_hi = np.minimum(r1, r2), np.maximum(r1, r2)
        t = np.where(t_lo > 0.0, t_lo, np.where(t_hi > 0.0, t_hi, np.inf))
        hit &= np.isfinite(t)
        t = np.where(hit, t, np.inf)
        p = np.where(hit[:, None], o + np.where(hit, t, 0.0)[:, None] * d, np.nan)
        n = np.full_like(p, np.nan)
        if np.any(hit):
            n[hit] = self._gradient_normals(p[hit])
        return hit, t, p, n

    def _contains(self, p: FloatArray) -> BoolArray:
        q = (p - self.centre_m) / self.semi_axes_m
        inside: BoolArray = np.sum(q * q, axis=1) < 1.0
        return inside

    def _project(self, p: FloatArray) -> FloatArray:
        rel = p - self.centre_m
        scale = np.sqrt(np.sum((rel / self.semi_axes_m) ** 2, axis=1))
        if np.any(scale == 0.0):
            raise ValueError("the ellipsoid centre has no surface projection")
        on_surface: FloatArray = self.centre_m + rel / scale[:, None]
        return on_surface

    def _gradient_normals(self, p: FloatArray) -> FloatArray:
        g = (p - self.centre_m) / self.semi_axes_m**2
        unit: FloatArray = g / np.linalg.norm(g, axis=1, keepdims=True)
        return unit

    def _normals(self, p: FloatArray) -> FloatArray:
        return self._gradient_normals(self._project(p))

    def _curvatures(self, p: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        s = self._project(p)
        g = 2.0 * (s - self.centre_m) / self.semi_axes_m**2
        gnorm = np.linalg.norm(g, axis=1)
        n = g / gnorm[:, None]
        t1, t2 = _tangent_basis(n)
        tb = np.stack([t1, t2], axis=2)  # (n, 3, 2)
        hess = 2.0 / self.semi_axes_m**2  # diagonal
        second = np.einsum("nia,i,nib->nab", tb, hess, tb) / gnorm[:, None, None]
        first = np.broadcast_to(np.eye(2), second.shape).copy()
        return _principal_from_forms(first, second, t1, t2, n)

    @property
    def volume_m3(self) -> float:
        return float(4.0 / 3.0 * np.pi * np.prod(self.semi_axes_m))

    @property
    def centre_of_volume_m(self) -> FloatArray:
        return self.centre_m.copy()

    def _inertia_about_centroid_per_kg(self) -> FloatArray:
        a2 = self.semi_axes_m**2
        return np.diag([a2[1] + a2[2], a2[0] + a2[2], a2[0] + a2[1]]) / 5.0

    @property
    def bounding_radius_m(self) -> float:
        return float(np.linalg.norm(self.centre_m) + np.max(self.semi_axes_m))


class MeshHead(HeadModel):
    """Closed (watertight) triangle-mesh head.

    Parameters
    ----------
    source : trimesh.Trimesh or str or os.PathLike
        A mesh, or a file trimesh can read as one mesh (STL, OBJ, PLY, ...).
    scale : float, optional
        Factor from file units to metres (1.0 for a file in metres, 1e-3 for millimetres).
    curvature_radius_m : float, optional
        Radius of the vertex neighbourhood used by the local quadric curvature fit, m.
        Default: 3 x the mean edge length (about 30 vertices; the smallest scale a quartic
        fit on this mesh resolves robustly).

    Raises
    ------
    HeadModelError
        If the file is missing or unreadable, is not one triangle mesh, is not watertight,
        or encloses no volume.

    Notes
    -----
    Ray casting is a vectorised Moller-Trumbore test against every face (exact, no
    acceleration structure; fine for meshes of a few thousand faces). The inside test is the
    generalised winding number (sum of face solid angles / 4 pi > 1/2), robust for closed
    meshes. Normals at a surface point are the barycentric interpolation of the area-weighted
    vertex normals of its face (smooth across facets). Curvature: see
    :meth:`principal_curvatures` and docs/model/geometry.md.
    """

    def __init__(
        self,
        source: trimesh.Trimesh | str | os.PathLike[str],
        *,
        scale: float = 1.0,
        curvature_radius_m: float | None = None,
    ) -> None:
        label = "mesh"
        import trimesh

        if isinstance(source, trimesh.Trimesh):
            mesh = source.copy()
        elif isinstance(source, (str, os.PathLike)):
            path = Path(source)
            label = f"mesh file '{path}'"
            if not path.is_file():
                raise HeadModelError(f"{label} does not exist")
            try:
                mesh = trimesh.load(str(path), force="mesh")
            except Exception as exc:  # trimesh raises many types for bad files
                raise HeadModelError(f"{label} cannot be read as a triangle mesh ({exc})") from exc
            if not isinstance(mesh, trimesh.Trimesh):
                raise HeadModelError(f"{label} does not contain a single triangle mesh")
        else:
            raise HeadModelError(
                f"a mesh head needs a trimesh.Trimesh or a file path, got {type(source).__name__}"
            )
        scale = float(scale)
        if not np.isfinite(scale) or scale <= 0.0:
            raise HeadModelError(f"mesh scale must be positive, got {scale}")
        if len(mesh.faces) == 0:
            raise HeadModelError(f"{label} has no faces")
        if scale != 1.0:
            mesh.apply_scale(scale)
        mesh.merge_vertices()
        mesh.update_faces(mesh.nondegenerate_faces())
        mesh.remove_unreferenced_vertices()
        if not mesh.is_watertight:
            open_edges = _count_open_edges(mesh)
            raise HeadModelError(
                f"{label} is not watertight ({open_edges} boundary or non-manifold edges); "
                "a head mesh must be a closed surface"
            )
        if not mesh.is_winding_consistent:
            raise HeadModelError(f"{label} has inconsistent face winding")
        if mesh.volume < 0.0:
            mesh.invert()  # inside-out file: flip so that normals point outward
        if not mesh.volume > 0.0:
            raise HeadModelError(f"{label} encloses no volume")
        self.mesh = mesh
        self._vertices = np.asarray(mesh.vertices, dtype=float)
        self._faces = np.asarray(mesh.faces, dtype=np.int64)
        self._tri = self._vertices[self._faces]  # (F, 3, 3)
        self._vertex_normals = np.asarray(mesh.vertex_normals, dtype=float)
        from scipy.spatial import cKDTree

        self._kdtree = cKDTree(self._vertices)
        self.mean_edge_length_m = float(np.mean(mesh.edges_unique_length))
        if curvature_radius_m is None:
            curvature_radius_m = 3.0 * self.mean_edge_length_m
        curvature_radius_m = float(curvature_radius_m)
        if not np.isfinite(curvature_radius_m) or curvature_radius_m <= 0.0:
            raise HeadModelError(f"curvature_radius_m must be positive, got {curvature_radius_m}")
        self.curvature_radius_m = curvature_radius_m
        mp = mesh.mass_properties  # density 1: mass == volume
        self._volume = float(mp["volume"])
        self._centroid = np.asarray(mp["center_mass"], dtype=float)
        self._inertia_per_kg = np.asarray(mp["inertia"], dtype=float) / self._volume

    def __repr__(self) -> str:
        return f"MeshHead({len(self._faces)} faces, volume={self._volume:.6g} m^3)"

    # -- ray casting ---------------------------------------------------------------------------
    def _ray_cast(
        self, o: FloatArray, d: FloatArray
    ) -> tuple[BoolArray, FloatArray, FloatArray, FloatArray]:
        n_rays = len(o)
        t_best = np.full(n_rays, np.inf)
        f_best = np.full(n_rays, -1, dtype=np.int64)
        v0 = self._tri[:, 0]
        e1 = self._tri[:, 1] - v0
        e2 = self._tri[:, 2] - v0
        # Barycentric slack closes cracks along shared edges; relative to unit barycentrics.
        eps = 1e-10
        chunk = max(1, _PAIR_BUDGET // max(1, len(v0)))
        for s in range(0, n_rays, chunk):
            oc, dc = o[s : s + chunk, None, :], d[s : s + chunk, None, :]
            pvec = np.cross(dc, e2[None])
            det = np.sum(e1[None] * pvec, axis=2)
            ok = np.abs(det) > 1e-300
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
            tvec = oc - v0[None]
            u = np.sum(tvec * pvec, axis=2) * inv
            qvec = np.cross(tvec, e1[None])
            v = np.sum(dc * qvec, axis=2) * inv
            t = np.sum(e2[None] * qvec, axis=2) * inv
            good = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1.0 + eps) & (t > 0.0)
            t = np.where(good, t, np.inf)
            idx = np.argmin(t, axis=1)
            t_best[s : s + chunk] = t[np.arange(len(idx)), idx]
            f_best[s : s + chunk] = np.where(np.isfinite(t_best[s : s + chunk]), idx, -1)
        hit = f_best >= 0
        p = np.full((n_rays, 3), np.nan)
        n = np.full((n_rays, 3), np.nan)
        if np.any(hit):
            p[hit] = o[hit] + t_best[hit, None] * d[hit]
            n[hit] = self._interpolated_normals(p[hit], f_best[hit])
        return hit, t_best, p, n

    def _interpolated_normals(self, p: FloatArray, faces: IntArray) -> FloatArray:
        from trimesh.triangles import points_to_barycentric

        bary = points_to_barycentric(self._tri[faces], p)
        bary = np.clip(bary, 0.0, 1.0)
        bary /= np.sum(bary, axis=1, keepdims=True)
        vn = self._vertex_normals[self._faces[faces]]  # (n, 3, 3)
        n = np.einsum("nk,nkj->nj", bary, vn)
        unit: FloatArray = n / np.linalg.norm(n, axis=1, keepdims=True)
        return unit

    # -- inside test ---------------------------------------------------------------------------
    def _contains(self, p: FloatArray) -> BoolArray:
        return self.winding_number(p) > 0.5

    def winding_number(self, points_m: ArrayLike) -> FloatArray:
        """Generalised winding number of the closed mesh about each point.

        Parameters
        ----------
        points_m : array_like, shape (..., 3)

        Returns
        -------
        ndarray, shape (...)
            ~1 inside, ~0 outside, ~1/2 on the surface (sum of face solid angles / 4 pi,
            Van Oosterom & Strackee's formula).
        """
        p, shape = _as_points(points_m, "points_m")
        out = np.empty(len(p))
        chunk = max(1, _PAIR_BUDGET // max(1, len(self._faces)))
        for s in range(0, len(p), chunk):
            rel = self._tri[None, :, :, :] - p[s : s + chunk, None, None, :]  # (c, F, 3, 3)
            a, b, c = rel[:, :, 0], rel[:, :, 1], rel[:, :, 2]
            la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
            num = np.sum(a * np.cross(b, c), axis=2)
            den = (
                la * lb * lc
                + np.sum(a * b, axis=2) * lc
                + np.sum(a * c, axis=2) * lb
                + np.sum(b * c, axis=2) * la
            )
            out[s : s + chunk] = np.sum(2.0 * np.arctan2(num, den), axis=1) / (4.0 * np.pi)
        return out.reshape(shape)

    # -- surface queries -----------------------------------------------------------------------
    def closest_points(self, points_m: ArrayLike) -> tuple[FloatArray, FloatArray, IntArray]:
        """Nearest surface point of each point.

        Parameters
        ----------
        points_m : array_like, shape (n, 3)

        Returns
        -------
        closest_m : ndarray, shape (n, 3)
            Nearest points on the mesh surface, m.
        distance_m : ndarray, shape (n,)
            Unsigned distances, m.
        face : ndarray of int, shape (n,)
            Index of the face holding each nearest point.
        """
        p, _ = _as_points(points_m, "points_m")
        from trimesh.proximity import closest_point

        closest, dist, face = closest_point(self.mesh, p)
        return np.asarray(closest, float), np.asarray(dist, float), np.asarray(face, np.int64)

    def _normals(self, p: FloatArray) -> FloatArray:
        closest, _, face = self.closest_points(p)
        return self._interpolated_normals(closest, face)

    def _curvatures(self, p: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Local polynomial-graph fit over nearby vertices (see :meth:`principal_curvatures`).

        The frame at each (projected) point is (t1, t2, n) with n the interpolated outward
        normal. The vertices within ``curvature_radius_m`` — at least the
        ``_FIT_MIN_POINTS`` nearest — give local coordinates (u, v, w) and are fitted by
        weighted least squares (weights (1 - (r/R)^2)^2) with a polynomial graph
        w = sum_{i+j <= order} c_ij u^i v^j, order 4 by preference. The quadratic part is the
        osculating quadric; the cubic and quartic terms stop the surface's higher-order shape
        from biasing it (a plain quadric fit over radius R overestimates a sphere's curvature
        by ~ (R / radius)^2 / 4). Where the neighbourhood cannot resolve a quartic (too few
        distinct rows of vertices, e.g. a structured grid), the fit first takes twice as many
        neighbours, then drops to a cubic, then to a quadric. The fitted graph's fundamental
        forms at the origin give the principal curvatures (sign flipped: convex positive).
        """
        closest, _, face = self.closest_points(p)
        n = self._interpolated_normals(closest, face)
        t1, t2 = _tangent_basis(n)
        radius = self.curvature_radius_m
        nb = self._kdtree.query_ball_point(closest, radius)
        m = len(p)
        first = np.empty((m, 2, 2))
        second = np.empty((m, 2, 2))
        k_min = min(_FIT_MIN_POINTS, len(self._vertices))
        for i in range(m):
            idx = np.asarray(nb[i], dtype=np.int64)
            if len(idx) < k_min:
                idx = self._kdtree.query(closest[i], k=k_min)[1]
            coef = None
            attempts = ((idx, 4), (None, 4), (idx, 3), (idx, 2))
            for sel, order in attempts:
                if sel is None:
                    k_big = min(2 * max(len(idx), k_min), len(self._vertices))
                    sel = self._kdtree.query(closest[i], k=k_big)[1]
                rel = self._vertices[sel] - closest[i]
                coef = _fit_graph(rel @ t1[i], rel @ t2[i], rel @ n[i], radius, order)
                if coef is not None:
                    break
            if coef is None:
                raise HeadModelError("the mesh is too coarse or irregular for a curvature fit here")
            qa, qb, qc, qd, qe = coef
            wlen = np.sqrt(1.0 + qd * qd + qe * qe)
            first[i] = [[1.0 + qd * qd, qd * qe], [qd * qe, 1.0 + qe * qe]]
            # Graph normal (-d, -e, 1)/W is outward; convex surfaces bend away from it (w < 0).
            second[i] = -np.array([[2.0 * qa, qb], [qb, 2.0 * qc]]) / wlen
        return _principal_from_forms(first, second, t1, t2, n)

    # -- mass properties -----------------------------------------------------------------------
    @property
    def volume_m3(self) -> float:
        return self._volume

    @property
    def centre_of_volume_m(self) -> FloatArray:
        return self._centroid.copy()

    def _inertia_about_centroid_per_kg(self) -> FloatArray:
        return self._inertia_per_kg

    @property
    def bounding_radius_m(self) -> float:
        return float(np.max(np.linalg.norm(self._vertices, axis=1)))


# Smallest acceptable singular-value ratio of the column-scaled weighted design, per order.
# Well-spread neighbourhoods give ~1e-2 (order 4), ~3e-2 (3), ~1e-1 (2); aliasing gives << that.
_FIT_CONDITION = {4: 2e-3, 3: 5e-3, 2: 1e-2}


def _fit_graph(
    u: FloatArray, v: FloatArray, w: FloatArray, radius: float, order: int
) -> tuple[float, float, float, float, float] | None:
    """Weighted least-squares graph w(u, v) of total degree ``order``; None if ill-conditioned.

    Returns the coefficients (a, b, c, d, e) of a u^2 + b uv + c v^2 + d u + e v, in m^-1
    (a, b, c) and 1 (d, e).
    """
    rho2 = u * u + v * v
    support2 = max(radius * radius, float(np.max(rho2)) * 1.0001)
    sw = np.clip(1.0 - rho2 / support2, 0.0, None) + 1e-3  # sqrt of the (1 - r^2/R^2)^2 weight
    s = np.sqrt(support2)
    us, vs = u / s, v / s  # scaled columns keep the design well conditioned
    cols = [us * us, us * vs, vs * vs, us, vs, np.ones_like(us)]
    for deg in range(3, order + 1):
        cols += [us ** (deg - j) * vs**j for j in range(deg + 1)]
    design = np.stack(cols, axis=1) * sw[:, None]
    if design.shape[0] < design.shape[1] + 3:
        return None
    sv = np.linalg.svd(design, compute_uv=False)
    if not sv[-1] > _FIT_CONDITION[order] * sv[0]:
        return None
    coef, *_ = np.linalg.lstsq(design, w * sw, rcond=None)
    return (coef[0] / support2, coef[1] / support2, coef[2] / support2, coef[3] / s, coef[4] / s)


def _count_open_edges(mesh: trimesh.Trimesh) -> int:
    edges = np.sort(mesh.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.sum(counts != 2))
