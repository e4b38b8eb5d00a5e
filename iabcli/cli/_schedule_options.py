"""Options and input checks shared by ``iab schedule`` and ``iab simulate`` (cli/schedule.py).

Declared once here so the command functions stay short; nothing heavy is imported at module top
(``iab --help`` stays fast).
"""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ..errors import InputError, RuntimeFault
from ._app import option_quantity

LAYOUT = typer.Argument(..., help="layout YAML")
JSON = typer.Option(False, "--json", help="machine-readable result on stdout")
RATE = typer.Option("100 Hz", "--rate", help="schedule rows per second (e.g. 100, '200 Hz')")
POS_TOL = typer.Option(
    "0.1 mm", "--position-tolerance", help="report a step whose target is missed by more"
)
ANG_TOL = typer.Option(
    "0.1 deg", "--angle-tolerance", help="report a step whose target is missed by more"
)
SCHED_PLOT = typer.Option(None, "--plot", help="PNG of target vs model pose and pressures")
SIM_PLOT = typer.Option(
    None, "--plot", help="PNG of target vs predicted pose and pressures vs limits"
)
SCHEDULE = typer.Argument(
    None, metavar="[SCHEDULE]", help="schedule CSV (optional with --closed-loop)"
)
TRAJECTORY = typer.Option(
    None, "--trajectory", help="target trajectory CSV (errors are reported against it)"
)
CLOSED = typer.Option(
    False, "--closed-loop", help="run the schedule QP as feedback on simulated tracker measurements"
)
CL_RATE = typer.Option(
    None, "--rate", help="closed-loop control rate (default: the schedule's row rate, else 50 Hz)"
)
PATIENT = typer.Option(
    None,
    "--patient-motion",
    help="closed loop: trajectory CSV of the head's own motion, unknown to the controller",
)
GAIN_SD = typer.Option(
    0.0, "--gain-error-sd", help="closed loop: std of random per-IAB force-gain errors (seeded)"
)
DAMP_ERR = typer.Option(0.0, "--damping-error", help="closed loop: relative error of the damping")
FRIC_ERR = typer.Option(0.0, "--friction-error", help="closed loop: relative error of friction")
HYST = typer.Option("0 kPa", "--hysteresis", help="closed loop: bladder pressure hysteresis width")
CONTROLLER = typer.Option(
    "qp", "--controller", help="closed loop: qp (per-step QP) or mpc (MPC over the line's delay)"
)
FIRST_ORDER = typer.Option(
    False, "--first-order-valves", help="no tubing and no gas: the valves' first-order lag only"
)
TR_RATE = typer.Option("30 Hz", "--tracker-rate", help="tracker sample rate")
TR_LAT = typer.Option("30 ms", "--tracker-latency", help="delay from sample to controller")
TR_NOISE = typer.Option("0.1 mm", "--tracker-noise", help="translation noise (std per axis)")
TR_ANG = typer.Option("0.05 deg", "--tracker-angle-noise", help="rotation noise (std per axis)")
SEED = typer.Option(0, "--seed", help="tracker noise seed")
GAIN = typer.Option(
    None,
    "--feedback-gain",
    help="closed loop: gain (0, 1] of the pose-offset estimate (default 4.5 / tracker rate in Hz)",
)
MODEL_ERR = typer.Option(
    0.0,
    "--model-error",
    help="closed loop: the simulated IABs push (1 + this) times what the model believes",
)
LEAD = typer.Option(
    "0 s",
    "--lead-in",
    help="closed loop: settle this long on the first target before the trajectory",
)
DAMPING = typer.Option(0.3, "--damping-ratio", help="damping ratio of the slowest head mode")
TOL_MM = typer.Option(0.5, "--tolerance-mm", help="tolerance of the 'fraction within' figure")
TOL_DEG = typer.Option(0.5, "--tolerance-deg", help="tolerance of the 'fraction within' figure")


def positive(value: float | None, option: str, what: str, upper: float | None = None) -> float:
    """``value`` if finite, > 0 and <= ``upper``; else an InputError naming ``option``."""
    if (
        value is None
        or not math.isfinite(value)
        or value <= 0
        or (upper is not None and value > upper)
    ):
        rng = f"in (0, {upper:g}]" if upper is not None else "> 0"
        raise InputError(f"must be {what} {rng} (got {value!r})", key=option)
    return float(value)


