"""Grasp matrix, selection matrices, null space, Plücker lines and grasp classes."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from test_grasp_fixtures import paper_like_ellipsoid, sphere_contacts, tangent_frame

from iabcli.errors import InputError
from iabcli.grasp.matrix import (
    CONTACT_MODELS,
    actuation_jacobian,
    characteristic_length_m,
    contact_dim,
    describe_directions,
    grasp_classes,
    grasp_matrix,
    grasp_null_space,
    grasp_rank,
    plucker_lines,
    selection_matrix,
    unresisted_twists,
)

R = 0.09


def _wrench_brute(points, frames, model, f):
    """Second method: sum the contact forces and moments explicitly."""
    mc = contact_dim(model)
    w = np.zeros(6)
    for c, r, fi in zip(points, frames, f.reshape(-1, mc), strict=False):
        if model == "frictionless":
            force, mn = fi[0] * r[:, 2], 0.0
        else:
            force, mn = r @ fi[:3], (fi[3] if model == "soft-finger" else 0.0)
        w[:3] += force
        w[3:] += np.cross(c, force) + mn * r[:, 2]
    return w


@pytest.mark.parametrize("model", CONTACT_MODELS)
def test_selection_matrix_shapes_and_rank(model):
    b = selection_matrix(model)
    assert b.shape == (6, contact_dim(model))
    assert np.linalg.matrix_rank(b) == contact_dim(model)


def test_unknown_model_is_a_domain_error_without_a_file_key():
    from iabcli.errors import IabError
    from iabcli.grasp.contact_model import ContactModel, UnknownContactModelError

    with pytest.raises(UnknownContactModelError, match="unknown contact model") as info:
        selection_matrix("sticky")
    assert isinstance(info.value, IabError) and not isinstance(info.value, InputError)
    assert ContactModel("soft-finger") == "soft-finger" and ContactModel.SOFT_FINGER.dim == 4


@pytest.mark.parametrize("model", CONTACT_MODELS)
def test_grasp_matrix_matches_explicit_sum_of_forces_and_moments(model):
    rng = np.random.default_rng(1)
    pts, fr = sphere_contacts(rng.normal(size=(5, 3)), R)
    pts = pts + rng.normal(scale=0.01, size=pts.shape)  # not through the centre
    g = grasp_matrix(pts, fr, model)
    f = rng.normal(size=g.shape[1])
    np.testing.assert_allclose(g @ f, _wrench_brute(pts, fr, model, f), atol=1e-12)


def test_grasp_matrix_is_batched_over_layouts():
    rng = np.random.default_rng(2)
    pts = rng.normal(scale=0.1, size=(7, 4, 3))
    fr = np.array([[tangent_frame(v) for v in rng.normal(size=(4, 3))] for _ in range(7)])
    gb = grasp_matrix(pts, fr, "soft-finger")
    assert gb.shape == (7, 6, 16)
    for k in range(7):
        np.testing.assert_allclose(gb[k], grasp_matrix(pts[k], fr[k], "soft-finger"))


def test_two_point_contacts_have_rank_five_missing_rotation_about_their_line():
    pts, fr = sphere_contacts([[0, 0, 1], [0, 0, -1]], R)
    g = grasp_matrix(pts, fr, "point-with-friction")
    assert grasp_rank(g, R) == 5
    names = describe_directions(unresisted_twists(g, R), R)
    assert names == ("rotation about z (anterior axis)",)


def test_ten_frictionless_contacts_on_a_sphere_have_rank_three():
    # Every normal passes through the centre, so no contact force has a moment about it.
    rng = np.random.default_rng(3)
    pts, fr = sphere_contacts(rng.normal(size=(10, 3)), R)
    g = grasp_matrix(pts, fr, "frictionless")
    assert grasp_rank(g, R) == 3
    assert set(describe_directions(unresisted_twists(g, R), R)) == {
        "rotation about x (left–right axis)",
        "rotation about y (superior axis)",
        "rotation about z (anterior axis)",
    }


def test_null_space_of_three_equatorial_point_contacts_is_the_pairwise_squeezes():
    ang = np.radians([90.0, 210.0, 330.0])
    pts, fr = sphere_contacts(np.column_stack([np.cos(ang), np.sin(ang), np.zeros(3)]), R)
    g = grasp_matrix(pts, fr, "point-with-friction")
    assert grasp_rank(g, R) == 6
    ns = grasp_null_space(g, R)
    assert ns.shape == (9, 3)
    # Hand-derived squeeze between contacts i and j: force along (c_j − c_i) at i and the
    # opposite at j, expressed in each contact frame (R_iᵀ).
    squeezes = []
    for i, j in [(0, 1), (1, 2), (0, 2)]:
        f = np.zeros((3, 3))
        d = (pts[j] - pts[i]) / np.linalg.norm(pts[j] - pts[i])
        f[i], f[j] = fr[i].T @ d, fr[j].T @ (-d)
        squeezes.append(f.reshape(-1))
    sq = np.array(squeezes).T
    np.testing.assert_allclose(g @ sq, 0, atol=1e-12)
    proj_ns = ns @ ns.T
    q, _ = np.linalg.qr(sq)
    np.testing.assert_allclose(proj_ns, q @ q.T, atol=1e-10)


def test_rank_does_not_depend_on_the_length_unit():
    pts, fr, _, _ = paper_like_ellipsoid()
    for model in CONTACT_MODELS:
        g_m = grasp_matrix(pts, fr, model)
        g_mm = grasp_matrix(1e3 * pts, fr, model)
        assert grasp_rank(g_m, characteristic_length_m(pts)) == grasp_rank(
            g_mm, characteristic_length_m(1e3 * pts)
        )


def test_plucker_rows_give_the_normal_approach_speed():
    rng = np.random.default_rng(4)
    pts = rng.normal(scale=0.1, size=(6, 3))
    nrm = rng.normal(size=(6, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    v, w = rng.normal(size=3), rng.normal(size=3)
    speed = np.sum(nrm * (v + np.cross(w, pts)), axis=1)  # n·(velocity of the head point)
    np.testing.assert_allclose(plucker_lines(pts, nrm) @ np.concatenate([v, w]), speed)
    # the frictionless grasp matrix has the Plücker lines as columns
    fr = np.array([tangent_frame(u) for u in nrm])
    np.testing.assert_allclose(
        grasp_matrix(pts, fr, "frictionless"), plucker_lines(pts, nrm).T, atol=1e-12
    )


def test_grasp_classes():
    pts, fr, _, _ = paper_like_ellipsoid()
    length = float(characteristic_length_m(pts))
    soft = grasp_classes(
        grasp_matrix(pts, fr, "soft-finger"), actuation_jacobian(fr, "soft-finger"), length
    )
    assert soft.rank_g == 6 and soft.null_space_dim == 26
    assert soft.labels == ("graspable", "defective", "hyperstatic")
    # 32 force components, 8 actuated normals, rank 6: 𝒩(G) ∩ 𝒩(Jᵀ) has dim ≥ 26 − 8 = 18
    assert soft.hyperstatic_dim >= 18
    fl = grasp_classes(
        grasp_matrix(pts, fr, "frictionless"), actuation_jacobian(fr, "frictionless"), length
    )
    assert fl.labels == ("graspable",) and not fl.hyperstatic and not fl.defective
    p3, f3 = sphere_contacts(np.eye(3), R)
    three = grasp_classes(
        grasp_matrix(p3, f3, "frictionless"), actuation_jacobian(f3, "frictionless"), R
    )
    assert three.labels == ("indeterminate",) and three.rank_g == 3
    assert len(three.unresisted) == 3


def test_describe_directions_names_mixed_directions():
    names = describe_directions(np.array([[1.0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1, 1]]).T, 0.1)
    assert names[0] == "translation along x (left–right)"
    assert names[1] == "rotation about (0.00, 0.71, 0.71)"


def test_names_never_outnumber_the_dimensions():
    """A rotation subspace tilted by 1e-5 towards translation (what the SVD of a layout whose
    normals all pass through the centre returns) is still named as 3 directions, not 6."""
    from iabcli.grasp.matrix import describe_directions

    b = np.zeros((6, 3))
    b[3, 0] = b[4, 1] = b[5, 2] = 1.0
    b[0, 0], b[1, 1], b[2, 2] = 3e-5, -2e-5, 1e-5
    names = describe_directions(b, 0.09)
    assert names == (
        "rotation about x (left–right axis)",
        "rotation about y (superior axis)",
        "rotation about z (anterior axis)",
    )
    rng = np.random.default_rng(4)
    for d in range(1, 7):
        basis = rng.normal(size=(6, d))
        basis[:, 0] = 0.0
        basis[3, 0] = 1.0  # one coordinate axis plus random directions
        assert len(describe_directions(basis + 1e-5 * rng.normal(size=(6, d)), 0.09)) == d


def test_sphere_held_by_four_antipodal_pairs_through_its_centre():
    """Issue 13 item 7: every normal passes through the centre, so no valve makes a moment: the
    manipulation map has rank 3 and exactly the three rotations are named, while the three
    translational semi-axes are non-zero."""
    from iabcli.grasp.actuators import AnalyticDomeActuator
    from iabcli.grasp.analysis import analyze_contacts

    d = np.array([[1.0, 0.2, 0.1], [0.1, 1.0, -0.3], [-0.2, 0.3, 1.0], [0.6, -0.6, 0.5]])
    pts, fr = sphere_contacts(np.vstack([d, -d]), R)
    a = analyze_contacts(
        pts, fr, np.full(8, 0.012), "soft-finger", 0.5, None,
        [AnalyticDomeActuator() for _ in range(8)], 20e3, 100e3, 0.0,
        linearise_when_infeasible=True,
    )  # fmt: skip
    assert a.manipulability is not None
    assert np.linalg.matrix_rank(a.linear.manipulation, tol=1e-9 * R) == 3
    assert np.all(a.manipulability.translational_semi_axes_mm > 1e-3)
    assert set(a.uncontrollable_dofs) == {
        "rotation about x (left–right axis): not controllable",
        "rotation about y (superior axis): not controllable",
        "rotation about z (anterior axis): not controllable",
    }
