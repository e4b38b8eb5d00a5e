"""``iab schedule`` and ``iab simulate``: pressure schedules from pose trajectories, and the
predicted motion of the head under a schedule (open loop) or under the schedule QP fed back
from a simulated tracker (closed loop). Each command parses, makes one library call
(:mod:`iabcli.control.runs`) and prints."""

from __future__ import annotations

from pathlib import Path

import typer

from . import _schedule_options as o
from ._app import app


def _source(loaded, **paths) -> dict:
    rec = {"layout": loaded.layout.name, "layout_file": str(loaded.path)}
    rec["layout_sha256"] = loaded.sha256
    return rec | {k: (None if v is None else str(v)) for k, v in paths.items()}


def _target(traj) -> tuple:
    """``((t_s, pose), path)`` of a loaded trajectory; ``(None, None)`` without one."""
    return (None, None) if traj is None else ((traj.t_s, traj.pose), traj.path)


@app.command()
def schedule(
    layout: Path = o.LAYOUT,
    trajectory: Path = typer.Argument(
        ..., help="trajectory CSV (t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg)"
    ),
    output: Path = typer.Option(..., "-o", "--output", help="schedule CSV to write"),
    rate: str = o.RATE,
    position_tolerance: str = o.POS_TOL,
    angle_tolerance: str = o.ANG_TOL,
    plot: Path | None = o.SCHED_PLOT,
    json_out: bool = o.JSON,
) -> None:
    """Pressure schedule that makes the head follow a pose trajectory.

    One convex QP per row (tracking + smoothness; pressure, rate, contact-force and friction-cone
    constraints), relinearised about the model state each row, OSQP warm-started. Targets the
    model cannot reach are reported with how far off they are; nothing is clipped silently.
    """
    from ..control.runs import plan_schedule_file
    from ..fileio import check_output_files
    from ..layout import load_layout
    from ..layout.model import build_mechanism
    from ..layout.schedule import write_schedule
    from ..layout.trajectory import load_trajectory

    opts = o.schedule_options(rate, position_tolerance, angle_tolerance)
    # before the work: no folder in the way, no input overwritten, no two outputs on one file
    check_output_files({"--output": output, "--plot": plot}, (layout, trajectory))
    loaded = load_layout(layout)
    traj = load_trajectory(trajectory)
    o.check_steps(traj.t_s, opts.rate_hz, traj.path)
    mech = build_mechanism(loaded)
    src = _source(loaded, trajectory=traj.path, schedule=output)
    pneu = o.pneumatics(loaded, False)
    run = o.execute(
        loaded,
        "schedule",
        json_out,
        "schedule",
        lambda bar: plan_schedule_file(
            mech, traj.t_s, traj.pose, opts, source=src, progress=bar, pneumatics=pneu
        ),
    )
    res = run.result
    write_schedule(output, mech.name, loaded.sha256, res.t_s, *run.schedule_columns())
    from ..report.control_plots import schedule_figure

    o.emit(run, plot, json_out, lambda: schedule_figure(run, traj.t_s, traj.pose))


@app.command()
def simulate(
    layout: Path = o.LAYOUT,
    schedule_file: Path | None = o.SCHEDULE,
    trajectory: Path | None = o.TRAJECTORY,
    json_out: bool = o.JSON,
    plot: Path | None = o.SIM_PLOT,
    closed_loop: bool = o.CLOSED,
    rate: str | None = o.CL_RATE,
    tracker_rate: str = o.TR_RATE,
    tracker_latency: str = o.TR_LAT,
    tracker_noise: str = o.TR_NOISE,
    tracker_angle_noise: str = o.TR_ANG,
    seed: int = o.SEED,
    feedback_gain: float | None = o.GAIN,
    model_error: float = o.MODEL_ERR,
    lead_in: str = o.LEAD,
    damping_ratio: float = o.DAMPING,
    tolerance_mm: float = o.TOL_MM,
    tolerance_deg: float = o.TOL_DEG,
    patient_motion: Path | None = o.PATIENT,
    gain_error_sd: float = o.GAIN_SD,
    damping_error: float = o.DAMP_ERR,
    friction_error: float = o.FRIC_ERR,
    hysteresis: str = o.HYST,
    first_order_valves: bool = o.FIRST_ORDER,
    controller: str = o.CONTROLLER,
    pressure_gate: str = o.P_GATE,
) -> None:
    """Time-domain prediction of the head's motion under a schedule, or in closed loop.

    A rigid head on the IABs' contacts, fed through regulators, tubing (the layout's pneumatics:
    section) and the domes' gas. Errors against --trajectory; closed loop: the beam gate too."""
    opts = dict(locals())
    from ..control.runs import SimulationMode, iab_ids, simulate_run
    from ..fileio import check_output_files
    from ..layout import load_layout
    from ..layout.model import build_mechanism
    from ..layout.schedule import read_schedule
    from ..layout.trajectory import load_trajectory
    from ..report.control_plots import simulation_figure

    o.check_simulate(opts)
    check_output_files({"--plot": plot}, (layout, schedule_file, trajectory, patient_motion))
    loaded = load_layout(layout)
    sched = read_schedule(schedule_file, loaded) if schedule_file is not None else None
    traj = load_trajectory(trajectory) if trajectory is not None else None
    mech = build_mechanism(loaded)
    settings = o.closed_loop_settings(sched, opts, traj) if closed_loop else None
    mode = SimulationMode.CLOSED_LOOP if closed_loop else SimulationMode.OPEN_LOOP
    target, tpath = _target(traj)
    src = _source(loaded, schedule=schedule_file, trajectory=tpath)
    kw = {"schedule": o.schedule_table(sched, iab_ids(mech)), "target": target, "source": src}
    kw |= {"pneumatics": o.pneumatics(loaded, first_order_valves)}
    kw |= {k: opts[k] for k in ("damping_ratio", "tolerance_mm", "tolerance_deg")}

    def call(progress):
        return simulate_run(mech, mode, progress=progress, settings=settings, **kw)

    run = o.execute(loaded, mode.label, json_out, mode.task, call, tpath)
    o.emit(run, plot, json_out, lambda: simulation_figure(run, f"{mode} simulation of {mech.name}"))
