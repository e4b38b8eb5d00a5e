"""Size synthesis: membrane-similarity actuator scaling, seeded reproducible optimisation."""

from __future__ import annotations

import numpy as np
from test_synthesis_problem import ellipsoid_problem, head24_sites

from iabcli.grasp.actuators import AnalyticDomeActuator
from iabcli.synthesis import ScaledActuator, scaled_actuator, size_synthesis
from iabcli.synthesis.size_synthesis import _Design, _SizeObjective

SIX = [
    "occiput-low-L",
    "occiput-low-R",
    "forehead-L",
    "forehead-R",
    "temple-high-L",
    "temple-high-R",
]


def test_scaled_actuator_identity_and_derivatives():
    base = AnalyticDomeActuator()
    same = scaled_actuator(base, 0.0275, 0.0025, 0.0275, 0.0025)
    p, s = np.linspace(20e3, 100e3, 7), np.full(7, 0.012)
    for meth in (
        "normal_force_n",
        "force_gain_n_per_pa",
        "normal_stiffness_n_per_m",
        "contact_radius_m",
    ):
        np.testing.assert_allclose(getattr(same, meth)(p, s), getattr(base, meth)(p, s), rtol=1e-12)
    big = scaled_actuator(base, 0.0275, 0.0025, 0.033, 0.0021)
    assert isinstance(big, ScaledActuator)
    # the chain-rule factors: gain = dF/dP, stiffness = -dF/ds
    hp, hs = 1.0, 1e-7
    dfdp = (big.normal_force_n(p + hp, s) - big.normal_force_n(p - hp, s)) / (2 * hp)
    dfds = (big.normal_force_n(p, s + hs) - big.normal_force_n(p, s - hs)) / (2 * hs)
    np.testing.assert_allclose(big.force_gain_n_per_pa(p, s), dfdp, rtol=1e-5)
    np.testing.assert_allclose(big.normal_stiffness_n_per_m(p, s), -dfds, rtol=1e-5)
    # similarity: same p a/H and s/a give force in proportion to H a
    ra, rh = 0.033 / 0.0275, 0.0021 / 0.0025
    np.testing.assert_allclose(
        big.normal_force_n(p * rh / ra, s * ra), ra * rh * base.normal_force_n(p, s), rtol=1e-12
    )
    # rescaling a scaled model starts again from the base
    again = scaled_actuator(big, 0.033, 0.0021, 0.03, 0.0025)
    assert again.base is base and again.base_radius_m == 0.0275


def test_size_synthesis_is_reproducible_feasible_and_no_worse():
    ids = head24_sites()[0]
    prob = ellipsoid_problem([ids.index(x) for x in SIX], standoff_range_m=(0.008, 0.014))
    # a short budget (123 evaluations per run) already improves the score by a quarter
    a = size_synthesis(prob, range(6), seed=7, starts=2, max_evaluations=60)
    b = size_synthesis(prob, range(6), seed=7, starts=2, max_evaluations=60)
    np.testing.assert_array_equal(a.radius_m, b.radius_m)
    np.testing.assert_array_equal(a.thickness_m, b.thickness_m)
    np.testing.assert_array_equal(a.standoff_m, b.standoff_m)
    assert a.score_after > a.score_before  # the optimiser moved (and never makes it worse)
    lo, hi = prob.radius_range_m
    assert np.all((a.radius_m >= lo - 1e-12) & (a.radius_m <= hi + 1e-12))
    lo, hi = prob.thickness_range_m
    assert np.all((a.thickness_m >= lo - 1e-12) & (a.thickness_m <= hi + 1e-12))
    assert np.all((a.standoff_m >= 0.008 - 1e-12) & (a.standoff_m <= 0.014 + 1e-12))
    # the chosen sizes meet every requirement when evaluated afresh
    m = prob.sites
    ok, score, metrics = _SizeObjective(prob, range(6)).evaluate(
        _Design(a.radius_m, a.thickness_m, a.standoff_m, None, m.p_min_pa, m.p_max_pa)
    )
    assert ok and np.isclose(score, a.score_after)
    assert "hold_pressures_kpa" in metrics


class _DomeTable(AnalyticDomeActuator):
    """The analytic dome with the table interface the ring interpolation needs."""

    p_min_pa = 100.0
    p_max_pa = 400e3

    def apex_height_m(self, pressure_pa):
        p = np.asarray(pressure_pa, float)
        return self.max_height_m * (1.0 - np.exp(-p / self.height_pressure_pa))


def _family_problem(**ranges):
    from iabcli.synthesis import RingFamily

    # softer rings: a taller dome (as the membrane tables show)
    fam = RingFamily(
        (1.0e6, 2.0e6), (_DomeTable(max_height_m=0.034), _DomeTable(max_height_m=0.03)),
        0.0275, 0.0025,
    )  # fmt: skip
    ids = head24_sites()[0]
    sel = [ids.index(x) for x in SIX]
    base = ellipsoid_problem(sel)
    return ellipsoid_problem(
        sel, ring_family=fam, site_ring_c4_pa=np.full(len(sel), 1.0e6),
        actuators=[fam.tables[0]] * len(sel), **ranges,
    ), base  # fmt: skip


