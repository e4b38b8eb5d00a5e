"""Every bundled command that writes, pointed at a folder that holds a user's file, leaves that
file (and the folder) untouched: a refusal with one line and exit 2, or, with ``--force`` for a
report, the report's files added beside it.
"""

from __future__ import annotations

import json
import os

import pytest
from conftest import MECHANISMS, REPO
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.layout.loader import file_sha256

runner = CliRunner()
LAYOUT = MECHANISMS / "paper-8iab.yaml"
CANDIDATES = MECHANISMS / "candidates" / "head-24.yaml"
BENCH = MECHANISMS / "bench" / "dome-275-bench.csv"
TENSILE = REPO / "tests" / "data" / "materials" / "ecoflex-00-30-tensile.csv"
IDS = ["neck-L", "neck-R", "occiput-L", "occiput-R", "forehead-L", "forehead-R", "chin-L", "chin-R"]


def _user_folder(tmp_path):
    d = tmp_path / "mydocs"
    d.mkdir()
    (d / "thesis.txt").write_text("my thesis")
    return d


def _snapshot(d):
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in d.iterdir()}


@pytest.fixture
def small_inputs(tmp_path):
    traj = tmp_path / "traj.csv"
    traj.write_text("t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n")
    sched = tmp_path / "sched.csv"
    row = ",".join(["30"] * 8)
    sched.write_text(
        f"# layout: paper-8iab sha256:{file_sha256(LAYOUT)}\nt_s,{','.join(IDS)}\n"
        f"0,{row}\n0.02,{row}\n0.04,{row}\n"
    )
    return traj, sched


def _commands(d, traj, sched, tmp_path):
    """(name, argv) of every command that writes, with its output at the user's folder."""
    return [
        ("manipulability report", ["manipulability", "report", str(LAYOUT), "-o", str(d)]),
        ("synth", ["synth", str(CANDIDATES), "-o", str(d)]),
        ("schedule -o", ["schedule", str(LAYOUT), str(traj), "-o", str(d)]),
        (
            "schedule --plot",
            ["schedule", str(LAYOUT), str(traj), "-o", str(tmp_path / "s.csv"), "--plot", str(d)],
        ),
        ("simulate --plot", ["simulate", str(LAYOUT), str(sched), "--plot", str(d)]),
        ("calibrate bench -o", ["calibrate", str(BENCH), "--type", "t", "-o", str(d)]),
        ("calibrate bench --plot", ["calibrate", str(BENCH), "--type", "t", "--plot", str(d)]),
        ("calibrate tensile -o", ["calibrate", "--tensile", str(TENSILE), "-o", str(d)]),
        (
            "inflate --plot",
            [
                "inflate",
                "membrane",
                "--radius",
                "2.75 cm",
                "--thickness",
                "2.5 mm",
                "--material",
                "dragon-skin-10",
                "--pressure",
                "5 psi",
                "--plot",
                str(d),
            ],
        ),
        (
            "run-schedule --log",
            ["run-schedule", str(sched), "--layout", str(LAYOUT), "--log", str(d)],
        ),
    ]


NAMES = [n for n, _ in _commands(*([REPO] * 4))]


@pytest.mark.parametrize("name", NAMES)
def test_user_folder_survives(tmp_path, small_inputs, name):
    d = _user_folder(tmp_path)
    before = _snapshot(d)
    argv = dict(_commands(d, *small_inputs, tmp_path))[name]
    res = runner.invoke(app, argv)
    assert res.exit_code == 2, (res.exit_code, res.output)
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    # the line names the folder, or the option that gave it
    assert str(d) in lines[0] or lines[0].startswith(("--output: ", "--plot: ")), lines[0]
    assert "Traceback" not in res.output
    assert _snapshot(d) == before
    assert sorted(os.listdir(tmp_path)) == sorted(["mydocs", "traj.csv", "sched.csv"]), (
        "no stray output"
    )


