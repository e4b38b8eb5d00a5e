"""IAB contacts: ray casting of layouts, contact frames, errors naming the IAB."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from iabcli.geometry import (
    DEFAULT_HEAD_SEMI_AXES_M,
    ON_SURFACE_TOLERANCE_M,
    ContactError,
    EllipsoidHead,
    MeshHead,
    SiteStatus,
    contact_frames,
    contacts_from_rays,
    site_contacts,
)

HEAD_MESH = Path(__file__).resolve().parent.parent / "mechanisms" / "heads" / "head-small.stl"

# Eight sites like the paper's Fig. 4 (neck, occiput, forehead, chin; left/right), as directions
# from the head origin: the contact is where that direction meets the head.
SITE_DIRECTIONS = np.array(
    [
        [0.55, -0.75, -0.35],
        [-0.55, -0.75, -0.35],  # neck-L, neck-R (infero-lateral)
        [0.40, -0.35, -0.85],
        [-0.40, -0.35, -0.85],  # occiput-L/R (skull base)
        [0.35, 0.55, 0.75],
        [-0.35, 0.55, 0.75],  # forehead-L/R
        [0.30, -0.70, 0.65],
        [-0.30, -0.70, 0.65],  # chin-L/R
    ]
)
SITE_IDS = [
    "neck-L",
    "neck-R",
    "occiput-L",
    "occiput-R",
    "forehead-L",
    "forehead-R",
    "chin-L",
    "chin-R",
]


@pytest.fixture(scope="module")
def ellipsoid():
    return EllipsoidHead(DEFAULT_HEAD_SEMI_AXES_M)


@pytest.fixture(scope="module")
def mesh_head():
    return MeshHead(HEAD_MESH)


def realistic_layout(head, standoffs_m, tilt_deg=5.0, seed=0):
    """Mounts at standoff s along the outward normal of the site's surface point, axes towards
    the head tilted by up to ``tilt_deg`` from the inward normal."""
    d = SITE_DIRECTIONS / np.linalg.norm(SITE_DIRECTIONS, axis=1, keepdims=True)
    surf = head.ray_cast(np.zeros_like(d), d).points_m  # from the inside: exits at the surface
    n = head.normals(surf)
    mounts = surf + np.asarray(standoffs_m)[:, None] * n
    rng = np.random.default_rng(seed)
    tilt = rng.normal(size=n.shape)
    tilt -= np.sum(tilt * n, axis=1, keepdims=True) * n
    tilt /= np.linalg.norm(tilt, axis=1, keepdims=True)
    ang = np.radians(tilt_deg) * rng.uniform(0, 1, size=(len(n), 1))
    axes = -np.cos(ang) * n + np.sin(ang) * tilt
    return surf, n, mounts, axes


def assert_frames_valid(c):
    r = c.frames
    np.testing.assert_allclose(
        np.swapaxes(r, 1, 2) @ r, np.broadcast_to(np.eye(3), r.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    np.testing.assert_allclose(r[:, :, 2], c.normals, atol=1e-15)


def test_head_on_layout_on_ellipsoid_is_exact(ellipsoid):
    s = np.linspace(0.02, 0.04, 8)
    surf, n, mounts, _ = realistic_layout(ellipsoid, s)
    c = contacts_from_rays(ellipsoid, mounts, -n, SITE_IDS)
    assert c.ids == tuple(SITE_IDS) and len(c) == 8
    np.testing.assert_allclose(
        c.points_m, surf, atol=1e-12
    )  # normal line meets the surface at surf
    np.testing.assert_allclose(c.standoff_m, s, atol=1e-12)
    np.testing.assert_allclose(c.normals, -n, atol=1e-12)
    np.testing.assert_allclose(c.axis_normal_cos, 1.0, atol=1e-12)
    ref = ellipsoid.principal_curvatures(surf)
    np.testing.assert_allclose(c.k1, ref.k1)
    np.testing.assert_allclose(c.k2, ref.k2)
    assert_frames_valid(c)


@pytest.mark.parametrize("head_name", ["ellipsoid", "mesh_head"])
def test_tilted_realistic_layout_hits(request, head_name):
    head = request.getfixturevalue(head_name)
    s = np.array([0.02, 0.025, 0.03, 0.035, 0.04, 0.03, 0.025, 0.02])
    _, _, mounts, axes = realistic_layout(head, s, tilt_deg=10.0, seed=1)
    c = contacts_from_rays(head, mounts, axes, SITE_IDS)
    # The hit lies on the ray, on the surface, and at about the standoff (tilt <= 10 deg).
    np.testing.assert_allclose(c.points_m, c.mounts_m + c.standoff_m[:, None] * c.axes, atol=1e-12)
    assert np.all(c.standoff_m > 0.9 * s) and np.all(c.standoff_m < 1.2 * s)
    assert np.all(c.axis_normal_cos > np.cos(np.radians(25)))
    assert not head.contains(c.mounts_m).any()
    assert_frames_valid(c)
    assert np.all(np.isfinite(c.k1)) and np.all(c.k1 >= c.k2)


def test_paper_like_layout_on_mesh_head_agrees_with_ellipsoid_in_kind(mesh_head):
    """The bundled head mesh is head-like: the cranial sites (occiput, forehead) are convex with
    radii of curvature between 4 and 20 cm, as on the default ellipsoid."""
    s = np.full(8, 0.03)
    _, _, mounts, axes = realistic_layout(mesh_head, s, tilt_deg=0.0)
    c = contacts_from_rays(mesh_head, mounts, axes, SITE_IDS)
    cranial = slice(2, 6)
    assert np.all(c.k2[cranial] > 5.0) and np.all(c.k1[cranial] < 25.0)


def test_tangent_x_is_superior_axis_projection(ellipsoid):
    _, n, mounts, _ = realistic_layout(ellipsoid, np.full(8, 0.03))
    c = contacts_from_rays(ellipsoid, mounts, -n, SITE_IDS)
    ey = np.array([0.0, 1.0, 0.0])
    proj = ey - (c.normals @ ey)[:, None] * c.normals
    np.testing.assert_allclose(
        c.frames[:, :, 0], proj / np.linalg.norm(proj, axis=1, keepdims=True), atol=1e-12
    )
    np.testing.assert_allclose(
        c.frames[:, :, 1], np.cross(c.normals, c.frames[:, :, 0]), atol=1e-12
    )


def test_frame_at_the_vertex_falls_back_to_left_axis(ellipsoid):
    c = contacts_from_rays(ellipsoid, [[0.0, 0.13, 0.0]], [[0.0, -1.0, 0.0]], ["vertex"])
    # z = inward normal (0, -1, 0) is parallel to +y, so x = +x and y = z x x = +z.
    np.testing.assert_allclose(
        c.frames[0], np.column_stack([[1, 0, 0], [0, 0, 1], [0, -1, 0]]), atol=1e-15
    )
    assert c.standoff_m[0] == pytest.approx(0.03)


@settings(derandomize=True, max_examples=200)
@given(
    st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3)
)
def test_contact_frames_are_rotations_with_z_normal(v):
    z = np.asarray(v) / np.linalg.norm(v)
    r = contact_frames(z)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(r[:, 2], z, atol=1e-15)


def test_curvature_forms_have_the_principal_curvatures(ellipsoid):
    _, _n, mounts, axes = realistic_layout(ellipsoid, np.full(8, 0.03), tilt_deg=8.0)
    c = contacts_from_rays(ellipsoid, mounts, axes, SITE_IDS)
    k = np.linalg.eigvalsh(c.curvature_forms)
    np.testing.assert_allclose(k[:, 1], c.k1, rtol=1e-12)
    np.testing.assert_allclose(k[:, 0], c.k2, rtol=1e-12)


def test_contacts_are_read_only(ellipsoid):
    _, n, mounts, _ = realistic_layout(ellipsoid, np.full(8, 0.03))
    c = contacts_from_rays(ellipsoid, mounts, -n, SITE_IDS)
    with pytest.raises(ValueError):
        c.points_m[0, 0] = 1.0
    with pytest.raises(AttributeError):
        c.ids = ()


# --- errors -----------------------------------------------------------------------------------


@pytest.mark.parametrize("head_name", ["ellipsoid", "mesh_head"])
def test_ray_that_misses_names_the_iab(request, head_name):
    head = request.getfixturevalue(head_name)
    _, _n, mounts, axes = realistic_layout(head, np.full(8, 0.03))
    axes[0] = -axes[0]  # neck-L now points away from the head
    axes[3] = -axes[3]
    with pytest.raises(ContactError) as info:
        contacts_from_rays(head, mounts, axes, SITE_IDS)
    err = info.value
    assert str(err) == "IAB 'neck-L' ray misses the head"  # the first offender in order
    assert (err.index, err.iab_id, err.reason) == (0, "neck-L", "ray misses the head")
    assert isinstance(err, ValueError)


@pytest.mark.parametrize("head_name", ["ellipsoid", "mesh_head"])
def test_mount_inside_the_head_names_the_iab(request, head_name):
    head = request.getfixturevalue(head_name)
    surf, n, mounts, axes = realistic_layout(head, np.full(8, 0.03))
    mounts[6] = surf[6] - 0.01 * n[6]  # chin-L 1 cm under the skin
    with pytest.raises(ContactError, match=r"^IAB 'chin-L' mount lies inside the head$") as info:
        contacts_from_rays(head, mounts, axes, SITE_IDS)
    assert info.value.index == 6


def test_mount_on_the_surface_is_refused(ellipsoid):
    surf, n, mounts, axes = realistic_layout(ellipsoid, np.full(8, 0.03))
    for k, direction in ((1, -n[1]), (1, n[1])):  # pointing in or out from the skin
        m = mounts.copy()
        a = axes.copy()
        m[k], a[k] = surf[k] + 0.1 * ON_SURFACE_TOLERANCE_M * n[k], direction
        with pytest.raises(ContactError, match=r"^IAB 'neck-R' mount lies on the head surface"):
            contacts_from_rays(ellipsoid, m, a, SITE_IDS)


def test_zero_axis_is_refused(ellipsoid):
    _, _n, mounts, axes = realistic_layout(ellipsoid, np.full(8, 0.03))
    axes[4] = 0.0
    with pytest.raises(
        ContactError, match=r"^IAB 'forehead-L' axis must be a finite non-zero vector$"
    ):
        contacts_from_rays(ellipsoid, mounts, axes, SITE_IDS)


def test_shape_mismatch_is_a_plain_value_error(ellipsoid):
    with pytest.raises(ValueError, match="need mounts_m"):
        contacts_from_rays(ellipsoid, np.zeros((2, 3)), np.ones((2, 3)), ["a"])


# --- batched sites ----------------------------------------------------------------------------


def test_site_contacts_batched_matches_per_layout(mesh_head):
    layouts = []
    for seed, s in enumerate((0.02, 0.03, 0.04)):
        _, _, mounts, axes = realistic_layout(mesh_head, np.full(8, s), tilt_deg=6.0, seed=seed)
        layouts.append((mounts, axes))
    mounts = np.stack([m for m, _ in layouts])
    axes = np.stack([a for _, a in layouts])
    axes[2, 5] = -axes[2, 5]  # one failing site does not stop the batch
    sites = site_contacts(mesh_head, mounts, axes)
    assert sites.status.shape == (3, 8) and sites.frames.shape == (3, 8, 3, 3)
    assert sites.status[2, 5] == SiteStatus.MISSES and sites.ok.sum() == 23
    assert np.isnan(sites.points_m[2, 5]).all()
    for i in range(2):
        one = contacts_from_rays(mesh_head, mounts[i], axes[i], SITE_IDS)
        np.testing.assert_allclose(sites.points_m[i], one.points_m, atol=1e-15)
        np.testing.assert_allclose(sites.frames[i], one.frames, atol=1e-15)
        np.testing.assert_allclose(sites.k1[i], one.k1, atol=1e-12)
