"""``iab schedule`` and ``iab simulate``: pressure schedules from pose trajectories, and the
predicted motion of the head under a schedule (open loop) or under the schedule QP fed back
from a simulated tracker (closed loop)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError, RuntimeFault
from ._app import app, option_quantity, print_json


class _Progress:
    """A rich bar on stderr while the core reports progress (only on a terminal)."""

    def __init__(self, label: str, enabled: bool):
        self.enabled = enabled
        self.label = label
        self.progress = None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.progress = Progress(
                TextColumn(self.label),
                BarColumn(),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self.progress.start()
            self.task = self.progress.add_task(self.label, total=1.0)
        return self

    def __call__(self, done, total):
        if self.progress is not None and total:
            self.progress.update(self.task, completed=float(done) / float(total))

    def __exit__(self, *exc):
        if self.progress is not None:
            self.progress.stop()


def _positive(value: float | None, option: str, what: str, upper: float | None = None) -> float:
    if (
        value is None
        or not np.isfinite(value)
        or value <= 0
        or (upper is not None and value > upper)
    ):
        rng = f"in (0, {upper:g}]" if upper is not None else "> 0"
        raise InputError(f"must be {what} {rng} (got {value!r})", key=option)
    return float(value)


def _plant(loaded, damping_ratio: float = 0.3):
    """Mechanism and plant of a loaded layout; layouts that hold no head are input errors."""
    from ..control.plant import PlantError, build_plant
    from ..layout.model import build_mechanism

    mech = build_mechanism(loaded)
    try:
        return mech, build_plant(mech, damping_ratio=damping_ratio)
    except InputError:
        raise
    except (PlantError, ValueError) as exc:
        # PlantError: no operating point / no elastic hold; other ValueErrors: the actuator
        # model's domain (e.g. standoffs the membrane table does not cover)
        raise InputError(
            f"cannot control this layout: {exc}",
            file=str(loaded.path),
            line=loaded.line_of("iabs") if hasattr(loaded, "line_of") else None,
            key="iabs",
        ) from None


def _options(rate: str, position_tolerance: str, angle_tolerance: str):
    from ..control.schedule_qp import ScheduleOptions

    rate_hz = _positive(option_quantity(rate, "frequency", "--rate"), "--rate", "a rate", 10000.0)
    tol_m = _positive(
        option_quantity(position_tolerance, "length", "--position-tolerance"),
        "--position-tolerance",
        "a length",
    )
    tol_rad = _positive(
        option_quantity(angle_tolerance, "angle", "--angle-tolerance"),
        "--angle-tolerance",
        "an angle",
    )
    return ScheduleOptions(rate_hz=rate_hz, report_position_m=tol_m, report_angle_rad=tol_rad)


def _span_record(sp) -> dict:
    return {
        "t_start_s": sp.t_start_s,
        "t_end_s": sp.t_end_s,
        "max_error_mm": sp.max_error_mm,
        "max_error_deg": sp.max_error_deg,
        "limited_by": list(sp.limited_by),
    }


def _write_plot(path: Path, fig) -> None:
    from ..fileio import atomic_write_bytes
    from ..report.control_plots import png_bytes

    atomic_write_bytes(path, png_bytes(fig))


@app.command()
def schedule(
    layout: Path = typer.Argument(..., help="layout YAML"),
    trajectory: Path = typer.Argument(
        ..., help="trajectory CSV (t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg)"
    ),
    output: Path = typer.Option(..., "-o", "--output", help="schedule CSV to write"),
    rate: str = typer.Option(
        "100 Hz", "--rate", help="schedule rows per second (e.g. 100, '200 Hz')"
    ),
    position_tolerance: str = typer.Option(
        "0.1 mm", "--position-tolerance", help="report a step whose target is missed by more"
    ),
    angle_tolerance: str = typer.Option(
        "0.1 deg", "--angle-tolerance", help="report a step whose target is missed by more"
    ),
    plot: Path | None = typer.Option(
        None, "--plot", help="PNG of target vs model pose and pressures"
    ),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
) -> None:
    """Pressure schedule that makes the head follow a pose trajectory.

    One convex QP per row (tracking + smoothness; pressure, rate, contact-force and friction-cone
    constraints), relinearised about the model state each row, OSQP warm-started. Targets the
    model cannot reach are reported with how far off they are; nothing is clipped silently.
    """
    from ..control.schedule_qp import limit_names, plan_schedule
    from ..fileio import check_output_file
    from ..layout import load_layout
    from ..layout.schedule import write_schedule
    from ..layout.trajectory import load_trajectory

    opts = _options(rate, position_tolerance, angle_tolerance)
    for out_path in (output, plot):  # refuse a folder in the way before the work, not after
        if out_path is not None:
            check_output_file(out_path)
    loaded = load_layout(layout)
    traj = load_trajectory(trajectory)
    _mech, plant = _plant(loaded)
    with _Progress("schedule", sys.stderr.isatty() and not json_out) as bar:
        try:
            res = plan_schedule(plant, traj.t_s, traj.pose, opts, progress=bar)
        except (RuntimeError, ValueError) as exc:
            # a solver failure, or the model head leaving the actuator model's domain
            raise RuntimeFault(f"schedule failed: {exc}") from None
    write_schedule(output, loaded.layout.name, loaded.sha256, res.t_s, plant.ids, res.commands_pa)
    if plot is not None:
        from ..report.control_plots import tracking_figure

        fig = tracking_figure(
            res.t_s,
            res.model_pose,
            res.model_pressures_pa,
            plant.p_min_pa,
            plant.p_max_pa,
            plant.ids,
            traj.t_s,
            traj.pose,
            res.commands_pa,
            1e3 * opts.report_position_m,
            np.degrees(opts.report_angle_rad),
            title=f"schedule for {loaded.layout.name}: model pose vs target",
        )
        _write_plot(plot, fig)
    tol_mm, tol_deg = 1e3 * opts.report_position_m, np.degrees(opts.report_angle_rad)
    bad = np.flatnonzero((res.error_mm > tol_mm) | (res.error_deg > tol_deg))
    cause = np.concatenate([[0], res.limits[:-1]])
    record = {
        "layout": loaded.layout.name,
        "layout_file": str(loaded.path),
        "layout_sha256": loaded.sha256,
        "trajectory": str(traj.path),
        "schedule": str(output),
        "rows": int(res.t_s.size),
        "rate_hz": opts.rate_hz,
        "duration_s": float(res.t_s[-1] - res.t_s[0]),
        "operating_pressures_kpa": dict(
            zip(plant.ids, (plant.operating_pressures_pa / 1e3).tolist(), strict=False)
        ),
        "pressure_range_kpa": [
            float(res.commands_pa.min() / 1e3),
            float(res.commands_pa.max() / 1e3),
        ],
        "limits_kpa": [plant.p_min_pa / 1e3, plant.p_max_pa / 1e3],
        "model_error": {
            "max_mm": float(res.error_mm.max()),
            "max_deg": float(res.error_deg.max()),
            "p90_mm": float(np.percentile(res.error_mm, 90)),
            "p90_deg": float(np.percentile(res.error_deg, 90)),
        },
        "tolerance": {"mm": tol_mm, "deg": tol_deg},
        "reachable": not res.unreachable,
        "unreachable": [_span_record(s) for s in res.unreachable],
        "unreachable_steps": [
            {
                "t_s": float(res.t_s[k]),
                "error_mm": float(res.error_mm[k]),
                "error_deg": float(res.error_deg[k]),
                "limited_by": list(limit_names(int(cause[k]))),
            }
            for k in bad
        ],
        "max_contact_slack_n": float(res.slack_n.max()),
        "qp": {
            "median_solve_ms": 1e3 * float(np.median(res.solve_time_s)),
            "median_step_ms": 1e3 * float(np.median(res.step_time_s)),
            "max_step_ms": 1e3 * float(res.step_time_s.max()),
            "statuses": res.statuses,
        },
    }
    if plot is not None:
        record["plot"] = str(plot)
    if json_out:
        print_json(record)
        return
    typer.echo(
        f"wrote {output}: {record['rows']} rows x {plant.n} IABs at {opts.rate_hz:g} Hz over "
        f"{record['duration_s']:g} s for layout {loaded.layout.name!r}"
    )
    typer.echo(
        f"  pressures {record['pressure_range_kpa'][0]:.2f}–{record['pressure_range_kpa'][1]:.2f} kPa "
        f"(limits {plant.p_min_pa / 1e3:.4g}–{plant.p_max_pa / 1e3:.4g} kPa)"
    )
    me = record["model_error"]
    typer.echo(
        f"  model pose vs target: max {me['max_mm']:.3f} mm / {me['max_deg']:.3f} deg, "
        f"p90 {me['p90_mm']:.3f} mm / {me['p90_deg']:.3f} deg"
    )
    typer.echo(
        f"  QP: median {record['qp']['median_solve_ms']:.3f} ms solve, "
        f"{record['qp']['median_step_ms']:.3f} ms per step"
    )
    if res.unreachable:
        typer.echo(
            f"  {len(bad)} of {res.t_s.size} rows miss their target by more than "
            f"{tol_mm:g} mm / {tol_deg:g} deg:"
        )
        for s in res.unreachable[:20]:
            why = ", ".join(s.limited_by) or "tracking/smoothness trade-off"
            typer.echo(
                f"    t = {s.t_start_s:.3f}–{s.t_end_s:.3f} s: up to {s.max_error_mm:.3f} mm / "
                f"{s.max_error_deg:.3f} deg off (limited by {why})"
            )
        if len(res.unreachable) > 20:
            typer.echo(f"    ... {len(res.unreachable) - 20} more spans (see --json)")
    else:
        typer.echo(f"  every target reached within {tol_mm:g} mm / {tol_deg:g} deg")
    if plot is not None:
        typer.echo(f"  plot: {plot}")


@app.command()
def simulate(
    layout: Path = typer.Argument(..., help="layout YAML"),
    schedule_file: Path | None = typer.Argument(
        None, metavar="[SCHEDULE]", help="schedule CSV (optional with --closed-loop)"
    ),
    trajectory: Path | None = typer.Option(
        None, "--trajectory", help="target trajectory CSV (errors are reported against it)"
    ),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
    plot: Path | None = typer.Option(
        None, "--plot", help="PNG of target vs predicted pose and pressures vs limits"
    ),
    closed_loop: bool = typer.Option(
        False,
        "--closed-loop",
        help="run the schedule QP as feedback on simulated tracker measurements",
    ),
    rate: str | None = typer.Option(
        None,
        "--rate",
        help="closed-loop control rate (default: the schedule's row rate, else 100 Hz)",
    ),
    tracker_rate: str = typer.Option("30 Hz", "--tracker-rate", help="tracker sample rate"),
    tracker_latency: str = typer.Option(
        "30 ms", "--tracker-latency", help="delay from sample to controller"
    ),
    tracker_noise: str = typer.Option(
        "0.1 mm", "--tracker-noise", help="translation noise (std per axis)"
    ),
    tracker_angle_noise: str = typer.Option(
        "0.05 deg", "--tracker-angle-noise", help="rotation noise (std per axis)"
    ),
    seed: int = typer.Option(0, "--seed", help="tracker noise seed"),
    feedback_gain: float = typer.Option(
        0.15, "--feedback-gain", help="closed loop: gain (0, 1] of the pose-offset estimate"
    ),
    model_error: float = typer.Option(
        0.0,
        "--model-error",
        help="closed loop: the simulated IABs push (1 + this) times what the model believes",
    ),
    lead_in: str = typer.Option(
        "0 s",
        "--lead-in",
        help="closed loop: settle this long on the first target before the trajectory",
    ),
    damping_ratio: float = typer.Option(
        0.3, "--damping-ratio", help="damping ratio of the slowest head mode"
    ),
    tolerance_mm: float = typer.Option(
        0.5, "--tolerance-mm", help="tolerance of the 'fraction within' figure"
    ),
    tolerance_deg: float = typer.Option(
        0.5, "--tolerance-deg", help="tolerance of the 'fraction within' figure"
    ),
) -> None:
    """Time-domain prediction of the head's motion under a schedule.

    The head is a rigid body on the IABs' non-linear contact forces with gravity, contact
    dampers, a first-order pneumatic lag per valve and the domes' moving mass (scipy solve_ivp).
    With --trajectory, reports max/p90 translation and rotation errors and the fraction of time
    within 0.5 mm and 0.5 deg.
    """
    from ..control.simulate import simulate_schedule, tracking_metrics
    from ..fileio import check_output_file
    from ..layout import load_layout
    from ..layout.schedule import read_schedule
    from ..layout.trajectory import load_trajectory

    if plot is not None:
        check_output_file(plot)  # refuse a folder in the way before the work, not after
    if not 0.0 <= damping_ratio <= 10.0:
        raise InputError(f"must be in [0, 10] (got {damping_ratio:g})", key="--damping-ratio")
    if not 0.0 < feedback_gain <= 1.0:
        raise InputError(f"must be in (0, 1] (got {feedback_gain:g})", key="--feedback-gain")
    if not -0.9 <= model_error <= 2.0:
        raise InputError(f"must be in [-0.9, 2] (got {model_error:g})", key="--model-error")
    if rate is not None and not closed_loop:
        raise InputError(
            "only with --closed-loop (an open-loop replay runs at the schedule's rows)",
            key="--rate",
        )
    if model_error != 0.0 and not closed_loop:
        raise InputError(
            "only with --closed-loop (an open-loop replay has no model to be wrong)",
            key="--model-error",
        )
    for val, opt in ((tolerance_mm, "--tolerance-mm"), (tolerance_deg, "--tolerance-deg")):
        _positive(val, opt, "a tolerance")
    if schedule_file is None and not closed_loop:
        raise InputError(
            "missing SCHEDULE (expected a schedule CSV, or --closed-loop with --trajectory)",
            key="SCHEDULE",
        )
    if closed_loop and trajectory is None:
        raise InputError(
            "--closed-loop needs --trajectory (the target the controller tracks)",
            key="--trajectory",
        )
    loaded = load_layout(layout)
    sched = read_schedule(schedule_file, loaded) if schedule_file is not None else None
    traj = load_trajectory(trajectory) if trajectory is not None else None
    _mech, plant = _plant(loaded, damping_ratio)
    order = None
    if sched is not None:
        order = [sched.ids.index(i) for i in plant.ids]
    record = {
        "layout": loaded.layout.name,
        "layout_file": str(loaded.path),
        "layout_sha256": loaded.sha256,
        "schedule": str(schedule_file) if schedule_file is not None else None,
        "trajectory": str(traj.path) if traj is not None else None,
        "mode": "closed-loop" if closed_loop else "open-loop",
        "natural_frequencies_hz": plant.natural_frequencies_hz().tolist(),
        "damping_ratio": damping_ratio,
        "time_constant_s": plant.time_constant_s,
    }
    if closed_loop:
        from ..control.closed_loop import TrackerModel, simulate_closed_loop
        from ..control.plant import with_force_error
        from ..control.schedule_qp import ScheduleOptions

        if rate is not None:
            rate_hz = _positive(
                option_quantity(rate, "frequency", "--rate"), "--rate", "a rate", 10000.0
            )
        elif sched is not None and sched.t_s.size > 1:
            rate_hz = 1.0 / float(np.median(np.diff(sched.t_s)))
        else:
            rate_hz = 100.0
        tr = TrackerModel(
            rate_hz=_positive(
                option_quantity(tracker_rate, "frequency", "--tracker-rate"),
                "--tracker-rate",
                "a rate",
                10000.0,
            ),
            latency_s=_nonneg(
                option_quantity(tracker_latency, "time", "--tracker-latency"), "--tracker-latency"
            ),
            noise_m=_nonneg(
                option_quantity(tracker_noise, "length", "--tracker-noise"), "--tracker-noise"
            ),
            noise_rad=_nonneg(
                option_quantity(tracker_angle_noise, "angle", "--tracker-angle-noise"),
                "--tracker-angle-noise",
            ),
            seed=int(seed),
        )
        lead = _nonneg(option_quantity(lead_in, "time", "--lead-in"), "--lead-in")
        truth = with_force_error(plant, 1.0 + model_error)
        with _Progress("closed loop", sys.stderr.isatty() and not json_out) as bar:
            try:
                cl = simulate_closed_loop(
                    plant,
                    traj.t_s,
                    traj.pose,
                    ScheduleOptions(rate_hz=rate_hz),
                    tr,
                    feedback_gain,
                    true_plant=truth,
                    progress=bar,
                    lead_in_s=lead,
                )
            except (RuntimeError, ValueError) as exc:
                raise RuntimeFault(f"closed-loop simulation failed: {exc}") from None
        sim = cl.simulation
        record["closed_loop"] = {
            "control_rate_hz": rate_hz,
            "tracker_rate_hz": tr.rate_hz,
            "tracker_latency_s": tr.latency_s,
            "tracker_noise_mm": 1e3 * tr.noise_m,
            "tracker_noise_deg": float(np.degrees(tr.noise_rad)),
            "seed": tr.seed,
            "feedback_gain": feedback_gain,
            "model_error": model_error,
            "lead_in_s": lead,
            "median_step_ms": 1e3 * float(np.median(cl.step_time_s)),
            "limited_by": list(cl.limited_by()),
        }
    else:
        with _Progress("simulate", sys.stderr.isatty() and not json_out) as bar:
            try:
                sim = simulate_schedule(
                    plant, sched.t_s, sched.pressures_pa[:, order], progress=bar
                )
            except (RuntimeError, ValueError) as exc:
                raise RuntimeFault(f"simulation failed: {exc}") from None
    pose = sim.pose
    record.update(
        {
            "duration_s": float(sim.t_s[-1] - sim.t_s[0]),
            "samples": int(sim.t_s.size),
            "peak_translation_mm": float(1e3 * np.max(np.linalg.norm(pose[:, :3], axis=1))),
            "peak_rotation_deg": float(np.degrees(np.max(np.linalg.norm(pose[:, 3:], axis=1)))),
            "final_pose": {
                "translation_mm": (1e3 * pose[-1, :3]).tolist(),
                "rotation_deg": np.degrees(pose[-1, 3:]).tolist(),
            },
            "min_normal_force_n": float(sim.normal_force_n.min()),
            "max_cone_utilisation": float(np.max(sim.cone_utilisation)),
            "contact_lost": bool(np.any(sim.normal_force_n <= 0)),
            "pressure_range_kpa": [
                float(sim.pressures_pa.min() / 1e3),
                float(sim.pressures_pa.max() / 1e3),
            ],
        }
    )
    metrics = None
    if traj is not None:
        inside = (sim.t_s >= traj.t_s[0] - 1e-9) & (sim.t_s <= traj.t_s[-1] + 1e-9)
        if not np.any(inside):
            raise InputError(
                f"trajectory covers {traj.t_s[0]:g}–{traj.t_s[-1]:g} s but the schedule "
                f"{sim.t_s[0]:g}–{sim.t_s[-1]:g} s (expected overlapping times)",
                file=str(traj.path),
                key="t_s",
            )
        metrics = tracking_metrics(
            sim.t_s[inside], pose[inside], traj.t_s, traj.pose, tolerance_mm, tolerance_deg
        )
        record["tracking"] = metrics.as_dict()
    else:
        record["tracking"] = None
    if plot is not None:
        from ..report.control_plots import tracking_figure

        fig = tracking_figure(
            sim.t_s,
            pose,
            sim.pressures_pa,
            plant.p_min_pa,
            plant.p_max_pa,
            plant.ids,
            None if traj is None else traj.t_s,
            None if traj is None else traj.pose,
            sim.commands_pa,
            tolerance_mm,
            tolerance_deg,
            title=f"{record['mode']} simulation of {loaded.layout.name}",
        )
        _write_plot(plot, fig)
        record["plot"] = str(plot)
    if json_out:
        print_json(record)
        return
    what = "closed loop" if closed_loop else f"schedule {schedule_file}"
    typer.echo(
        f"simulated {record['duration_s']:g} s of {what} on layout {loaded.layout.name!r} "
        f"(head modes {min(record['natural_frequencies_hz']):.1f}–"
        f"{max(record['natural_frequencies_hz']):.1f} Hz, damping ratio {damping_ratio:g})"
    )
    typer.echo(
        f"  peak motion {record['peak_translation_mm']:.3f} mm / {record['peak_rotation_deg']:.3f} deg; "
        f"pressures {record['pressure_range_kpa'][0]:.2f}–{record['pressure_range_kpa'][1]:.2f} kPa"
    )
    typer.echo(
        f"  contacts: min normal force {record['min_normal_force_n']:.2f} N, max cone utilisation "
        f"{record['max_cone_utilisation']:.2f}"
        + ("  CONTACT LOST" if record["contact_lost"] else "")
    )
    if metrics is not None:
        m = metrics
        typer.echo(
            f"  tracking error: max {m.max_error_mm:.3f} mm / {m.max_error_deg:.3f} deg, "
            f"p90 {m.p90_error_mm:.3f} mm / {m.p90_error_deg:.3f} deg"
        )
        typer.echo(
            f"  within {tolerance_mm:g} mm and {tolerance_deg:g} deg: {100 * m.fraction_within:.1f}% of the time "
            f"({100 * m.fraction_within_mm:.1f}% / {100 * m.fraction_within_deg:.1f}%)"
        )
    if closed_loop:
        c = record["closed_loop"]
        typer.echo(
            f"  closed loop at {c['control_rate_hz']:g} Hz on a {c['tracker_rate_hz']:g} Hz tracker "
            f"({1e3 * c['tracker_latency_s']:g} ms latency, noise {c['tracker_noise_mm']:g} mm / "
            f"{c['tracker_noise_deg']:g} deg), median controller step {c['median_step_ms']:.3f} ms"
        )
    if plot is not None:
        typer.echo(f"  plot: {plot}")


def _nonneg(value, option: str) -> float:
    if value is None or not np.isfinite(value) or value < 0:
        raise InputError(f"must be >= 0 (got {value!r})", key=option)
    return float(value)