def test_report_with_force_adds_beside_the_users_file(tmp_path, monkeypatch):
    # where the report goes, not what it says (its content: tests/test_cli_analyze.py): the
    # command's own path from its options to the writer is real, the hold trade-off and the
    # figures (3 s of CPU) are left out of the report it writes
    import iabcli.analysis
    import iabcli.report.manipulability_report as manipulability_report
    from iabcli.report.writer import Report, Section

    def small_report(result, record, head, metrics_json, curve):
        return Report(result.mechanism.name, "s", (Section("h", paragraphs=("p",)),), metrics_json)

    monkeypatch.setattr(iabcli.analysis, "hold_tradeoff", lambda mechanism: None)
    monkeypatch.setattr(manipulability_report, "build_report", small_report)
    d = _user_folder(tmp_path)
    res = runner.invoke(app, ["manipulability", "report", str(LAYOUT), "-o", str(d), "--force"])
    assert res.exit_code == 0, res.output
    assert (d / "thesis.txt").read_text() == "my thesis"
    assert (d / "index.html").is_file() and (d / ".iab-report").is_file()
    assert json.loads((d / "metrics.json").read_text())["layout"] == "paper-8iab"  # analysed
    # (rewriting a marked folder keeps the user's file too: tests/test_outputs_report_dir.py)


def test_report_over_a_file_is_refused(tmp_path):
    f = tmp_path / "afile"
    f.write_text("keep me")
    res = runner.invoke(app, ["manipulability", "report", str(LAYOUT), "-o", str(f), "--force"])
    assert res.exit_code == 2
    assert res.stderr == (
        f"{f}: is a file, not a folder (expected a report folder to create; choose another path)\n"
    )
    assert f.read_text() == "keep me"
    assert sorted(os.listdir(tmp_path)) == ["afile"]


def _inputs_on_outputs(tmp_path, traj, sched):
    """(argv, the input file the output names) of commands whose output is one of their inputs
    or another of their outputs."""
    bench = tmp_path / "bench.csv"
    bench.write_bytes(BENCH.read_bytes())
    layout = tmp_path / "layout.yaml"
    layout.write_bytes(LAYOUT.read_bytes())
    plot = tmp_path / "s.csv"
    return [
        (["schedule", str(layout), str(traj), "-o", str(traj)], traj),
        (["schedule", str(layout), str(traj), "-o", str(layout)], layout),
        (["schedule", str(layout), str(traj), "-o", str(plot), "--plot", str(plot)], plot),
        (["simulate", str(layout), str(sched), "--plot", str(sched)], sched),
        (["calibrate", str(bench), "--type", "t", "-o", str(bench)], bench),
        (["calibrate", str(bench), "--type", "t", "--plot", str(bench)], bench),
    ]


@pytest.mark.parametrize("case", range(6))
def test_an_output_never_replaces_an_input(tmp_path, small_inputs, case):
    traj, sched = small_inputs
    argv, victim = _inputs_on_outputs(tmp_path, traj, sched)[case]
    if not victim.exists():
        victim.write_text("an earlier output the user keeps")
    before = victim.read_bytes()
    res = runner.invoke(app, argv)
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(f"{victim}: --"), res.stderr
    assert "is also" in res.stderr and len(res.stderr.splitlines()) == 1
    assert victim.read_bytes() == before


def test_an_output_through_a_symlink_keeps_the_link(tmp_path, small_inputs):
    """A symbolic link named as the output is written through (the file it points to is the
    output, replaced atomically as any output file); the user's link stays."""
    traj, _ = small_inputs
    target = tmp_path / "old-schedule.csv"
    target.write_text("old")
    link = tmp_path / "latest.csv"
    link.symlink_to(target)
    res = runner.invoke(app, ["schedule", str(LAYOUT), str(traj), "-o", str(link)])
    assert res.exit_code == 0, res.output
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text().startswith("# layout: paper-8iab sha256:")
