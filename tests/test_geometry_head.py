"""Head models: ellipsoid closed forms, mesh ray casting / inside test / curvature fit / mass."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
import trimesh

from iabcli.geometry import (
    DEFAULT_HEAD_SEMI_AXES_M,
    EllipsoidHead,
    HeadModelError,
    MeshHead,
)
from iabcli.geometry.head import _fit_graph

AXES = np.array(DEFAULT_HEAD_SEMI_AXES_M)


def unit_vectors(n: int, seed: int) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def ellipsoid_gaussian_curvature(p: np.ndarray, a: np.ndarray) -> np.ndarray:
    """K = 1 / (a^2 b^2 c^2 (x^2/a^4 + y^2/b^4 + z^2/c^4)^2) for a centred ellipsoid."""
    return 1.0 / (np.prod(a**2) * np.sum(p**2 / a**4, axis=-1) ** 2)


def ellipsoid_mean_curvature(p: np.ndarray, a: np.ndarray) -> np.ndarray:
    """H = (|p|^2 - sum a^2) ... closed form: H = (x^2+y^2+z^2 - a^2-b^2-c^2) / (-2 a^2 b^2 c^2 h^3),
    h^2 = x^2/a^4 + y^2/b^4 + z^2/c^4 (convex-positive)."""
    h = np.sqrt(np.sum(p**2 / a**4, axis=-1))
    return (np.sum(a**2) - np.sum(p**2, axis=-1)) / (2.0 * np.prod(a**2) * h**3)


# --- ellipsoid --------------------------------------------------------------------------------


def test_default_dimensions_are_an_adult_head():
    assert DEFAULT_HEAD_SEMI_AXES_M == (0.075, 0.100, 0.095)


def test_ellipsoid_ray_cast_matches_closed_form_quadratic():
    centre = np.array([0.004, -0.01, 0.006])
    head = EllipsoidHead(AXES, centre)
    rng = np.random.default_rng(1)
    origins = 0.3 * unit_vectors(200, 2)
    targets = centre + rng.uniform(-0.12, 0.12, size=(200, 3))  # some rays pass by the head
    directions = targets - origins
    hits = head.ray_cast(origins, directions)
    hit_count = 0
    for o, d, hit, t in zip(origins, directions, hits.hit, hits.t_m, strict=False):
        u = d / np.linalg.norm(d)
        q = (o - centre) / AXES
        w = u / AXES
        roots = np.roots([w @ w, 2 * q @ w, q @ q - 1.0])
        real = roots[np.abs(roots.imag) < 1e-12].real
        positive = real[real > 0]
        if len(positive):
            hit_count += 1
            assert hit
            assert t == pytest.approx(positive.min(), rel=1e-10, abs=1e-13)
        else:
            assert not hit and t == np.inf
    assert 30 < hit_count < 200  # both outcomes exercised
    p = hits.points_m[hits.hit]
    np.testing.assert_allclose(np.sum(((p - centre) / AXES) ** 2, axis=1), 1.0, atol=1e-12)
    assert np.all(np.isnan(hits.points_m[~hits.hit]))


def test_ellipsoid_ray_from_inside_exits_and_unpacks():
    head = EllipsoidHead(AXES)
    hit, t, p, n = head.ray_cast(np.zeros((3, 3)), np.eye(3) * 5.0)  # directions need not be unit
    assert hit.all()
    np.testing.assert_allclose(t, AXES, rtol=1e-14)
    np.testing.assert_allclose(p, np.diag(AXES), atol=1e-15)
    np.testing.assert_allclose(n, np.eye(3), atol=1e-15)


def test_ellipsoid_ray_cast_keeps_batch_shape():
    head = EllipsoidHead(AXES)
    o = np.broadcast_to([0.0, 0.0, 0.3], (4, 5, 3))
    hits = head.ray_cast(o, -o)
    assert hits.hit.shape == (4, 5) and hits.points_m.shape == (4, 5, 3)
    np.testing.assert_allclose(hits.t_m, 0.3 - AXES[2])


def test_ellipsoid_normals_match_finite_difference_gradient():
    head = EllipsoidHead(AXES, [0.01, 0.0, -0.005])
    d = unit_vectors(50, 3)
    p = head.ray_cast(0.3 * d, -d).points_m

    def f(x):
        return np.sum(((x - head.centre_m) / AXES) ** 2, axis=-1)

    h = 1e-7
    grad = np.stack([(f(p + h * e) - f(p - h * e)) / (2 * h) for e in np.eye(3)], axis=1)
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    np.testing.assert_allclose(head.normals(p), grad, atol=1e-7)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_ellipsoid_curvature_at_axis_points(axis):
    head = EllipsoidHead(AXES)
    a = AXES
    p = np.zeros(3)
    p[axis] = a[axis]
    others = [j for j in range(3) if j != axis]
    expected = {j: a[axis] / a[j] ** 2 for j in others}  # e.g. at (a,0,0): a/b^2, a/c^2
    for sign in (+1, -1):
        c = head.principal_curvatures(sign * p[None])
        ks = sorted(expected.values(), reverse=True)
        assert c.k1[0] == pytest.approx(ks[0], rel=1e-12)
        assert c.k2[0] == pytest.approx(ks[1], rel=1e-12)
        j1 = max(expected, key=expected.get)
        assert abs(c.d1[0, j1]) == pytest.approx(1.0, abs=1e-12)


def test_ellipsoid_curvature_general_points_match_gauss_and_mean_closed_forms():
    head = EllipsoidHead(AXES)
    d = unit_vectors(100, 4)
    p = head.ray_cast(0.3 * d, -d).points_m
    c = head.principal_curvatures(p)
    np.testing.assert_allclose(c.k1 * c.k2, ellipsoid_gaussian_curvature(p, AXES), rtol=1e-10)
    np.testing.assert_allclose((c.k1 + c.k2) / 2, ellipsoid_mean_curvature(p, AXES), rtol=1e-10)
    assert np.all(c.k1 >= c.k2) and np.all(c.k2 > 0)
    n = head.normals(p)
    for dd in (c.d1, c.d2):
        np.testing.assert_allclose(np.linalg.norm(dd, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.sum(dd * n, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(c.d1, c.d2), n, atol=1e-12)  # (d1, d2, n) right-handed


def test_ellipsoid_principal_directions_satisfy_rodrigues():
    """Along a principal direction the normal turns as dn = k dX (convex-positive)."""
    head = EllipsoidHead(AXES)
    p = head.ray_cast(np.array([[0.3, 0.2, 0.1]]), -np.array([[0.3, 0.2, 0.1]])).points_m
    c = head.principal_curvatures(p)
    h = 1e-6
    for k, d in ((c.k1[0], c.d1[0]), (c.k2[0], c.d2[0])):
        dn = (head.normals(p + h * d) - head.normals(p - h * d))[0] / (2 * h)
        np.testing.assert_allclose(dn, k * d, atol=1e-4 * k)


def test_sphere_curvature_is_one_over_radius():
    r = 0.09
    head = EllipsoidHead([r, r, r], [0.01, 0.02, -0.03])
    p = head.centre_m + 0.2 * unit_vectors(40, 5)  # off-surface points map radially
    c = head.principal_curvatures(p)
    np.testing.assert_allclose(c.k1, 1 / r, rtol=1e-12)
    np.testing.assert_allclose(c.k2, 1 / r, rtol=1e-12)


def test_ellipsoid_contains_volume_inertia_bounding_radius():
    centre = np.array([0.0, 0.01, -0.02])
    head = EllipsoidHead(AXES, centre)
    d = unit_vectors(30, 6)
    surf = centre + d / np.linalg.norm(d / AXES, axis=1, keepdims=True)
    assert head.contains(centre + 0.99 * (surf - centre)).all()
    assert not head.contains(centre + 1.01 * (surf - centre)).any()
    assert head.volume_m3 == pytest.approx(4 / 3 * np.pi * 0.075 * 0.100 * 0.095)
    m = 4.5
    a, b, c = AXES
    i_c = m / 5 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    i_o = i_c + m * (centre @ centre * np.eye(3) - np.outer(centre, centre))
    np.testing.assert_allclose(head.inertia_tensor(m), i_o, rtol=1e-14, atol=1e-18)
    assert np.all(np.linalg.norm(surf, axis=1) <= head.bounding_radius_m + 1e-15)
    with pytest.raises(ValueError):
        head.inertia_tensor(0.0)


@pytest.mark.parametrize(
    "axes", [[0.1, 0.1], [0.1, -0.1, 0.1], [0.1, 0.0, 0.1], [np.nan, 0.1, 0.1]]
)
def test_bad_ellipsoid_is_refused(axes):
    with pytest.raises(HeadModelError, match="semi-axes"):
        EllipsoidHead(axes)


# --- mesh: loading ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sphere_meshes():
    r = 0.1
    return r, {s: MeshHead(trimesh.creation.icosphere(subdivisions=s, radius=r)) for s in (3, 4)}


@pytest.mark.parametrize("fmt", ["stl", "obj", "ply"])
def test_mesh_head_loads_stl_obj_ply(tmp_path, fmt):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    path = tmp_path / f"head.{fmt}"
    mesh.export(path)
    head = MeshHead(path)
    assert head.mesh.is_watertight
    assert head.volume_m3 == pytest.approx(mesh.volume, rel=1e-6)  # float32 STL, text OBJ


def test_mesh_head_scale_from_millimetres(tmp_path):
    path = tmp_path / "head-mm.stl"
    trimesh.creation.icosphere(subdivisions=2, radius=100.0).export(path)
    head = MeshHead(path, scale=1e-3)
    assert head.bounding_radius_m == pytest.approx(0.1, rel=1e-6)  # float32 STL


def test_non_watertight_mesh_is_refused(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    mesh.update_faces(np.arange(len(mesh.faces)) != 7)  # punch a hole
    path = tmp_path / "holey.stl"
    mesh.export(path)
    with pytest.raises(
        HeadModelError, match=r"is not watertight \(3 boundary or non-manifold edges\)"
    ):
        MeshHead(path)
    with pytest.raises(HeadModelError, match=r"^mesh is not watertight"):
        MeshHead(mesh)
    assert issubclass(HeadModelError, ValueError)


def test_missing_or_garbage_mesh_file_is_refused(tmp_path):
    with pytest.raises(HeadModelError, match="does not exist"):
        MeshHead(tmp_path / "nope.stl")
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00\x01 this is not a mesh")
    with pytest.raises(HeadModelError):
        MeshHead(bad)


def test_inside_out_mesh_is_flipped_to_outward_normals():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    mesh.invert()
    head = MeshHead(mesh)
    assert head.volume_m3 > 0
    hits = head.ray_cast([[0.0, 0.0, 0.3]], [[0.0, 0.0, -1.0]])
    assert hits.normals[0, 2] > 0.99


# --- mesh: queries against a sphere -------------------------------------------------------------


def facet_depth(mesh: trimesh.Trimesh, r: float) -> float:
    """Largest gap between the sphere and the facets: r - min face-plane distance from centre."""
    plane_dist = np.abs(np.sum(mesh.face_normals * mesh.triangles[:, 0], axis=1))
    return r - plane_dist.min()


@pytest.mark.parametrize("sub", [3, 4])
def test_mesh_ray_cast_on_icosphere_within_facet_depth(sphere_meshes, sub):
    r, heads = sphere_meshes
    head = heads[sub]
    d = unit_vectors(300, 7)
    hits = head.ray_cast(2 * r * d, -d)
    assert hits.hit.all()
    depth = facet_depth(head.mesh, r)  # hits lie between the inscribed facets and the sphere
    assert np.all(hits.t_m >= r - 1e-12) and np.all(hits.t_m <= r + depth + 1e-12)
    radial = np.linalg.norm(hits.points_m, axis=1)
    assert np.all(radial <= r + 1e-12) and np.all(radial >= r - depth - 1e-12)
    # Interpolated vertex normals are radial to within the facet angle (edge / r rad).
    angle = np.arccos(np.clip(np.sum(hits.normals * d, axis=1), -1, 1))
    assert angle.max() < 0.5 * head.mean_edge_length_m / r


def test_mesh_ray_misses_and_exits(sphere_meshes):
    r, heads = sphere_meshes
    head = heads[3]
    hits = head.ray_cast(
        [[0.0, 2 * r, 2 * r], [0.0, 0.0, 0.0]], [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]
    )
    assert hits.hit.tolist() == [False, True]
    assert hits.t_m[0] == np.inf and np.isnan(hits.points_m[0]).all()
    assert hits.t_m[1] == pytest.approx(r, abs=facet_depth(head.mesh, r))


def test_mesh_contains_by_winding_number(sphere_meshes):
    r, heads = sphere_meshes
    head = heads[3]
    depth = facet_depth(head.mesh, r)
    d = unit_vectors(200, 8)
    rng = np.random.default_rng(9)
    inner = d * rng.uniform(0.0, r - depth - 1e-4, size=(200, 1))
    outer = d * rng.uniform(r + 1e-4, 3 * r, size=(200, 1))
    assert head.contains(inner).all()
    assert not head.contains(outer).any()
    np.testing.assert_allclose(head.winding_number(inner), 1.0, atol=1e-9)
    np.testing.assert_allclose(head.winding_number(outer), 0.0, atol=1e-9)
    # Second method: trimesh's own ray-parity test.
    pts = np.concatenate([inner, outer])
    assert np.array_equal(head.contains(pts), head.mesh.contains(pts))


@pytest.mark.parametrize("sub, tol", [(3, 1e-2), (4, 2e-3)])
def test_icosphere_curvature_is_one_over_radius(sphere_meshes, sub, tol):
    """Quartic local fit over ~3 edge lengths. Measured max errors 0.22 % (sub 3, edge 0.15 R)
    and 0.01 % (sub 4, edge 0.075 R); the tolerances leave ~5x margin (a quadric-only fit
    would be off by ~ (3 edge / R)^2 / 4 = 5 % and 1.3 %)."""
    r, heads = sphere_meshes
    head = heads[sub]
    d = unit_vectors(120, 10)
    p = head.ray_cast(2 * r * d, -d).points_m  # points on facets, not at vertices
    c = head.principal_curvatures(p)
    np.testing.assert_allclose(c.k1 * r, 1.0, atol=tol)
    np.testing.assert_allclose(c.k2 * r, 1.0, atol=tol)
    n = head.normals(p)
    np.testing.assert_allclose(np.cross(c.d1, c.d2), n, atol=1e-9)


def test_ellipsoid_mesh_curvature_matches_closed_form():
    """Second method: a scaled icosphere (subdivision 4) against the ellipsoid's shape operator.
    Measured: k1 within 0.08 %, k2 within 0.03 %; tolerance 0.5 %."""
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    mesh.apply_scale(AXES)
    head = MeshHead(mesh)
    exact = EllipsoidHead(AXES)
    d = unit_vectors(150, 11)
    p = head.ray_cast(0.3 * d, -d).points_m
    cm, ce = head.principal_curvatures(p), exact.principal_curvatures(p)
    np.testing.assert_allclose(cm.k1, ce.k1, rtol=5e-3)
    np.testing.assert_allclose(cm.k2, ce.k2, rtol=5e-3)
    distinct = (ce.k1 - ce.k2) > 0.1 * ce.k1  # directions are undefined near the umbilics
    assert np.all(np.abs(np.sum(cm.d1 * ce.d1, axis=1))[distinct] > 0.99)


def test_torus_curvature_signs_convex_positive():
    """Torus (R = 0.1, r = 0.04): k_meridian = 1/r, k_parallel = cos v / (R + r cos v), which
    is negative (saddle) on the inner half. Measured errors: 0.8 % of 1/r, 0.006 1/m."""
    big, small = 0.1, 0.04
    head = MeshHead(trimesh.creation.torus(big, small, major_sections=96, minor_sections=48))
    v = np.linspace(0, 2 * np.pi, 13)[:-1]
    phi = 0.3
    p = np.stack(
        [
            (big + small * np.cos(v)) * np.cos(phi),
            (big + small * np.cos(v)) * np.sin(phi),
            small * np.sin(v),
        ],
        axis=1,
    )
    c = head.principal_curvatures(p)
    np.testing.assert_allclose(c.k1, 1 / small, rtol=2e-2)
    np.testing.assert_allclose(c.k2, np.cos(v) / (big + small * np.cos(v)), atol=0.1)
    assert np.all(c.k2[np.cos(v) < -0.1] < 0)


def test_curvature_fit_refuses_aliased_quartic_and_falls_back():
    """Three rows of vertices cannot tell u^4 from u^2: the quartic fit must refuse."""
    u, v = np.meshgrid(np.linspace(-0.01, 0.01, 3), np.linspace(-0.01, 0.01, 9))
    u, v = u.ravel(), v.ravel()
    w = -(u * u + v * v) / (2 * 0.1)
    assert _fit_graph(u, v, w, 0.01, 4) is None
    coef = _fit_graph(u, v, w, 0.01, 2)
    np.testing.assert_allclose(coef[:3], [-5.0, 0.0, -5.0], atol=1e-9)


def test_mesh_inertia_and_bounding_radius(sphere_meshes):
    r, heads = sphere_meshes
    head = heads[4]
    m = 4.5
    # Solid sphere: 2/5 m R^2 on the diagonal; the inscribed mesh is a little smaller.
    np.testing.assert_allclose(
        head.inertia_tensor(m), 0.4 * m * r * r * np.eye(3), rtol=5e-3, atol=1e-9
    )
    assert head.bounding_radius_m == pytest.approx(r, rel=1e-12)
    shifted = trimesh.creation.icosphere(subdivisions=4, radius=r)
    c = np.array([0.01, 0.02, 0.0])
    shifted.apply_translation(c)
    sh = MeshHead(shifted)
    expected = head.inertia_tensor(m) + m * (c @ c * np.eye(3) - np.outer(c, c))
    np.testing.assert_allclose(sh.inertia_tensor(m), expected, rtol=1e-9, atol=1e-12)


def test_ellipsoid_mesh_mass_properties_match_closed_form():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    mesh.apply_scale(AXES)
    head, exact = MeshHead(mesh), EllipsoidHead(AXES)
    assert head.volume_m3 == pytest.approx(exact.volume_m3, rel=5e-3)
    np.testing.assert_allclose(
        head.inertia_tensor(5.0), exact.inertia_tensor(5.0), rtol=1e-2, atol=1e-6
    )
