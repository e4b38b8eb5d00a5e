"""Wrench capacity: closed forms on six ±axis contacts."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from conic_reference import assert_data_equal, bits
from test_grasp_fixtures import sphere_contacts

from iabcli.grasp.matrix import grasp_matrix
from iabcli.grasp.operating import GRAVITY_M_S2, gravity_wrench
from iabcli.grasp.wrench import (
    DIRECTION_NAMES,
    DIRECTIONS,
    WrenchCapacityProblem,
    wrench_capacity,
)

R = 0.09
AXES6 = np.vstack([np.eye(3), -np.eye(3)])
F_LO, F_HI = 5.0, 60.0


def test_frictionless_force_capacity_in_closed_form():
    # Along x only the ±x contacts act: λ = f(−x contact) … max = F_hi − F_lo. Along z with the
    # weight W: +z (lifting) λ = W + f_top − f_bottom ≤ W + F_hi − F_lo; −z: F_hi − F_lo − W.
    pts, fr = sphere_contacts(AXES6, R)
    mass = 2.0
    w = mass * GRAVITY_M_S2
    cap = wrench_capacity(
        grasp_matrix(pts, fr, "frictionless"),
        "frictionless",
        np.full(6, F_LO),
        np.full(6, F_HI),
        0.0,
        None,
        gravity_wrench(mass),
        R,
    )
    span = F_HI - F_LO
    np.testing.assert_allclose(
        cap.capacity[:6], [span, span, span, span, span + w, span - w], rtol=1e-6
    )
    np.testing.assert_allclose(cap.capacity[6:], 0.0, atol=1e-6)
    assert cap.worst_force[0] == DIRECTION_NAMES[5]
    assert cap.head_weight_n == pytest.approx(w)
    assert cap.force_to_weight[5] == pytest.approx((span - w) / w, rel=1e-6)


def test_soft_finger_moment_capacity_about_z_in_closed_form():
    # Without weight, moment about z: the four equatorial contacts each give R μ f_n and the two
    # polar contacts give their torsion γ f_n, all at F_hi: 4 R μ F_hi + 2 γ F_hi.
    pts, fr = sphere_contacts(AXES6, R)
    mu, gamma = 0.4, 0.006
    cap = wrench_capacity(
        grasp_matrix(pts, fr, "soft-finger"),
        "soft-finger",
        np.full(6, F_LO),
        np.full(6, F_HI),
        mu,
        np.full(6, gamma),
        np.zeros(6),
        R,
    )
    expected = 4 * R * mu * F_HI + 2 * gamma * F_HI
    assert cap.capacity[10] == pytest.approx(expected, rel=1e-6)
    assert cap.capacity[11] == pytest.approx(expected, rel=1e-6)


def test_a_head_that_cannot_be_held_has_zero_capacity():
    pts, fr = sphere_contacts(AXES6[:3], R)  # only +x, +y, +z contacts
    cap = wrench_capacity(
        grasp_matrix(pts, fr, "frictionless"),
        "frictionless",
        np.full(3, F_LO),
        np.full(3, F_HI),
        0.0,
        None,
        gravity_wrench(5.0),
        R,
    )
    np.testing.assert_allclose(cap.capacity, 0.0)
    assert all(s == "infeasible" for s in cap.status)


def _layouts(rng):
    """Contact layouts of every model: axis contacts (G with many exact zeros) and random ones;
    some cannot hold the head (zero capacity)."""
    for model in ("frictionless", "point-with-friction", "soft-finger"):
        for n in (3, 6, 9):
            axis = n == 6
            pts, fr = sphere_contacts(AXES6 if axis else rng.normal(size=(n, 3)), R)
            lo = rng.uniform(1.0, 5.0, n)
            hi = lo + rng.uniform(0.0, 50.0, n)
            hi[0] = lo[0]  # a fixed normal force
            yield (
                model,
                grasp_matrix(pts, fr, model),
                lo,
                hi,
                rng.uniform(0.2, 0.8, n),
                (rng.uniform(0.0, 0.01, n)),
            )


def test_direct_program_equals_cvxpy_bit_for_bit_and_within_tolerance():
    rng = np.random.default_rng(4)
    wg = gravity_wrench(4.0)
    statuses = set()
    for model, g, lo, hi, mu, gam in _layouts(rng):
        mine = WrenchCapacityProblem(g, model)
        ref = WrenchCapacityProblem(g, model, via_cvxpy=True)
        for d in DIRECTIONS:
            named = {"d": d, "wg": wg, "flo": lo, "fhi": hi, "mu": mu, "gamma": gam}
            for name, v in named.items():
                getattr(ref, name).value = v
            assert_data_equal(ref.problem, mine.program, mine.layout.vector(named))
            (c1, s1), (c2, s2) = (
                ref.solve(d, wg, lo, hi, mu, gam),
                mine.solve(d, wg, lo, hi, mu, gam),
            )
            # (the capacities themselves are checked against hand-derived values above)
            assert s1 == s2 and np.array_equal(bits([c1]), bits([c2]))
            statuses.add(s1)
    assert {"optimal", "infeasible"} <= statuses


def test_the_directions_are_the_named_unit_wrenches():
    assert np.array_equal(DIRECTIONS, np.kron(np.eye(6), [[1.0], [-1.0]]))
    assert DIRECTION_NAMES[2].startswith("+") and "y" in DIRECTION_NAMES[2]
    assert DIRECTION_NAMES[11].startswith("−") and "moment" in DIRECTION_NAMES[11]
