"""Trajectory CSVs: bundled ones load in SI; malformed ones get one exact line and exit 2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import MECHANISMS
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.layout.trajectory import load_trajectory, write_trajectory

runner = CliRunner()
GOOD = "t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n0.5,1,0,0,0,0,0\n1.0,2,0,0,0,1,0\n"


def test_round_trip_si(tmp_path):
    t = np.linspace(0, 1, 11)
    pose = np.column_stack([t * 1e-3, -t * 2e-3, t * 0, t * 0.01, t * 0, -t * 0.02])
    path = write_trajectory(tmp_path / "t.csv", t, pose, "comment")
    traj = load_trajectory(path)
    np.testing.assert_allclose(traj.t_s, t, atol=1e-9)
    # 1e-6 mm and 1e-6 deg (1.7e-8 rad) are the written resolutions
    np.testing.assert_allclose(traj.pose[:, :3], pose[:, :3], atol=1e-9)
    np.testing.assert_allclose(traj.pose[:, 3:], pose[:, 3:], atol=2e-8)


def test_other_units_and_column_order(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(
        "rz_rad,t_ms,x_m,y_cm,z_mm,rx_deg,ry_deg\n0.01,0,0.001,0.1,1,90,0\n0.02,500,0,0,0,0,0\n"
    )
    traj = load_trajectory(path)
    np.testing.assert_allclose(traj.t_s, [0.0, 0.5])
    np.testing.assert_allclose(traj.pose[0], [0.001, 0.001, 0.001, math.pi / 2, 0, 0.01])


@pytest.mark.parametrize("name", ["step", "drift-breathing", "multi-axis"])
def test_bundled_trajectories(name):
    traj = load_trajectory(MECHANISMS / "trajectories" / f"{name}.csv")
    assert np.all(np.diff(traj.t_s) > 0)
    assert np.abs(traj.pose[:, :3]).max() <= 0.005
    result = runner.invoke(app, ["check", str(MECHANISMS / "trajectories" / f"{name}.csv")])
    assert result.exit_code == 0, result.output


BAD = [
    (
        "backwards",
        GOOD.replace("1.0,2", "0.4,2"),
        4,
        "t_s",
        "time not increasing (got 0.4 after 0.5)",
    ),
    ("nan", GOOD.replace("0.5,1", "0.5,nan"), 3, "x_mm", "not finite (got 'nan')"),
    ("text", GOOD.replace("0.5,1", "0.5,one"), 3, "x_mm", "not a number (got 'one')"),
    (
        "missing-col",
        GOOD.replace(",rz_deg", "").replace(",0\n", "\n"),
        1,
        "header",
        "missing column(s) rz (expected t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg)",
    ),
    (
        "bad-unit",
        GOOD.replace("x_mm", "x_in"),
        1,
        "x_in",
        "unknown unit 'in' for x (expected one of: m, cm, mm)",
    ),
    (
        "unknown-col",
        GOOD.replace("rz_deg", "w_deg"),
        1,
        "w_deg",
        "unknown column 'w_deg' (expected t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg, with units s|ms, m|cm|mm, rad|deg)",
    ),
    ("short-row", GOOD.replace("0.5,1,0,0,0,0,0", "0.5,1,0"), 3, "row", "expected 7 values, got 3"),
    (
        "empty",
        "",
        1,
        None,
        "empty file (expected a header t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg)",
    ),
]


@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_trajectories(tmp_path, case):
    _, text, line, key, message = case
    path = tmp_path / "t.csv"
    path.write_text(text)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 2
    where = f"{path}:{line}: " + (f"{key}: " if key else "")
    assert result.stderr == where + message + "\n"
