"""What ``iab schedule`` and ``iab simulate`` do with their parsed options: the pneumatic chain,
the closed-loop settings, the run under the progress display, and the output (re-exported by
:mod:`._schedule_options`, which the commands import).
"""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import InputError, RuntimeFault
from ._app import option_quantity
from ._schedule_options import check_steps, positive, quantity, rate_hz

__all__ = [
    "closed_loop_settings",
    "controllable",
    "emit",
    "execute",
    "pneumatics",
    "schedule_options",
    "schedule_table",
]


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


def closed_loop_settings(sched, opts: dict, traj=None):
    """Closed-loop settings from the options (the control rate defaults to the schedule's);
    a run longer than :data:`MAX_STEPS` control steps (``traj``, or the patient motion, plus the
    lead-in) is refused."""
    import numpy as np

    from ..control.closed_loop import PressureGate, TrackerModel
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
    gate_pa = quantity(opts["pressure_gate"], "pressure", "--pressure-gate")
    pm = None
    if opts["patient_motion"] is not None:
        from ..layout.trajectory import load_trajectory

        pm = load_trajectory(opts["patient_motion"])
    timed = traj if traj is not None else pm
    if timed is not None:
        check_steps(timed.t_s, control_hz, timed.path, lead_s)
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
        patient_motion=None if pm is None else (pm.t_s, pm.pose),
        model_seed=int(opts["seed"]),
        controller=opts["controller"],
        pressure_gate=PressureGate(threshold_pa=gate_pa) if gate_pa > 0 else None,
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
        from ..report.figures import png_bytes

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
