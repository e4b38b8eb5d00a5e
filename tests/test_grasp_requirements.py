"""Clinical requirements: gravity directions, worst displacement, the verdict, the gentlest hold."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import MECHANISMS

from iabcli.grasp.operating import GRAVITY_M_S2, HoldObjective, operating_point
from iabcli.grasp.requirements import (
    ClinicalRequirements,
    Pose,
    VerdictRow,
    gravity_direction,
    pose_gravity_wrenches,
    worst_displacement,
)


def test_gravity_direction_of_couch_tilts():
    np.testing.assert_allclose(gravity_direction(0, 0), [0, 0, -1], atol=1e-15)
    # head end up by 90°: gravity points to the feet (−y)
    np.testing.assert_allclose(gravity_direction(math.pi / 2, 0), [0, -1, 0], atol=1e-15)
    # left side down by 90° (right-handed roll about y): gravity points to the left (+x)
    np.testing.assert_allclose(gravity_direction(0, math.pi / 2), [1, 0, 0], atol=1e-15)
    rng = np.random.default_rng(0)
    for a, b in rng.uniform(-0.5, 0.5, (20, 2)):
        assert np.linalg.norm(gravity_direction(a, b)) == pytest.approx(1.0)


def test_pose_wrenches_carry_the_weight_and_its_moment():
    req = ClinicalRequirements(poses=(Pose(), Pose("tilt", math.radians(10), 0.0)))
    w = pose_gravity_wrenches(req, 5.0, [0.0, 0.01, 0.0])
    assert w.shape == (2, 6)
    np.testing.assert_allclose(np.linalg.norm(w[:, :3], axis=1), 5 * GRAVITY_M_S2)
    np.testing.assert_allclose(w[:, 3:], np.cross([0.0, 0.01, 0.0], w[:, :3]))


def test_worst_displacement_of_a_diagonal_compliance():
    c = np.diag([1e-4, 2e-4, 3e-4, 1e-2, 2e-2, 4e-2])
    t, r = worst_displacement(c, 5.0, 0.5)
    assert t == pytest.approx(5.0 * 3e-4) and r == pytest.approx(0.5 * 4e-2)
    c[0, 3] = c[3, 0] = 1e-3  # coupling adds the moment's share to the translation
    t, _ = worst_displacement(c, 5.0, 0.5)
    assert t == pytest.approx(5.0 * 3e-4 + 0.5 * 1e-3)


def test_verdict_row_margins_and_the_statement():
    up = VerdictRow("skin", 12.0, 10.0, "kPa", True, False, "x")
    low = VerdictRow("box", 0.5, 1.0, "of the box", False, False, "y")
    assert up.margin == pytest.approx(-0.2) and low.margin == pytest.approx(-0.5)
    from iabcli.grasp.requirements import Verdict

    v = Verdict((up, low))
    assert not v.passed and v.statement().startswith("does NOT meet the requirements: skin 12")
    ok = Verdict((VerdictRow("skin", 8.0, 10.0, "kPa", True, True, "x"),))
    assert ok.statement() == "meets the requirements"


def test_box_vertices_of_an_asymmetric_box():
    req = ClinicalRequirements(
        box_minus=np.array([0.002, 0.003, 0.0, 0.0, 0.0, 0.0]),
        box_plus=np.array([0.004, 0.003, 0.0, 0.0, 0.0, 0.0]),
    )
    v = req.box_vertices()
    assert v.shape == (6, 4)
    assert set(map(tuple, v[:2].T.round(6))) == {
        (-0.002, -0.003), (-0.002, 0.003), (0.004, -0.003), (0.004, 0.003)
    }  # fmt: skip


def _hold(mech, objective, **kw):
    act = mech.actuated_mask
    area = np.where(act, np.nan, mech.support_area_m2) if not act.all() else None
    return operating_point(
        mech.points_m, mech.frames, mech.standoff_m, mech.contact_model, mech.friction,
        mech.torsional_friction_m, mech.actuators, np.where(act, mech.p_min_pa, 0.0),
        np.where(act, mech.p_max_pa, 0.0), mech.head_mass_kg, mech.head_com_m,
        objective=objective, skin_area_m2=area, **kw,
    )  # fmt: skip


LAYOUTS = sorted(MECHANISMS.glob("*.yaml"))


@pytest.mark.parametrize("path", LAYOUTS, ids=[p.stem for p in LAYOUTS])
def test_gentlest_hold_is_never_harsher_than_the_mid_range_hold(path):
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism

    mech = build_mechanism(load_layout(path))
    gentle = _hold(mech, HoldObjective.PEAK_SKIN_PRESSURE)
    mid = _hold(mech, HoldObjective.MID_RANGE)
    assert gentle.feasible and mid.feasible
    assert gentle.skin_pressure_pa.max() <= mid.skin_pressure_pa.max() * (1 + 1e-6)
    assert gentle.squeeze_n <= mid.squeeze_n * (1 + 1e-6)
    if mech.actuated_mask.all():
        np.testing.assert_allclose(gentle.skin_pressure_pa, gentle.pressures_pa)


def test_headrest_carries_the_head_and_the_bladders_sit_near_their_floor():
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism

    mech = build_mechanism(load_layout(MECHANISMS / "headrest-8iab.yaml"))
    op = _hold(mech, HoldObjective.PEAK_SKIN_PRESSURE)
    assert op.feasible, op.reason
    act = mech.actuated_mask
    weight = mech.head_mass_kg * GRAVITY_M_S2
    assert op.normal_forces_n[~act][0] >= 0.9 * weight  # the headrest carries the weight
    # every bladder within 1.5 kPa of its 1 psi floor, all under the 10 kPa skin limit
    assert np.all(op.pressures_pa[act] <= mech.p_min_pa + 1.5e3)
    assert op.skin_pressure_pa.max() <= 10e3
    assert op.skin_pressure_pa[~act][0] == pytest.approx(op.normal_forces_n[~act][0] / 80e-4)


def test_one_hold_for_two_poses_balances_both():
    """A 10° head-up tilt as a second pose: the same pressures hold the head in both, each with
    its own friction reactions."""
    from test_grasp_fixtures import paper_like

    from iabcli.grasp.matrix import grasp_matrix

    pts, fr, s, acts = paper_like()
    req = ClinicalRequirements(poses=(Pose(), Pose("head-up", math.radians(10.0), 0.0)))
    wgs = pose_gravity_wrenches(req, 5.0)
    op = operating_point(
        pts, fr, s, "soft-finger", 0.5, None, acts, 20e3, 100e3, 5.0,
        objective=HoldObjective.PEAK_SKIN_PRESSURE, gravity_wrenches=wgs,
    )  # fmt: skip
    assert op.feasible, op.reason
    g = grasp_matrix(pts, fr, "soft-finger")
    for k in range(2):
        np.testing.assert_allclose(
            g @ op.pose_contact_forces[k].reshape(-1) + wgs[k], 0, atol=1e-3 * 49
        )
    np.testing.assert_allclose(op.pose_contact_forces[0][:, 2], op.pose_contact_forces[1][:, 2])
