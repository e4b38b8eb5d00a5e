"""Shared mechanisms for the control tests: a paper-like 8-IAB layout on an ellipsoid head with the
analytic dome actuator (closed form, so the tests do not depend on the membrane solver)."""

from __future__ import annotations

import numpy as np

from iabcli.grasp.actuators import AnalyticDomeActuator
from iabcli.mechanism import Mechanism

#: Outward directions of the eight contacts (neck, occiput, forehead and chin/jaw pairs).
DIRECTIONS = np.array(
    [
        [0.35, 0.25, -0.90],
        [-0.35, 0.25, -0.90],
        [0.55, -0.60, -0.55],
        [-0.55, -0.60, -0.55],
        [0.30, 0.55, 0.78],
        [-0.30, 0.55, 0.78],
        [0.80, -0.45, 0.40],
        [-0.80, -0.45, 0.40],
    ]
)
SEMI_AXES_M = np.array([0.075, 0.10, 0.09])


def _frame(inward):
    n = inward / np.linalg.norm(inward)
    a = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = a - (a @ n) * n
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(n, x), n])


def mean_curvature(points_m, semi_axes_m):
    """Mean curvature (1/m) of the ellipsoid with ``semi_axes_m`` at surface points (n, 3)."""
    a2 = np.asarray(semi_axes_m, float) ** 2
    h = np.sqrt(np.sum(points_m**2 / a2**2, axis=1))
    return np.abs(np.sum(points_m**2, axis=1) - a2.sum()) / (2 * np.prod(a2) * h**3)


def ellipsoid_mechanism(
    model: str = "soft-finger",
    standoff_m: float = 0.012,
    mass_kg: float = 5.0,
    time_constant_s: float = 0.05,
    max_rate_pa_s: float = 69e3,
    tilt_axes: bool = False,
    sphere: bool = False,
) -> Mechanism:
    """The 8-IAB test mechanism (IAB axes along the normals unless ``tilt_axes``); ``sphere``:
    a spherical head of radius 0.09 m instead of the ellipsoid."""
    semi = np.full(3, 0.09) if sphere else SEMI_AXES_M
    d = DIRECTIONS / np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)
    t = 1.0 / np.sqrt(np.sum((d / semi) ** 2, axis=1))
    pts = d * t[:, None]
    out = pts / semi**2
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    kappa = mean_curvature(pts, semi)
    frames = np.array([_frame(-u) for u in out])
    axes = frames[:, :, 2].copy()
    if tilt_axes:
        axes = axes + 0.15 * frames[:, :, 0]
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    n = len(pts)
    s = np.full(n, standoff_m)
    # equal dataclass instances: the plant evaluates them in one vectorised call
    act = AnalyticDomeActuator()
    a = semi
    inertia = (
        mass_kg
        / 5.0
        * np.diag([a[1] ** 2 + a[2] ** 2, a[0] ** 2 + a[2] ** 2, a[0] ** 2 + a[1] ** 2])
    )
    return Mechanism(
        name="test-8iab",
        ids=tuple(f"iab-{k}" for k in range(n)),
        mounts_m=pts - s[:, None] * axes,
        axes=axes,
        points_m=pts,
        frames=frames,
        standoff_m=s,
        curvatures_per_m=np.column_stack([kappa, kappa]),
        actuators=tuple(act for _ in range(n)),
        disc_radius_m=np.full(n, 0.0275),
        thickness_m=np.full(n, 0.0025),
        contact_model=model,
        friction=0.5,
        torsional_friction_m=None,
        p_min_pa=20e3,
        p_max_pa=100e3,
        max_rate_pa_s=max_rate_pa_s,
        time_constant_s=time_constant_s,
        head_mass_kg=mass_kg,
        head_inertia_kg_m2=inertia,
        head_com_m=np.zeros(3),
        correction_box=np.r_[[5e-3] * 3, [np.radians(3)] * 3],
        valves=np.arange(n),
        iab_density_kg_m3=np.full(n, 1070.0),
    )


def sphere_plant_and_statics():
    """Operating point, contact plant and the grasp core's non-linear statics of the spherical-head
    fixture: the two independent equilibrium models the control tests compare."""
    from iabcli.control.plant import build_plant
    from iabcli.grasp.actuators import contact_radii_m, normal_stiffnesses_n_per_m
    from iabcli.grasp.linear_model import contact_stiffness
    from iabcli.grasp.operating import nonlinear_statics, operating_point

    mech = ellipsoid_mechanism(sphere=True)
    op = operating_point(
        mech.points_m,
        mech.frames,
        mech.standoff_m,
        mech.contact_model,
        mech.friction,
        None,
        mech.actuators,
        mech.p_min_pa,
        mech.p_max_pa,
        mech.head_mass_kg,
        mech.head_com_m,
        cone_margin=0.2,
        min_normal_force_n=0.1,
    )
    plant = build_plant(mech, op)
    kn = normal_stiffnesses_n_per_m(mech.actuators, op.pressures_pa, mech.standoff_m)
    c = contact_radii_m(mech.actuators, op.pressures_pa, mech.standoff_m)
    ns = nonlinear_statics(
        mech.points_m,
        mech.frames,
        mech.standoff_m,
        mech.actuators,
        mech.contact_model,
        op.contact_forces,
        contact_stiffness(kn, c, mech.contact_model),
        mech.head_mass_kg,
        mech.head_com_m,
        mech.axes,
    )
    return op, plant, ns


def test_fixture_frames_are_orthonormal_and_inward():
    m = ellipsoid_mechanism()
    for f, p in zip(m.frames, m.points_m, strict=False):
        assert np.allclose(f.T @ f, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(f), 1.0)
        assert f[:, 2] @ p < 0  # inward normal points towards the head centre


def test_fixture_mean_curvature_of_a_sphere():
    pts = np.array([[0.09, 0, 0], [0, 0, -0.09]])
    assert np.allclose(mean_curvature(pts, [0.09] * 3), 1 / 0.09)


class ThreeMethodsOnly:
    """An actuator model with the protocol's three force methods only (no combined
    ``force_stiffness_gain``): the evaluators must fall back to the three calls."""

    def __init__(self, model=None):
        self.model = AnalyticDomeActuator(disc_radius_m=0.03) if model is None else model

    def normal_force_n(self, pressure_pa, standoff_m):
        return self.model.normal_force_n(pressure_pa, standoff_m)

    def normal_stiffness_n_per_m(self, pressure_pa, standoff_m):
        return self.model.normal_stiffness_n_per_m(pressure_pa, standoff_m)

    def force_gain_n_per_pa(self, pressure_pa, standoff_m):
        return self.model.force_gain_n_per_pa(pressure_pa, standoff_m)
