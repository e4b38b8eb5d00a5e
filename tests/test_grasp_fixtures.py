"""Shared test layouts for the grasp tests (sphere and ellipsoid heads, analytic frames)."""

from __future__ import annotations

import numpy as np

from iabcli.grasp.actuators import AnalyticDomeActuator


def tangent_frame(normal):
    """Right-handed frame (x, y, z = normal) as columns."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, n)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(n, x), n])


def sphere_contacts(directions, radius_m=0.09):
    """Contact points on a sphere at outward ``directions`` with inward-normal frames."""
    d = np.asarray(directions, dtype=float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    return radius_m * d, np.array([tangent_frame(-u) for u in d])


#: A paper-like 8-IAB layout (left/right pairs at the neck, occiput, forehead and chin sides).
PAPER_LIKE_DIRECTIONS = np.array(
    [
        [0.35, 0.25, -0.90],
        [-0.35, 0.25, -0.90],  # occipital skull base (posterior, below)
        [0.55, -0.60, -0.55],
        [-0.55, -0.60, -0.55],  # neck
        [0.30, 0.55, 0.78],
        [-0.30, 0.55, 0.78],  # forehead
        [0.80, -0.45, 0.40],
        [-0.80, -0.45, 0.40],  # chin / jaw sides
    ]
)


def paper_like(radius_m=0.09, standoff_m=0.012):
    pts, fr = sphere_contacts(PAPER_LIKE_DIRECTIONS, radius_m)
    n = len(pts)
    return pts, fr, np.full(n, standoff_m), [AnalyticDomeActuator() for _ in range(n)]


def ellipsoid_contacts(directions, semi_axes_m=(0.075, 0.10, 0.09)):
    """Contact points on an ellipsoid head along outward ``directions`` from its centre."""
    a = np.asarray(semi_axes_m, dtype=float)
    d = np.asarray(directions, dtype=float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    t = 1.0 / np.sqrt(np.sum((d / a) ** 2, axis=1))
    pts = d * t[:, None]
    out = pts / a**2
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return pts, np.array([tangent_frame(-u) for u in out])


def paper_like_ellipsoid(standoff_m=0.012):
    pts, fr = ellipsoid_contacts(PAPER_LIKE_DIRECTIONS)
    n = len(pts)
    return pts, fr, np.full(n, standoff_m), [AnalyticDomeActuator() for _ in range(n)]


# The helpers above are shared by the grasp tests; these check the helpers themselves.


def test_fixture_frames_are_right_handed_with_inward_normals():
    pts, fr = ellipsoid_contacts(PAPER_LIKE_DIRECTIONS)
    a = np.array([0.075, 0.10, 0.09])
    np.testing.assert_allclose(np.sum((pts / a) ** 2, axis=1), 1.0)
    np.testing.assert_allclose(
        np.swapaxes(fr, 1, 2) @ fr, np.broadcast_to(np.eye(3), fr.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(fr), 1.0)
    assert np.all(np.sum(fr[:, :, 2] * pts, axis=1) < 0)  # z points into the head
