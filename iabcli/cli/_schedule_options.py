"""Options and input checks shared by ``iab schedule`` and ``iab simulate`` (cli/schedule.py).

Declared once here so the command functions stay short; nothing heavy is imported at module top
(``iab --help`` stays fast).
"""

from __future__ import annotations

import math

import typer

from ..errors import InputError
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
P_GATE = typer.Option(
    "1.5 kPa",
    "--pressure-gate",
    help="closed loop: also hold the beam when a bladder pressure leaves its prediction by this "
    "(0: the tracker alone)",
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


#: Most rows (steps) a planned schedule or closed-loop run may have: a trajectory of a few rows
#: spanning a day must not make ``iab schedule`` plan a hundred million QPs. It matches what the
#: schedule reader takes (a 1,000,000-row schedule is about 30 MB).
MAX_STEPS = 1_000_000


def check_steps(
    t_s, rate: float, file: object, lead_s: float = 0.0, option: str = "--rate"
) -> None:
    """Refuse a run of more than :data:`MAX_STEPS` rows: ``t_s`` (a trajectory's times, s)
    spanned at ``rate`` Hz after ``lead_s`` s; the error names the trajectory's ``t_s``."""
    span = float(t_s[-1] - t_s[0]) + lead_s
    steps = span * rate
    if steps > MAX_STEPS:
        raise InputError(
            f"too long a run (got {span:g} s at {rate:g} Hz = {steps:,.0f} rows, expected at "
            f"most {MAX_STEPS:,}; shorten the trajectory or lower {option})",
            file=str(file),
            key="t_s",
        )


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


# What the two commands do with the parsed options (the settings, the run, the output); kept
# apart so each module stays short, and named here so cli/schedule.py needs one import.
from ._schedule_run import (  # noqa: E402, F401 - re-exported, after the checks it uses
    closed_loop_settings,
    controllable,
    emit,
    execute,
    pneumatics,
    schedule_options,
    schedule_table,
)