def test_ring_stiffness_and_pressure_floor_are_chosen_within_their_ranges():
    prob, _ = _family_problem(ring_c4_range_pa=(1.0e6, 2.0e6), pressure_min_range_pa=(2e3, 20e3))
    a = size_synthesis(prob, range(6), seed=3, starts=2, max_evaluations=80)
    b = size_synthesis(prob, range(6), seed=3, starts=2, max_evaluations=80)
    np.testing.assert_array_equal(a.ring_c4_pa, b.ring_c4_pa)
    assert a.p_min_pa == b.p_min_pa and a.p_max_pa is None
    assert np.all(a.ring_c4_pa == a.ring_c4_pa[0])  # one fabric for the layout
    assert 1.0e6 <= a.ring_c4_pa[0] <= 2.0e6 and 2e3 <= a.p_min_pa <= 20e3
    assert a.score_after >= a.score_before
    # evaluated afresh (interpolated tables, the chosen floor) the design meets the requirements
    ok, score, _ = _SizeObjective(prob, range(6)).evaluate(
        _Design(a.radius_m, a.thickness_m, a.standoff_m, a.ring_c4_pa, a.p_min_pa, 103421.0)
    )
    assert ok and np.isclose(score, a.score_after)


def test_sized_mechanism_carries_the_chosen_floor_and_interpolated_tables():
    from iabcli.synthesis.clinical import sized_mechanism
    from iabcli.synthesis.ring_stiffness import RingInterpolatedActuator

    prob, _ = _family_problem(ring_c4_range_pa=(1.0e6, 2.0e6), pressure_min_range_pa=(2e3, 20e3))
    sized = size_synthesis(prob, range(6), seed=1, starts=1, max_evaluations=30)
    sized = type(sized)(**{**sized.__dict__, "ring_c4_pa": np.full(6, 1.5e6), "p_min_pa": 5e3})
    mech = sized_mechanism(prob, sized)
    assert mech.p_min_pa == 5e3 and mech.p_max_pa == prob.sites.p_max_pa
    assert all(isinstance(a.base, RingInterpolatedActuator) for a in mech.actuators)
    assert len({id(a.base) for a in mech.actuators}) == 1  # one interpolated table, shared


def test_sizing_the_ring_or_pressure_needs_a_family():
    import pytest

    with pytest.raises(ValueError, match="needs ring_family"):
        ellipsoid_problem(pressure_min_range_pa=(2e3, 20e3))
    with pytest.raises(ValueError, match="0 < min <= max"):
        _family_problem(ring_c4_range_pa=(2.0e6, 1.0e6))


def test_grouped_evaluation_equals_the_per_iab_calls():
    from iabcli.grasp.actuators import normal_forces_n
    from iabcli.synthesis.batched import METHODS, evaluate_grouped

    base, other = AnalyticDomeActuator(), AnalyticDomeActuator(max_height_m=0.028)
    acts = [
        scaled_actuator(base, 0.0275, 0.0025, 0.03, 0.0022),
        other,
        scaled_actuator(base, 0.0275, 0.0025, 0.025, 0.0029),
        other,
    ]
    p, s = np.array([30e3, 50e3, 70e3, 90e3]), np.array([0.011, 0.012, 0.010, 0.013])
    for meth in METHODS:
        want = [getattr(a, meth)(p[i], s[i]) for i, a in enumerate(acts)]
        np.testing.assert_allclose(evaluate_grouped(acts, meth, p, s), want, rtol=1e-14)
    np.testing.assert_array_equal(
        evaluate_grouped(acts, "normal_force_n", p, s), normal_forces_n(acts, p, s)
    )


def test_a_point_the_optimiser_asks_for_again_is_answered_from_its_first_evaluation():
    ids = head24_sites()[0]
    prob = ellipsoid_problem([ids.index(x) for x in SIX], standoff_range_m=(0.008, 0.014))
    obj = _SizeObjective(prob, range(6))
    fresh = _SizeObjective(prob, range(6))
    x = obj.x_of(obj.nominal())
    y = np.clip(x + 0.1, 0.0, 1.0)
    calls = []
    original = obj.evaluate
    obj.evaluate = lambda d, full=True: calls.append(1) or original(d, full)  # type: ignore
    values = [obj(x), obj(y), obj(x.copy()), obj(y)]
    assert len(calls) == 2  # one evaluation per distinct point
    assert obj.evaluations == 4  # every request counts, as the optimiser made it
    assert values == [fresh(x), fresh(y), fresh(x), fresh(y)]  # the values of fresh evaluations
