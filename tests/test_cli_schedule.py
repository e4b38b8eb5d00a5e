"""``iab schedule`` and ``iab simulate`` end to end on files in tmp_path (CliRunner).

The layout files are real (the bundled paper-8iab.yaml, loaded and hashed by the real loader);
the mechanism is built from its real contacts with the analytic dome actuator so that these tests
exercise the control commands, not the membrane solver (tests/test_mechanics_* cover that).
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

import iabcli.layout.model as layout_model
from iabcli.cli import app
from iabcli.grasp.actuators import AnalyticDomeActuator
from iabcli.layout.schedule import read_schedule
from iabcli.layout.trajectory import write_trajectory
from iabcli.mechanism import Mechanism

runner = CliRunner()


def analytic_mechanism(loaded) -> Mechanism:
    """The layout's real contacts and limits with analytic dome actuators."""
    head = layout_model.build_head(loaded)
    con = layout_model.build_contacts(loaded, head)
    ids, mounts, axes = layout_model.iab_arrays(loaded)
    L = loaded.layout
    n = len(ids)
    act = AnalyticDomeActuator()
    return Mechanism(
        name=L.name,
        ids=tuple(ids),
        mounts_m=mounts,
        axes=axes,
        points_m=con.points_m,
        frames=con.frames,
        standoff_m=con.standoff_m,
        curvatures_per_m=np.column_stack([con.k1, con.k2]),
        actuators=tuple(act for _ in range(n)),
        disc_radius_m=np.full(n, 0.0275),
        thickness_m=np.full(n, 0.0025),
        contact_model=L.contact.model,
        friction=L.contact.friction,
        torsional_friction_m=L.contact.torsional_friction_m,
        p_min_pa=L.pressure.min_pa,
        p_max_pa=L.pressure.max_pa,
        max_rate_pa_s=L.pressure.max_rate_pa_s,
        time_constant_s=L.pressure.time_constant_s,
        head_mass_kg=L.head.mass_kg,
        head_inertia_kg_m2=head.inertia_tensor(L.head.mass_kg),
        head_com_m=head.centre_of_volume_m,
        correction_box=np.r_[[5e-3] * 3, [np.radians(3)] * 3],
        valves=np.arange(n),
        iab_density_kg_m3=np.full(n, 1070.0),
    )


@pytest.fixture
def files(tmp_path, monkeypatch, mechanisms):
    monkeypatch.setattr(layout_model, "build_mechanism", analytic_mechanism)
    layout = tmp_path / "paper.yaml"
    shutil.copy(mechanisms / "paper-8iab.yaml", layout)
    traj = tmp_path / "traj.csv"
    t = np.round(np.linspace(0.0, 0.6, 31), 6)
    pose = np.zeros((31, 6))
    pose[t >= 0.2, 0] = 0.4e-3
    pose[t >= 0.2, 4] = np.radians(0.2)
    write_trajectory(traj, t, pose)
    return tmp_path, layout, traj


