"""The layout analysis entry points of iabcli.analysis: the gentleness–authority trade-off."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path

import numpy as np
import pytest

from iabcli.analysis import hold_tradeoff
from iabcli.grasp.operating import HoldObjective, operating_point
from iabcli.layout import load_layout
from iabcli.layout.model import build_mechanism

MECHANISMS = Path(__file__).resolve().parents[1] / "mechanisms"


@pytest.fixture(scope="module")
def headrest():
    return build_mechanism(load_layout(MECHANISMS / "headrest-8iab.yaml"))


def _gentlest(mech, floor_pa):
    act = mech.actuated_mask
    return operating_point(
        mech.points_m, mech.frames, mech.standoff_m, mech.contact_model, mech.friction,
        mech.torsional_friction_m, mech.actuators, np.where(act, floor_pa, 0.0),
        np.where(act, mech.p_max_pa, 0.0), mech.head_mass_kg, mech.head_com_m,
        objective=HoldObjective.PEAK_SKIN_PRESSURE,
        skin_area_m2=np.where(act, np.nan, mech.support_area_m2),
    )  # fmt: skip


def test_each_tradeoff_hold_is_the_gentlest_hold_at_its_raised_floor(headrest):
    """Second computation: the operating point solved directly at each raised floor gives the
    curve's skin pressure and squeeze; the holding-stiffness search does not move the curve
    (the gentlest headrest hold would otherwise be raised to meet it)."""
    mech = headrest
    curve = hold_tradeoff(mech, levels=3)
    assert [t.floor_fraction for t in curve] == [0.0, 0.5, 1.0]
    weight = mech.head_mass_kg * 9.80665
    for t in curve:
        floor = mech.p_min_pa + t.floor_fraction * 0.5 * (mech.p_max_pa - mech.p_min_pa)
        op = _gentlest(mech, floor)
        assert op.feasible
        assert t.peak_skin_kpa == pytest.approx(np.max(op.skin_pressure_pa) / 1e3, rel=1e-3)
        assert t.squeeze == pytest.approx(op.squeeze_n / weight, rel=1e-3)
    squeeze = [t.squeeze for t in curve]
    assert squeeze == sorted(squeeze)  # a higher floor never squeezes less
