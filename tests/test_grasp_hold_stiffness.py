"""The holding-stiffness floor as a constraint of the hold (iabcli.grasp.hold_stiffness)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from iabcli.grasp.hold_stiffness import BISECTION_STEPS, hold_displacements, stiffened_hold
from iabcli.grasp.linear_model import LinearModel
from iabcli.grasp.operating import HoldObjective, OperatingPoint
from iabcli.grasp.requirements import DEFAULT_REQUIREMENTS, worst_displacement

MECHANISMS = Path(__file__).resolve().parents[1] / "mechanisms"


# --- the search on an analytic family: compliance 1/(k₀ + c·floor) --------------------------


def _op(p: np.ndarray, feasible: bool = True) -> OperatingPoint:
    n = p.size
    return OperatingPoint(
        feasible, "", p, np.zeros((n, 4)), np.ones(n), np.zeros(n), 1.0, np.zeros(n),
        np.zeros(6), 1, "optimal",
    )  # fmt: skip


def _lin(k_n_per_m: float) -> LinearModel:
    """A head held isotropically: translation stiffness k, rotation stiffness k·(0.1 m)²."""
    stiff = np.diag([k_n_per_m] * 3 + [k_n_per_m * 1e-2] * 3)
    z = np.zeros((6, 1))
    return LinearModel(
        np.ones(4), np.zeros((4, 1)), stiff, np.linalg.inv(stiff), z, np.zeros((4, 1)), z, 6, ()
    )


def _family(k0: float, per_pa: float):
    """The hold at a floor sits on the floor; its stiffness grows linearly with the floor."""
    solves: list[np.ndarray] = []

    def solve(floor: np.ndarray) -> OperatingPoint:
        solves.append(floor.copy())
        return _op(floor.copy())

    def linearise(op: OperatingPoint) -> LinearModel:
        return _lin(k0 + per_pa * float(np.max(op.pressures_pa)))

    return solve, linearise, solves


REQ = replace(DEFAULT_REQUIREMENTS, disturbance_force_n=5.0, disturbance_moment_nm=0.0)


def test_a_hold_that_already_meets_the_floor_is_kept_unchanged():
    solve, linearise, solves = _family(k0=1e5, per_pa=0.0)  # 0.05 mm under 5 N
    gentle = _op(np.full(3, 2e3))
    st = stiffened_hold(REQ, gentle, solve, linearise, np.full(3, 2e3), np.full(3, 50e3),
                        np.ones(3, bool))  # fmt: skip
    assert st.operating is gentle and not st.raised and st.attainable and solves == []
    assert st.translation_m == pytest.approx(5.0 / 1e5)


def test_bisection_finds_the_least_firm_floor_that_meets_the_limit():
    """Limit 1 mm under 5 N: stiffness must reach 5000 N/m = 1000 + 0.5·floor → floor 8 kPa;
    the search over [2, 10] kPa (the skin limit caps it) lands within 2⁻⁶ of the room above."""
    solve, linearise, solves = _family(k0=1000.0, per_pa=0.5)
    lo, hi = np.full(3, 2e3), np.full(3, 50e3)
    st = stiffened_hold(REQ, _op(lo.copy()), solve, linearise, lo, hi, np.ones(3, bool))
    assert st.raised and st.attainable
    room = 10e3 - 2e3
    floor = float(np.max(st.floor_pa))
    assert 8e3 - 1e-6 <= floor <= 8e3 + room * 2.0**-BISECTION_STEPS
    assert st.translation_m <= REQ.max_translation_m
    # the gentlest and the firmest hold are reported: 5 N / 2000 N/m and 5 N / 6000 N/m
    assert st.gentlest_translation_m == pytest.approx(5.0 / 2000.0)
    assert st.firmest_translation_m == pytest.approx(5.0 / 6000.0)
    assert len(solves) == 1 + BISECTION_STEPS
    # the skin limit caps the raise: no floor above 10 kPa was tried
    assert max(float(np.max(f)) for f in solves) == pytest.approx(10e3)


def test_passive_supports_keep_their_zero_limits():
    solve, linearise, solves = _family(k0=1000.0, per_pa=0.5)
    lo, hi = np.array([2e3, 2e3, 0.0]), np.array([50e3, 50e3, 0.0])
    stiffened_hold(REQ, _op(lo.copy()), solve, linearise, lo, hi, np.array([True, True, False]))
    assert all(f[2] == 0.0 for f in solves)


def test_an_unattainable_floor_keeps_the_gentlest_hold_and_says_how_far_it_gets():
    solve, linearise, _ = _family(k0=1000.0, per_pa=0.1)  # at most 2000 N/m: 2.5 mm
    lo = np.full(2, 2e3)
    gentle = _op(lo.copy())
    st = stiffened_hold(REQ, gentle, solve, linearise, lo, np.full(2, 50e3), np.ones(2, bool))
    assert st.operating is gentle and not st.raised and not st.attainable
    assert st.firmest_translation_m == pytest.approx(5.0 / 2000.0)


def test_no_room_below_the_skin_limit_means_no_firmer_hold():
    solve, linearise, solves = _family(k0=1000.0, per_pa=0.1)  # 3070 N/m at 20.7 kPa: 1.6 mm
    lo = np.full(2, 20.7e3)  # a 3 psi floor above the 10 kPa skin limit
    st = stiffened_hold(REQ, _op(lo.copy()), solve, linearise, lo, np.full(2, 100e3),
                        np.ones(2, bool))  # fmt: skip
    assert not st.attainable and math.isinf(st.firmest_translation_m) and solves == []


def test_an_infeasible_hold_has_no_stiffness():
    assert hold_displacements(REQ, _op(np.ones(2), feasible=False), None) == (math.inf, math.inf)


# --- the real headrest layout, checked by a second method -------------------------------------


@pytest.fixture(scope="module")
def headrest():
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism
    from iabcli.workflow import analyze_layout

    mech = build_mechanism(load_layout(MECHANISMS / "headrest-8iab.yaml"))
    return mech, analyze_layout(MECHANISMS / "headrest-8iab.yaml").grasp


def test_headrest_hold_is_raised_until_the_stiffness_floor_holds(headrest):
    mech, grasp = headrest
    st = grasp.stiffened
    assert st is not None and st.operating is grasp.operating
    assert st.linear is grasp.linear  # the search's linear model is the analysis's, not rebuilt
    req = grasp.requirements
    # the gentlest hold (bladders near their 1 psi floor) lets 5 N move the head > 1 mm
    assert st.gentlest_translation_m > req.max_translation_m
    assert st.raised and st.attainable
    act = mech.actuated_mask
    op = grasp.operating
    assert np.all(op.pressures_pa[act] >= st.floor_pa[act] * (1 - 1e-6))
    assert np.max(op.skin_pressure_pa) <= req.skin_pressure_max_pa * (1 + 1e-9)
    rows = {r.requirement.split(":")[0]: r for r in grasp.verdict.rows}
    assert rows["holding stiffness"].passed
    assert "IAB floor raised to" in rows["holding stiffness"].limited_by


def test_headrest_stiffness_agrees_with_the_nonlinear_tangent_stiffness(headrest):
    """Second method: the head stiffness by central differences of the nonlinear contact model at
    the stiffened hold (which also has the preloads' geometric terms) gives the same worst
    displacement within 10 %, so the floor is met on the model the simulator uses."""
    from iabcli.grasp.operating import nonlinear_statics

    mech, grasp = headrest
    op, lin = grasp.operating, grasp.linear
    statics = nonlinear_statics(
        mech.points_m, mech.frames, mech.standoff_m, mech.actuators, mech.contact_model,
        op.contact_forces, lin.stiffness_diag, mech.head_mass_kg, mech.head_com_m, mech.axes,
    )  # fmt: skip
    k = statics.tangent_stiffness(np.zeros(6), op.pressures_pa)
    k = 0.5 * (k + k.T)
    req = grasp.requirements
    t_nl, r_nl = worst_displacement(
        np.linalg.inv(k), req.disturbance_force_n, req.disturbance_moment_nm
    )
    assert t_nl == pytest.approx(grasp.stiffened.translation_m, rel=0.1)
    assert r_nl == pytest.approx(grasp.stiffened.rotation_rad, rel=0.1)


def test_mid_range_hold_is_not_searched():
    from test_grasp_fixtures import paper_like

    from iabcli.grasp.analysis import analyze_contacts

    pts, fr, s, acts = paper_like()
    req = replace(DEFAULT_REQUIREMENTS, objective=HoldObjective.MID_RANGE)
    g = analyze_contacts(pts, fr, s, "soft-finger", 0.5, None, acts, 20e3, 100e3, 5.0,
                         requirements=req, verify=False)  # fmt: skip
    assert g.stiffened is None


def test_the_stiffened_hold_is_still_gentler_than_the_mid_range_hold(headrest):
    from iabcli.grasp.operating import operating_point

    mech, grasp = headrest
    act = mech.actuated_mask
    mid = operating_point(
        mech.points_m, mech.frames, mech.standoff_m, mech.contact_model, mech.friction,
        mech.torsional_friction_m, mech.actuators, np.where(act, mech.p_min_pa, 0.0),
        np.where(act, mech.p_max_pa, 0.0), mech.head_mass_kg, mech.head_com_m,
        objective=HoldObjective.MID_RANGE,
        skin_area_m2=np.where(act, np.nan, mech.support_area_m2),
    )  # fmt: skip
    assert mid.feasible
    op = grasp.operating
    assert np.max(op.skin_pressure_pa) <= np.max(mid.skin_pressure_pa)
    assert op.squeeze_n <= mid.squeeze_n