def _run(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_schedule_writes_a_valid_schedule_and_reports(files):
    tmp, layout, traj = files
    out = tmp / "s.csv"
    r = _run("schedule", layout, traj, "-o", out, "--json", "--plot", tmp / "s.png")
    assert r.exit_code == 0, r.stderr
    rec = json.loads(r.stdout)
    from iabcli.layout import load_layout

    loaded = load_layout(layout)
    sched = read_schedule(out, loaded)  # hash, columns, limits and ramps all checked
    assert rec["rows"] == len(sched.t_s) == 61 and rec["layout_sha256"] == loaded.sha256
    assert set(sched.ids) == {i.id for i in loaded.layout.iabs}
    assert rec["qp"]["statuses"] == {"solved": 61}
    # the step at 0.2 s cannot be reached in one row under the rate limit: reported, with why
    assert not rec["reachable"] and rec["unreachable"][0]["t_start_s"] <= 0.2
    assert "pressure-rate limit" in rec["unreachable"][0]["limited_by"]
    first = rec["unreachable_steps"][0]
    assert first["error_mm"] > 0.1 or first["error_deg"] > 0.1
    assert (tmp / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_schedule_human_summary(files):
    tmp, layout, traj = files
    r = _run("schedule", layout, traj, "-o", tmp / "s.csv", "--rate", "50 Hz")
    assert r.exit_code == 0, r.stderr
    assert r.stdout.startswith(f"wrote {tmp / 's.csv'}: 31 rows x 8 IABs at 50 Hz over 0.6 s")
    assert "miss their target by more than 0.1 mm / 0.1 deg" in r.stdout


def test_simulate_open_and_closed_loop(files):
    tmp, layout, traj = files
    out = tmp / "s.csv"
    assert _run("schedule", layout, traj, "-o", out).exit_code == 0
    r = _run("simulate", layout, out, "--trajectory", traj, "--json", "--plot", tmp / "sim.png")
    assert r.exit_code == 0, r.stderr
    rec = json.loads(r.stdout)
    tr = rec["tracking"]
    for key in (
        "max_error_mm",
        "p90_error_mm",
        "max_error_deg",
        "p90_error_deg",
        "fraction_within",
    ):
        assert key in tr and tr[key] is not None
    assert tr["max_error_mm"] < 0.5 and tr["fraction_within"] == 1.0
    assert rec["mode"] == "open-loop" and not rec["contact_lost"]
    assert (tmp / "sim.png").stat().st_size > 10000
    r = _run(
        "simulate",
        layout,
        "--trajectory",
        traj,
        "--closed-loop",
        "--json",
        "--seed",
        "2",
        "--tracker-rate",
        "50 Hz",
        "--pressure-gate",
        "0 kPa",
    )
    assert r.exit_code == 0, r.stderr
    rec = json.loads(r.stdout)
    assert rec["mode"] == "closed-loop" and rec["closed_loop"]["tracker_rate_hz"] == 50.0
    assert rec["closed_loop"]["tracker_noise_mm"] == pytest.approx(0.1)
    assert "pressure_gate_kpa" not in rec["closed_loop"]  # 0: the tracker's gate alone
    assert rec["tracking"]["max_error_mm"] < 1.0


def test_simulate_without_trajectory_reports_motion_only(files):
    tmp, layout, traj = files
    out = tmp / "s.csv"
    assert _run("schedule", layout, traj, "-o", out).exit_code == 0
    r = _run("simulate", layout, out)
    assert r.exit_code == 0, r.stderr
    assert "peak motion" in r.stdout and "tracking error" not in r.stdout


def test_schedule_of_another_layout_is_refused(files):
    tmp, layout, traj = files
    out = tmp / "s.csv"
    assert _run("schedule", layout, traj, "-o", out).exit_code == 0
    layout.write_text(layout.read_text() + "# edited\n")
    r = _run("simulate", layout, out)
    assert r.exit_code == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(
        f"{out}:1: layout: schedule was made for layout 'paper-8iab' sha256:"
    )
    assert "regenerate the schedule" in lines[0]


@pytest.mark.parametrize(
    "body, message",
    [
        (
            "t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n0.2,0,0,0,0,0,0\n",
            "TRAJ:4: t_s: time not increasing (got 0.2 after 0.5)",
        ),
        (
            "t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n0.5,0,nan,0,0,0,0\n",
            "TRAJ:3: y_mm: not finite (got 'nan')",
        ),
        (
            "t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg\n0,0,0,0,0,0\n",
            "TRAJ:1: header: missing column(s) rz (expected t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg)",
        ),
    ],
)
def test_bad_trajectories_get_one_line_and_exit_2(files, body, message):
    tmp, layout, _ = files
    bad = tmp / "bad.csv"
    bad.write_text(body)
    out = tmp / "never.csv"
    r = _run("schedule", layout, bad, "-o", out)
    assert r.exit_code == 2
    assert r.stderr.strip().replace(str(bad), "TRAJ") == message
    assert not out.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--rate", "0 Hz"], "--rate: must be a rate in (0, 10000] (got 0.0)"),
        (["--rate", "fast"], None),
        (
            ["--position-tolerance", "-1 mm"],
            "--position-tolerance: must be a length > 0 (got -0.001)",
        ),
    ],
)
def test_bad_schedule_options(files, args, message):
    tmp, layout, traj = files
    r = _run("schedule", layout, traj, "-o", tmp / "s.csv", *args)
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
    if message is not None:
        assert r.stderr.strip() == message
    else:
        assert r.stderr.startswith("--rate: ")
    assert not (tmp / "s.csv").exists()


