"""Control core: the head-on-IABs plant, per-step schedule QP, the pneumatic chain, time-domain
simulation (the coupled head, exponential integrator) and the closed loop with a simulated
tracker, disturbance observer and beam gate (docs/control.md; docs/pneumatics.md;
docs/model/dynamics.md); the workflows of ``iab schedule`` and ``iab simulate`` (runs.py).

Pure numeric: numpy / scipy / osqp / cvxpy; SI units; no file or terminal I/O.
"""

from .closed_loop import (
    ClosedLoopResult,
    Integrator,
    PressureGate,
    TrackerModel,
    beam_gate,
    simulate_closed_loop,
)
from .coupled import CoupledHead, LinearChain, bladder_gas, patient_wrench, simulate_commands
from .plant import (
    ContactPlant,
    ControlFault,
    PlantError,
    build_plant,
    disc_modal_mass_kg,
    sphere_shell_modal_mass_kg,
    with_damping,
    with_force_error,
)
from .pneumatics import PneumaticLine, PneumaticParameters, trapped_gas_stiffness_n_per_m
from .runs import (
    ClosedLoopSettings,
    ScheduleRun,
    SimulationMode,
    SimulationRun,
    plan_schedule_file,
    simulate_run,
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
    "ClosedLoopSettings",
    "ContactPlant",
    "ControlFault",
    "CoupledHead",
    "HeadDynamics",
    "Integrator",
    "LinearChain",
    "PlantError",
    "PneumaticLine",
    "PneumaticParameters",
    "PressureGate",
    "PressureHistory",
    "ScheduleController",
    "ScheduleOptions",
    "ScheduleResult",
    "ScheduleRun",
    "SimulationMode",
    "SimulationResult",
    "SimulationRun",
    "StepResult",
    "TrackerModel",
    "TrackingMetrics",
    "UnreachableSpan",
    "beam_gate",
    "bladder_gas",
    "build_plant",
    "disc_modal_mass_kg",
    "patient_wrench",
    "plan_schedule",
    "plan_schedule_file",
    "pose_error",
    "simulate_closed_loop",
    "simulate_commands",
    "simulate_run",
    "simulate_schedule",
    "solve_step_cvxpy",
    "sphere_shell_modal_mass_kg",
    "tracking_errors",
    "tracking_metrics",
    "trapped_gas_stiffness_n_per_m",
    "with_damping",
    "with_force_error",
]
