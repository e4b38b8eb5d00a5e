"""``iab check``: every file kind recognised and checked through the commands' loaders."""

from __future__ import annotations

import json

from conftest import MECHANISMS, REPO
from typer.testing import CliRunner

from iabcli.cli import app

runner = CliRunner()
LAYOUT = MECHANISMS / "paper-8iab.yaml"
BUNDLED = [
    (LAYOUT, "layout", "layout 'paper-8iab': 8 IABs on an ellipsoid head"),
    (MECHANISMS / "candidates" / "head-24.yaml", "candidates", "candidates 'head-24'"),
    (MECHANISMS / "trajectories" / "step.csv", "trajectory", "trajectory: 201 poses over 4 s"),
    (MECHANISMS / "schedules" / "paper-8iab-sway.csv", "schedule", "schedule for 'paper-8iab'"),
    (MECHANISMS / "bench" / "dome-275-bench.csv", "bench-csv", "bench CSV: 20 rows"),
    (
        REPO / "tests" / "data" / "materials" / "ecoflex-00-30-tensile.csv",
        "tensile-csv",
        "tensile curve: ",
    ),
]


def test_every_kind_recognised_and_checked():
    res = runner.invoke(app, ["check", "--json", *(str(p) for p, _, _ in BUNDLED)])
    assert res.exit_code == 0, res.output
    records = json.loads(res.stdout)
    assert [r["kind"] for r in records] == [k for _, k, _ in BUNDLED]
    for r, (_, _, summary) in zip(records, BUNDLED, strict=True):
        assert r["ok"] and r["summary"].startswith(summary), r


def test_schedule_checked_against_its_layout():
    sched = MECHANISMS / "schedules" / "paper-8iab-sway.csv"
    res = runner.invoke(app, ["check", "--layout", str(LAYOUT), str(sched)])
    assert res.exit_code == 0
    assert res.stdout.strip().endswith(f"checked against {LAYOUT})")
    other = MECHANISMS / "minimal-6iab.yaml"
    res = runner.invoke(app, ["check", "--layout", str(other), str(sched)])
    assert res.exit_code == 2
    assert res.stderr.startswith(f"{sched}:1: layout: schedule was made for layout 'paper-8iab'")


def test_bad_and_good_files_together(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        LAYOUT.read_text()
        .replace("mass: 5 kg", "mass: -1 kg")
        .replace("valve: 2\n", "valve: true\n")
    )
    res = runner.invoke(
        app, ["check", "--json", str(bad), str(MECHANISMS / "trajectories" / "step.csv")]
    )
    assert res.exit_code == 2
    lines = res.stderr.splitlines()
    assert len(lines) == 3 and lines[-1] == f"{bad}: 2 errors"
    records = json.loads(res.stdout)
    assert records[0]["ok"] is False and records[0]["errors"] == lines
    assert records[1]["ok"] is True


def test_unknown_csv_and_extension(tmp_path):
    csv = tmp_path / "x.csv"
    csv.write_text("a,b\n1,2\n")
    res = runner.invoke(app, ["check", str(csv)])
    assert res.exit_code == 2
    assert res.stderr.startswith(f"{csv}:1: cannot tell what kind of CSV this is")
    txt = tmp_path / "x.json"
    txt.write_text("{}")
    res = runner.invoke(app, ["check", str(txt)])
    assert res.exit_code == 2
    assert res.stderr.startswith(
        f"{txt}:1: cannot tell what kind of file this is (extension '.json'"
    )
