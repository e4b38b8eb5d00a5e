"""Ranking synthesised designs by the clinical requirements."""

from __future__ import annotations

import numpy as np
import pytest

from iabcli.grasp.requirements import ClinicalRequirements, Verdict, VerdictRow
from iabcli.synthesis.clinical import (
    ClinicalEntry,
    ClinicalRanking,
    _relaxations,
    bound_notes,
)


def _verdict(skin_kpa, box, squeeze=2.0):
    return Verdict(
        (
            VerdictRow("sustained skin pressure", skin_kpa, 10.0, "kPa", True, skin_kpa <= 10, "a"),
            VerdictRow("squeeze Σ F_n / weight", squeeze, 3.0, "×", True, squeeze <= 3, "b"),
            VerdictRow("correction box fraction reached", box, 1.0, "of the box", False, box >= 1,
                       "friction cones"),
        )
    )  # fmt: skip


def _entry(label, skin, box, sigma=0.01):
    return ClinicalEntry(label, (0, 1), _verdict(skin, box), sigma, box, skin, 2.0)


def test_passing_designs_rank_first_then_more_passes_then_margins_then_sigma():
    passing = _entry("pass", 8.0, 1.2, sigma=0.001)
    two = _entry("two", 12.0, 1.5, sigma=0.5)
    one_close = _entry("one-close", 11.0, 0.9)
    one_far = _entry("one-far", 30.0, 0.2)
    ranked = sorted([one_far, two, passing, one_close], key=lambda e: e.key(), reverse=True)
    assert [e.label for e in ranked] == ["pass", "two", "one-close", "one-far"]


def test_meets_the_requirements_only_when_the_best_passes_all():
    ok = ClinicalRanking((_entry("rank 1", 8.0, 1.2),), (), ())
    assert ok.statement() == "rank 1 meets the requirements"
    bad = ClinicalRanking((_entry("rank 1", 12.0, 1.2),), ("a skin-pressure limit of 12 kPa",), ())
    text = bad.statement()
    assert text.startswith("no design meets the requirements; best (rank 1): does NOT meet")
    assert text.endswith("nearest relaxations: a skin-pressure limit of 12 kPa")
    rec = bad.as_record(["a", "b"])
    assert rec["meets_requirements"] is False and rec["designs"][0]["sites"] == ["a", "b"]


def test_relaxations_name_the_value_that_would_pass():
    e = _entry("x", 22.0, 0.5)
    req = ClinicalRequirements()
    out = _relaxations(e, req, 20.7e3)
    assert out[0].startswith("a skin-pressure limit of 22 kPa (asked 10)")
    assert "floor (20.7 kPa) must stay below the limit" in out[0]
    assert out[1].startswith("a correction box 0.5 × the asked one (±1.5 mm / ±1 deg")
    none = _relaxations(_entry("y", 5.0, 0.0), req, 5e3)
    assert none[0].startswith("no correction is reachable from this hold (friction cones)")
    # a floor below the limit: the hold itself needs the pressure, and the floor is not blamed
    low = _relaxations(e, req, 1.0e3)
    assert low[0].startswith(
        "a skin-pressure limit of 22 kPa (asked 10); the floor (1 kPa) is below the limit, so "
        "the hold itself needs the pressure ("
    )
    assert low[0].endswith("more or larger IABs under the head, or a support carrying its weight")


def test_sizes_on_their_bounds_are_named():
    from types import SimpleNamespace

    problem = SimpleNamespace(
        radius_range_m=(0.0225, 0.035),
        thickness_range_m=(0.002, 0.003),
        standoff_range_m=None,
        ring_c4_range_pa=None,
        pressure_min_range_pa=None,
        pressure_max_range_pa=None,
    )
    sized = SimpleNamespace(
        radius_m=np.array([0.035, 0.0349, 0.03]),
        thickness_m=np.array([0.0025, 0.002, 0.0025]),
        standoff_m=np.array([0.01, 0.01, 0.01]),
        ring_c4_pa=None,
        p_min_pa=None,
        p_max_pa=None,
    )
    notes = bound_notes(problem, [sized])
    assert notes == [
        "rank 1 sized: 2 of 3 radii on the upper bound 35 mm",
        "rank 1 sized: 1 of 3 thicknesses on the lower bound 2 mm",
    ]
    assert pytest.approx(0.0349) == sized.radius_m[1]


def test_ring_stiffness_and_pressure_range_on_their_bounds_are_named():
    from types import SimpleNamespace

    problem = SimpleNamespace(
        radius_range_m=(0.0225, 0.035),
        thickness_range_m=(0.002, 0.003),
        standoff_range_m=None,
        ring_c4_range_pa=(0.7e6, 2.0e6),
        pressure_min_range_pa=(1000.0, 20684.0),
        pressure_max_range_pa=(60e3, 103.4e3),
    )

    def sized(c4, p_lo, p_hi):
        return SimpleNamespace(
            radius_m=np.array([0.03]),
            thickness_m=np.array([0.0025]),
            standoff_m=np.array([0.01]),
            ring_c4_pa=np.array([c4]),
            p_min_pa=p_lo,
            p_max_pa=p_hi,
        )

    # 1 % of the range (of log C4 for the ring stiffness) counts as on the bound
    notes = bound_notes(problem, [sized(1.99e6, 1100.0, 80e3), sized(1.2e6, 5e3, 103.4e3)])
    assert notes == [
        "rank 1 sized: ring stiffness C4 on the upper bound 2 MPa",
        "rank 1 sized: pressure floor on the lower bound 1 kPa",
        "rank 2 sized: pressure ceiling on the upper bound 103 kPa",
    ]
    assert bound_notes(problem, [sized(1.2e6, 5e3, 80e3)]) == []