def nonneg(value: float | None, option: str) -> float:
    """``value`` if finite and >= 0; else an InputError naming ``option``."""
    if value is None or not math.isfinite(value) or value < 0:
        raise InputError(f"must be >= 0 (got {value!r})", key=option)
    return float(value)


def rate_hz(text: str, option: str = "--rate") -> float:
    return positive(option_quantity(text, "frequency", option), option, "a rate", 10000.0)


def quantity(text: str, kind: str, option: str) -> float:
    return nonneg(option_quantity(text, kind, option), option)


def check_simulate(opts: dict) -> None:
    """The option checks of ``iab simulate`` that need no file (``opts``: its arguments)."""
    damping, gain, error = opts["damping_ratio"], opts["feedback_gain"], opts["model_error"]
    if not 0.0 <= damping <= 10.0:
        raise InputError(f"must be in [0, 10] (got {damping:g})", key="--damping-ratio")
    if gain is not None and not 0.0 < gain <= 1.0:
        raise InputError(f"must be in (0, 1] (got {gain:g})", key="--feedback-gain")
    if not -0.9 <= error <= 2.0:
        raise InputError(f"must be in [-0.9, 2] (got {error:g})", key="--model-error")
    if not opts["closed_loop"]:
        for given, opt, why in (
            (opts["rate"] is not None, "--rate", "an open-loop replay runs at the schedule's rows"),
            (error != 0.0, "--model-error", "an open-loop replay has no model to be wrong"),
            (opts["gain_error_sd"] != 0.0, "--gain-error-sd", "an open-loop replay has no model"),
            (opts["patient_motion"] is not None, "--patient-motion", "nothing would react"),
        ):
            if given:
                raise InputError(f"only with --closed-loop ({why})", key=opt)
    for val, opt in (
        (opts["tolerance_mm"], "--tolerance-mm"),
        (opts["tolerance_deg"], "--tolerance-deg"),
    ):
        positive(val, opt, "a tolerance")
    if opts["controller"] not in ("qp", "mpc"):
        raise InputError(f"must be qp or mpc (got {opts['controller']!r})", key="--controller")
    if not opts["closed_loop"] and opts["schedule_file"] is None:
        raise InputError(
            "missing SCHEDULE (expected a schedule CSV, or --closed-loop with --trajectory)",
            key="SCHEDULE",
        )
    if opts["closed_loop"] and opts["trajectory"] is None and opts["patient_motion"] is None:
        raise InputError(
            "--closed-loop needs --trajectory (the target the controller tracks) or "
            "--patient-motion (the motion it must hold the head against)",
            key="--trajectory",
        )
    for key, lo, hi in (
        ("gain_error_sd", 0.0, 0.5),
        ("damping_error", -0.9, 0.9),
        ("friction_error", -0.9, 0.9),
    ):
        if not lo <= opts[key] <= hi:
            raise InputError(
                f"must be in [{lo:g}, {hi:g}] (got {opts[key]:g})",
                key="--" + key.replace("_", "-"),
            )


def pneumatics(loaded, first_order: bool):
    """The layout's pneumatic chain (its section or the defaults), or the first-order plant."""
    from ..control.pneumatics import PneumaticParameters
    from ..layout.pneumatics import pneumatic_parameters

    if first_order:
        return PneumaticParameters.first_order()
    return pneumatic_parameters(getattr(loaded.layout, "pneumatics", None))


def schedule_table(sched, ids):
    """``(t_s, pressures (N, n))`` of a read schedule with its columns in the order ``ids``
    (None without a schedule)."""
    if sched is None:
        return None
    return sched.t_s, sched.pressures_pa[:, [sched.ids.index(i) for i in ids]]


