"""Control core: the head-on-IABs plant, per-step schedule QP, time-domain simulation and the
closed loop with a simulated tracker (DESIGN.md "Dynamics"; docs/control.md;
docs/model/dynamics.md).

Pure numeric: numpy / scipy / osqp / cvxpy; SI units; no file or terminal I/O.
"""

from .closed_loop import ClosedLoopResult, TrackerModel, simulate_closed_loop
from .plant import (
    ContactPlant,
    PlantError,
    build_plant,
    disc_modal_mass_kg,
    sphere_shell_modal_mass_kg,
    with_damping,
    with_force_error,
)
from .schedule_qp import (
    ScheduleController,
    ScheduleOptions,
    ScheduleResult,
    StepResult,
    UnreachableSpan,
    plan_schedule,
    pose_error,
    solve_step_cvxpy,
)
from .simulate import (
    HeadDynamics,
    PressureHistory,
    SimulationResult,
    TrackingMetrics,
    simulate_schedule,
    tracking_errors,
    tracking_metrics,
)

__all__ = [
    "ClosedLoopResult",
    "ContactPlant",
    "HeadDynamics",
    "PlantError",
    "PressureHistory",
    "ScheduleController",
    "ScheduleOptions",
    "ScheduleResult",
    "SimulationResult",
    "StepResult",
    "TrackerModel",
    "TrackingMetrics",
    "UnreachableSpan",
    "build_plant",
    "disc_modal_mass_kg",
    "plan_schedule",
    "pose_error",
    "simulate_closed_loop",
    "simulate_schedule",
    "solve_step_cvxpy",
    "sphere_shell_modal_mass_kg",
    "tracking_errors",
    "tracking_metrics",
    "with_damping",
    "with_force_error",
]