def test_simulate_argument_errors(files):
    tmp, layout, traj = files
    r = _run("simulate", layout)
    assert r.exit_code == 2
    assert r.stderr.strip() == (
        "SCHEDULE: missing SCHEDULE (expected a schedule CSV, or --closed-loop with --trajectory)"
    )
    r = _run("simulate", layout, "--closed-loop")
    assert r.exit_code == 2
    assert r.stderr.strip() == (
        "--trajectory: --closed-loop needs --trajectory (the target the controller tracks) or "
        "--patient-motion (the motion it must hold the head against)"
    )
    r = _run("simulate", layout, tmp / "s.csv", "--gain-error-sd", "0.1")
    assert r.exit_code == 2 and r.stderr.strip() == (
        "--gain-error-sd: only with --closed-loop (an open-loop replay has no model)"
    )
    r = _run("simulate", layout, "--trajectory", traj, "--closed-loop", "--gain-error-sd", "0.7")
    assert r.exit_code == 2 and r.stderr.strip() == "--gain-error-sd: must be in [0, 0.5] (got 0.7)"
    r = _run("simulate", layout, "--trajectory", traj, "--closed-loop", "--damping-error", "-1")
    assert r.exit_code == 2 and r.stderr.strip() == (
        "--damping-error: must be in [-0.9, 0.9] (got -1)"
    )
    r = _run("simulate", layout, "--closed-loop", "--patient-motion", tmp / "none.csv")
    assert r.exit_code == 2 and r.stderr.strip() == f"{tmp / 'none.csv'}: file not found"
    r = _run("simulate", layout, "--trajectory", traj, "--closed-loop", "--feedback-gain", "0")
    assert r.exit_code == 2 and r.stderr.strip() == "--feedback-gain: must be in (0, 1] (got 0)"
    r = _run("simulate", layout, tmp / "s.csv", "--model-error", "0.1")
    assert r.exit_code == 2 and r.stderr.strip() == (
        "--model-error: only with --closed-loop (an open-loop replay has no model to be wrong)"
    )
    r = _run("simulate", layout, tmp / "s.csv", "--rate", "200 Hz")
    assert r.exit_code == 2 and r.stderr.strip() == (
        "--rate: only with --closed-loop (an open-loop replay runs at the schedule's rows)"
    )
    r = _run("simulate", layout, tmp / "missing.csv")
    assert r.exit_code == 2 and r.stderr.strip() == f"{tmp / 'missing.csv'}: file not found"
    r = _run("simulate", layout, "--trajectory", traj, "--closed-loop", "--pressure-gate", "2 mm")
    assert r.exit_code == 2 and r.stderr.strip() == (
        "--pressure-gate: '2 mm' is not a pressure (expected units convertible to Pa)"
    )
    r = _run("simulate", layout, "--trajectory", traj, "--closed-loop", "--pressure-gate", "-1kPa")
    assert r.exit_code == 2 and r.stderr.strip() == "--pressure-gate: must be >= 0 (got -1000.0)"


def test_schedule_columns_may_come_in_any_order(files):
    tmp, layout, traj = files
    out = tmp / "s.csv"
    assert _run("schedule", layout, traj, "-o", out).exit_code == 0
    lines = out.read_text().splitlines()
    rows = [line.split(",") for line in lines[1:]]
    swapped = [",".join([r[0], *r[1:][::-1]]) for r in rows]
    other = tmp / "reversed.csv"
    other.write_text("\n".join([lines[0], *swapped]) + "\n")
    a = json.loads(_run("simulate", layout, out, "--json").stdout)
    b = json.loads(_run("simulate", layout, other, "--json").stdout)
    assert (
        a["final_pose"] == b["final_pose"] and a["peak_translation_mm"] == b["peak_translation_mm"]
    )


