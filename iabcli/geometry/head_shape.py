"""A deterministic, head-like closed triangle mesh (the bundled ``mechanisms/heads/head-small.stl``).

The shape is a smooth union of ellipsoids in the head frame (+x left, +y superior,
+z anterior, metres): cranium, lower face and jaw, nose, chin and a neck stub. The surface
is sampled as a radial graph r(u) over the directions u of a geodesic sphere, so the mesh is
a closed, consistently wound, self-intersection-free sphere topology by construction.

Dimensions (see :data:`HEAD_SHAPE_PARTS`): breadth 15 cm (x), vertex at y = +10.5 cm, chin at
y ~ -11.6 cm, neck stub to y = -19.5 cm, occiput at z = -10.5 cm, nose tip at z ~ +11.3 cm.
"""

from __future__ import annotations

import numpy as np
import trimesh

from .arrays import FloatArray

__all__ = ["BLEND_RADIUS_M", "HEAD_SHAPE_PARTS", "geodesic_sphere", "head_like_mesh"]

#: (name, centre (3,) m, semi-axes (3,) m) of the blended ellipsoids.
HEAD_SHAPE_PARTS: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...] = (
    ("cranium", (0.0, 0.020, -0.010), (0.075, 0.085, 0.095)),
    ("face", (0.0, -0.040, 0.020), (0.062, 0.070, 0.072)),
    ("nose", (0.0, -0.025, 0.093), (0.011, 0.024, 0.020)),
    ("chin", (0.0, -0.098, 0.060), (0.022, 0.018, 0.022)),
    ("neck", (0.0, -0.120, -0.025), (0.050, 0.075, 0.050)),
)
#: Smooth-union blend length, m (log-sum-exp smooth minimum of the parts' distance estimates).
BLEND_RADIUS_M = 0.008


def geodesic_sphere(frequency: int) -> tuple[np.ndarray, np.ndarray]:
    """Class-I geodesic unit sphere: every icosahedron face split into frequency^2 triangles.

    Parameters
    ----------
    frequency : int
        Edge subdivisions (>= 1). Faces: 20 frequency^2; vertices: 10 frequency^2 + 2.

    Returns
    -------
    directions : ndarray, shape (10 f^2 + 2, 3)
        Unit vertex directions.
    faces : ndarray of int, shape (20 f^2, 3)
        Outward-wound triangles.
    """
    f = int(frequency)
    if f < 1:
        raise ValueError(f"frequency must be >= 1, got {frequency}")
    ico = trimesh.creation.icosahedron()
    base_v = np.asarray(ico.vertices, float)
    points: list[np.ndarray] = []
    tris: list[np.ndarray] = []
    offset = 0
    # Local (i, j) lattice of one face, shared by all 20.
    ij = [(i, j) for i in range(f + 1) for j in range(f + 1 - i)]
    index = {p: k for k, p in enumerate(ij)}
    local = []
    for i in range(f):
        for j in range(f - i):
            local.append((index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]))
            if i + j <= f - 2:
                local.append((index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]))
    local_faces = np.array(local, dtype=np.int64)
    weights = np.array([(1.0 - (i + j) / f, i / f, j / f) for i, j in ij])
    for face in np.asarray(ico.faces):
        points.append(weights @ base_v[face])
        tris.append(local_faces + offset)
        offset += len(ij)
    v = np.concatenate(points)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    faces = np.concatenate(tris)
    # Merge the copies of shared edge points (exactly equal up to rounding).
    _, first, inverse = np.unique(np.round(v, 9), axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    directions = v[first[order]]
    faces = rank[inverse.reshape(-1)][faces]
    return directions, faces


def _head_field(points: FloatArray) -> FloatArray:
    """Smooth-union distance estimate (m) of the parts: < 0 inside; shape (...,)."""
    parts = []
    for _, c, semi_axes in HEAD_SHAPE_PARTS:
        a = np.asarray(semi_axes)
        q = np.linalg.norm((points - np.asarray(c)) / a, axis=-1)
        parts.append((q - 1.0) * a.min())
    d = np.stack(parts, axis=-1)
    k = BLEND_RADIUS_M
    dmin = d.min(axis=-1)
    field: FloatArray = dmin - k * np.log(np.sum(np.exp(-(d - dmin[..., None]) / k), axis=-1))
    return field


def head_like_mesh(frequency: int = 14) -> trimesh.Trimesh:
    """The head-like closed mesh, in metres, head frame.

    Parameters
    ----------
    frequency : int, optional
        Geodesic frequency of the direction sampling (faces = 20 frequency^2; 14 -> 3920).

    Returns
    -------
    trimesh.Trimesh
        Watertight mesh; deterministic (no randomness, fixed sampling).

    Notes
    -----
    Each direction's radius is the *outermost* zero of the field along the ray from the origin
    (sampled every 0.25 mm to 0.3 m, then refined by 40 bisections), so the result is star-shaped
    about the origin even where the blended parts overhang (under the jaw).
    """
    directions, faces = geodesic_sphere(frequency)
    r_max, step = 0.30, 0.00025
    radii = np.arange(1, round(r_max / step) + 1) * step  # (s,)
    # the field on the (n, s) samples, a block of directions at a time: the same values (every
    # operation is element-wise or reduces the last axis), from arrays that fit the CPU cache
    inside = np.empty((len(directions), radii.size), dtype=bool)
    for i in range(0, len(directions), 64):
        block = directions[i : i + 64, None, :] * radii[None, :, None]
        inside[i : i + 64] = _head_field(block) < 0.0
    if not np.all(inside[:, 0]) or np.any(inside[:, -1]):
        raise RuntimeError("head shape parts must contain the origin and fit within 0.3 m")
    last_inside = inside.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1)
    lo = radii[last_inside]
    hi = lo + step
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        out = _head_field(directions * mid[:, None]) >= 0.0
        hi = np.where(out, mid, hi)
        lo = np.where(out, lo, mid)
    r = 0.5 * (lo + hi)
    return trimesh.Trimesh(vertices=directions * r[:, None], faces=faces, process=False)
