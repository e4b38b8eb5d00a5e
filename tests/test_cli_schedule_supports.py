"""``iab schedule`` + ``iab simulate`` on the bundled layout with a passive headrest.

A support has no valve: the schedule file holds the IABs' columns only, and ``iab simulate``
reads it back (the support idle) and reports the support's skin pressure, F/A.
"""

from __future__ import annotations

import csv
import json

import numpy as np
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.layout.trajectory import write_trajectory

runner = CliRunner()


def test_a_headrest_layout_schedules_its_iabs_and_simulates_the_schedule(tmp_path, mechanisms):
    layout = mechanisms / "headrest-8iab.yaml"
    traj = tmp_path / "traj.csv"
    pose = np.zeros((3, 6))
    pose[2, 0] = 0.3e-3
    write_trajectory(traj, np.array([0.0, 0.3, 0.8]), pose)
    out = tmp_path / "schedule.csv"
    res = runner.invoke(app, ["schedule", str(layout), str(traj), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert " rows x 8 IABs at " in res.output.splitlines()[0]
    with out.open() as fh:
        header = next(r for r in csv.reader(fh) if r and not r[0].startswith("#"))
    assert header[0] == "t_s" and "headrest" not in header and len(header) == 9
    res = runner.invoke(app, ["simulate", str(layout), str(out), "--json"])
    assert res.exit_code == 0, res.output
    rec = json.loads(res.output)
    peak = rec["skin_pressure"]["peak_kpa"]
    # the headrest presses F/A: 45 N on 80 cm² at the hold is 5.6 kPa; the IABs their pressure
    assert 4.0 < peak["headrest"] < 8.0
    assert rec["skin_pressure"]["limit_kpa"] == 10.0  # the layout's requirements