def test_layout_that_cannot_hold_the_head_is_an_input_error(files, monkeypatch):
    from dataclasses import replace

    tmp, layout, traj = files
    monkeypatch.setattr(
        layout_model,
        "build_mechanism",
        lambda loaded: replace(analytic_mechanism(loaded), head_mass_kg=2000.0),
    )
    out = tmp / "s.csv"
    r = _run("schedule", layout, traj, "-o", out)
    assert r.exit_code == 2 and not out.exists()
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1
    assert (
        lines[0].startswith(f"{layout}:")
        and ": iabs: cannot control this layout: no operating point" in lines[0]
    )


def test_bundled_layout_with_the_membrane_actuator_end_to_end(tmp_path, mechanisms):
    """No monkeypatching: the bundled layout, its tabulated membrane actuators, a short step."""
    traj = tmp_path / "short.csv"
    t = np.round(np.linspace(0.0, 0.3, 16), 6)
    pose = np.zeros((16, 6))
    pose[t >= 0.1, 2] = 0.3e-3
    write_trajectory(traj, t, pose)
    out = tmp_path / "s.csv"
    layout = mechanisms / "paper-8iab.yaml"
    r = _run("schedule", layout, traj, "-o", out, "--json")
    assert r.exit_code == 0, r.stderr
    rec = json.loads(r.stdout)
    assert rec["rows"] == 31 and rec["qp"]["statuses"] == {"solved": 31}
    assert (
        1e3 * rec["pressure_range_kpa"][0] > 20.6e3 and 1e3 * rec["pressure_range_kpa"][1] < 103.5e3
    )
    r = _run("simulate", layout, out, "--trajectory", traj, "--json")
    assert r.exit_code == 0, r.stderr
    sim = json.loads(r.stdout)
    assert sim["tracking"]["max_error_mm"] < 0.5 and not sim["contact_lost"]
    assert 3.0 < min(sim["natural_frequencies_hz"]) < 30.0


def test_closed_loop_patient_motion_reports_the_beam_gate(files):
    """--patient-motion without a trajectory: the loop holds the operating pose; the record
    carries the beam-gate figures, the pneumatics and the skin pressure per contact."""
    tmp, layout, _traj = files
    pm = tmp / "pm.csv"
    t = np.round(np.linspace(0.0, 1.6, 81), 6)
    pose = np.zeros((81, 6))
    pose[t >= 0.8, 2] = 1.0e-3  # a 1 mm step of the patient: the gate must hold
    write_trajectory(pm, t, pose)
    r = _run(
        "simulate", layout, "--closed-loop", "--patient-motion", pm, "--gain-error-sd", "0.1",
        "--tracker-rate", "15 Hz", "--tracker-latency", "150 ms", "--lead-in", "1.5 s", "--json",
    )  # fmt: skip
    assert r.exit_code == 0, r.stderr
    rec = json.loads(r.stdout)
    tr = rec["tracking"]
    assert 0.0 < tr["beam_hold_fraction"] < 1.0
    assert 0.0 <= tr["beam_on_fraction_within"] <= 1.0
    assert rec["closed_loop"]["patient_motion"] is True
    assert rec["closed_loop"]["gain_error_sd"] == 0.1
    # the pressure gate is on by default: its threshold and alarm count are in the record
    assert rec["closed_loop"]["pressure_gate_kpa"] == 1.5
    assert rec["closed_loop"]["pressure_alarm_steps"] >= 0
    assert len(rec["closed_loop"]["force_factors"]) == 8
    assert rec["pneumatics"]["line_length_m"] == 5.0
    skin = rec["skin_pressure"]
    assert len(skin["peak_kpa"]) == 8
    assert skin["max_kpa"] == max(skin["peak_kpa"].values())
    # a membrane presses the skin with its gauge pressure: the peak is the largest pressure
    assert skin["max_kpa"] == pytest.approx(rec["pressure_range_kpa"][1], rel=1e-9)


def test_first_order_valves_match_the_no_line_plant(files):
    """--first-order-valves: no line, no gas; the record says so."""
    tmp, layout, traj = files
    out = tmp / "s.csv"
    assert _run("schedule", layout, traj, "-o", out).exit_code == 0
    r = _run("simulate", layout, out, "--first-order-valves", "--json")
    assert r.exit_code == 0, r.stderr
    rec = json.loads(r.stdout)
    assert rec["pneumatics"]["line_length_m"] == 0.0
    assert rec["pneumatics"]["gas_stiffness"] is False
    assert rec["tracking"] is None
