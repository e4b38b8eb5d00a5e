"""``iab schedule`` keeps every contact's skin pressure within the layout's requirements limit.

The bundled paper-8iab layout (real loader, real membrane actuators) with a ``requirements:`` block
whose ``skin_pressure_max`` lies above every operating pressure of the hold the schedule starts
from (58–64 kPa, the mid-range hold), so the limit is the cap of every IAB. A 1 mm anterior
correction needs up to about 76 kPa: with a 66 kPa limit it is reported unreachable because of the
skin-pressure limit, with 90 kPa it is reached. The limit is checked independently on the written
CSV (parsed with the standard library: an IAB's skin pressure is its gauge pressure).
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.layout.trajectory import write_trajectory

runner = CliRunner()


def _layout(tmp_path, mechanisms, limit_kpa: float):
    text = (mechanisms / "paper-8iab.yaml").read_text()
    block = f"requirements:\n  skin_pressure_max: {limit_kpa:g} kPa\n"
    path = tmp_path / f"paper-skin-{limit_kpa:g}.yaml"
    path.write_text(text.replace("correction_box:\n", block + "correction_box:\n", 1))
    return path


@pytest.fixture
def trajectory(tmp_path):
    path = tmp_path / "anterior.csv"
    t = np.array([0.0, 0.2, 1.2, 2.0])
    pose = np.zeros((4, 6))
    pose[2:, 2] = 1e-3  # 1 mm anterior, ramped over 1 s and held
    write_trajectory(path, t, pose)
    return path


def _schedule(tmp_path, layout, trajectory):
    out = tmp_path / f"{layout.stem}.csv"
    res = runner.invoke(app, ["schedule", str(layout), str(trajectory), "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    with out.open() as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    assert rows[0][0] == "t_s" and len(rows[0]) == 9
    kpa = np.array([[float(v) for v in r[1:]] for r in rows[1:]])
    return json.loads(res.output), kpa


def test_a_correction_that_needs_more_than_the_skin_limit_is_reported_with_that_reason(
    tmp_path, mechanisms, trajectory
):
    rec, kpa = _schedule(tmp_path, _layout(tmp_path, mechanisms, 66.0), trajectory)
    hold_kpa = np.array(list(rec["operating_pressures_kpa"].values()))
    assert hold_kpa.max() < 66.0  # the limit caps every IAB, not its hold
    assert kpa.max() <= 66.0 + 1e-6  # every scheduled pressure (the CSV's, in kPa)
    assert np.isclose(kpa.max(), 66.0, atol=0.01)  # and the limit binds
    assert not rec["reachable"]
    assert rec["unreachable"] and all(
        s["limited_by"] == ["skin-pressure limit"] for s in rec["unreachable"]
    )
    assert rec["skin_pressure"]["limit_kpa"] == 66.0
    assert rec["skin_pressure"]["max_kpa"] <= 66.0 + 1e-6 and rec["skin_pressure"]["within_limit"]


def test_schedule_text_reports_the_skin_pressure_against_the_limit(
    tmp_path, mechanisms, trajectory
):
    layout = _layout(tmp_path, mechanisms, 66.0)
    out = tmp_path / "text.csv"
    res = runner.invoke(app, ["schedule", str(layout), str(trajectory), "-o", str(out)])
    assert res.exit_code == 0, res.output
    rec, _ = _schedule(tmp_path, layout, trajectory)
    line = f"  skin pressure: max {rec['skin_pressure']['max_kpa']:.1f} kPa (limit 66.0 kPa)"
    assert line in res.output.splitlines()


def test_with_the_limit_raised_the_same_correction_is_reached(tmp_path, mechanisms, trajectory):
    rec, kpa = _schedule(tmp_path, _layout(tmp_path, mechanisms, 90.0), trajectory)
    assert rec["reachable"], rec["unreachable"]
    assert 66.0 < kpa.max() <= 90.0  # it needs more than the lower limit allowed
    assert rec["skin_pressure"]["limit_kpa"] == 90.0
    # the model's pressures lag the commands (the valve's first-order lag), never exceed them
    assert 66.0 < rec["skin_pressure"]["max_kpa"] <= kpa.max() + 1e-6


def test_without_a_block_the_limit_is_the_bundled_default(tmp_path, mechanisms, trajectory):
    """The hold presses 58–64 kPa, above the default 10 kPa: no IAB may press harder than at the
    hold (the schedule never drops a pressure below its floor to meet the limit)."""
    rec, kpa = _schedule(tmp_path, mechanisms / "paper-8iab.yaml", trajectory)
    hold_kpa = np.array(list(rec["operating_pressures_kpa"].values()))
    assert rec["skin_pressure"]["limit_kpa"] == 10.0 and not rec["skin_pressure"]["within_limit"]
    assert np.all(kpa <= hold_kpa[None, :] + 1e-3)
    assert not rec["reachable"]
    assert any("skin-pressure limit" in s["limited_by"] for s in rec["unreachable"])


def test_simulate_reports_against_the_layouts_limit(tmp_path, mechanisms, trajectory):
    """``iab simulate`` (open loop, text and JSON) compares with the layout's limit, not a
    constant of its own; its closed-loop controller keeps every command within it."""
    from iabcli.control.closed_loop import TrackerModel
    from iabcli.control.runs import ClosedLoopSettings, SimulationMode, simulate_run
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism

    layout = _layout(tmp_path, mechanisms, 66.0)
    _schedule(tmp_path, layout, trajectory)
    sched = tmp_path / f"{layout.stem}.csv"
    res = runner.invoke(app, ["simulate", str(layout), str(sched), "--json"])
    assert res.exit_code == 0, res.output
    sk = json.loads(res.output)["skin_pressure"]
    assert sk["limit_kpa"] == 66.0 and np.isclose(sk["max_kpa"], 66.0, atol=1.0)
    text = runner.invoke(app, ["simulate", str(layout), str(sched)]).output
    assert f"skin pressure: max {sk['max_kpa']:.1f} kPa (limit 66.0 kPa)" in text
    mech = build_mechanism(load_layout(layout))
    settings = ClosedLoopSettings(tracker=TrackerModel(rate_hz=30.0, latency_s=0.05))
    t = np.array([0.0, 0.2, 1.2])
    pose = np.zeros((3, 6))
    pose[2, 2] = 1e-3
    run = simulate_run(mech, SimulationMode.CLOSED_LOOP, target=(t, pose), settings=settings)
    assert run.simulation.commands_pa.max() <= 66e3 + 1e-3
    assert run.as_record()["skin_pressure"]["limit_kpa"] == 66.0