def closed_loop_settings(sched, opts: dict):
    """Closed-loop settings from the options (the control rate defaults to the schedule's)."""
    import numpy as np

    from ..control.closed_loop import TrackerModel
    from ..control.runs import ClosedLoopSettings

    if opts["rate"] is not None:
        control_hz = rate_hz(opts["rate"])
    elif sched is not None and sched.t_s.size > 1:
        control_hz = 1.0 / float(np.median(np.diff(sched.t_s)))
    else:
        control_hz = 50.0
    tracker = TrackerModel(
        rate_hz=rate_hz(opts["tracker_rate"], "--tracker-rate"),
        latency_s=quantity(opts["tracker_latency"], "time", "--tracker-latency"),
        noise_m=quantity(opts["tracker_noise"], "length", "--tracker-noise"),
        noise_rad=quantity(opts["tracker_angle_noise"], "angle", "--tracker-angle-noise"),
        seed=int(opts["seed"]),
    )
    lead_s = quantity(opts["lead_in"], "time", "--lead-in")
    motion = None
    if opts["patient_motion"] is not None:
        from ..layout.trajectory import load_trajectory

        pm = load_trajectory(opts["patient_motion"])
        motion = (pm.t_s, pm.pose)
    return ClosedLoopSettings(
        control_hz,
        tracker,
        opts["feedback_gain"],
        opts["model_error"],
        lead_s,
        gain_error_sd=opts["gain_error_sd"],
        damping_error=opts["damping_error"],
        friction_error=opts["friction_error"],
        hysteresis_pa=quantity(opts["hysteresis"], "pressure", "--hysteresis"),
        patient_motion=motion,
        model_seed=int(opts["seed"]),
        controller=opts["controller"],
    )


def controllable(loaded, call):
    """Run ``call()``; a layout that holds no head becomes an input error at its ``iabs`` key."""
    from ..control.plant import PlantError

    try:
        return call()
    except PlantError as exc:
        raise InputError(
            f"cannot control this layout: {exc}",
            file=str(loaded.path),
            line=loaded.line_of("iabs") if hasattr(loaded, "line_of") else None,
            key="iabs",
        ) from None


def execute(loaded, label: str, quiet: bool, fail: str, call, trajectory_path=None):
    """``call(progress)`` under a progress bar; a layout that holds no head is an input error at
    its ``iabs`` key, a target that misses the simulated times one at the trajectory's ``t_s``,
    a solver or integration failure a runtime fault ``"<fail> failed: ..."``."""
    import sys

    from ..control.runs import NoOverlapError
    from .progress import ProgressDisplay

    columns = ("{task.description}", "bar", "remaining")
    enabled = sys.stderr.isatty() and not quiet
    with ProgressDisplay(columns, enabled=enabled, transient=True) as display:
        display.update(label, 0.0, 1.0)

        def bar(done: float, total: float) -> None:
            if total:
                display.update(label, float(done) / float(total), 1.0)

        try:
            return controllable(loaded, lambda: call(bar))
        except NoOverlapError as exc:
            raise InputError(str(exc), file=str(trajectory_path), key="t_s") from None
        except InputError:
            raise
        except (RuntimeError, ValueError) as exc:
            raise RuntimeFault(f"{fail} failed: {exc}") from None


def emit(run, plot: Path | None, json_out: bool, figure) -> None:
    """Write the plot (``figure()``), then print the record (``--json``) or the text report."""
    from ._app import print_json

    record = run.as_record()
    if plot is not None:
        from ..fileio import atomic_write_bytes
        from ..report.control_plots import png_bytes

        atomic_write_bytes(plot, png_bytes(figure()))
        record["plot"] = str(plot)
    if json_out:
        print_json(record)
        return
    typer.echo("\n".join(run.summary_lines() + ([f"  plot: {plot}"] if plot is not None else [])))


def schedule_options(rate: str, position_tolerance: str, angle_tolerance: str):
    """The schedule QP options of ``iab schedule``."""
    from ..control.schedule_qp import ScheduleOptions

    tol_m = positive(
        option_quantity(position_tolerance, "length", "--position-tolerance"),
        "--position-tolerance",
        "a length",
    )
    tol_rad = positive(
        option_quantity(angle_tolerance, "angle", "--angle-tolerance"),
        "--angle-tolerance",
        "an angle",
    )
    return ScheduleOptions(rate_hz=rate_hz(rate), report_position_m=tol_m, report_angle_rad=tol_rad)
