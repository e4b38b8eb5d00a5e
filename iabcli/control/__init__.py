"""Control core: the head-on-IABs plant, per-step schedule QP, the pneumatic chain, time-domain
simulation (the coupled head, exponential integrator) and the closed loop with a simulated
tracker, disturbance observer and beam gate (docs/control.md; docs/pneumatics.md;
docs/model/dynamics.md); the workflows of ``iab schedule`` and ``iab simulate`` (runs.py).

Pure numeric: numpy / scipy / osqp / cvxpy; SI units; no file or terminal I/O.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

# Exports are loaded on first use (PEP 562): `import iabcli.control.pneumatics` (the layout
# reader's defaults) then costs that module alone, not the whole control core and cvxpy.
_EXPORTS = {
    "ClosedLoopResult": "closed_loop",
    "ClosedLoopSettings": "runs",
    "ContactPlant": "plant",
    "ControlFault": "plant",
    "CoupledHead": "coupled",
    "HeadDynamics": "simulate",
    "Integrator": "closed_loop",
    "LinearChain": "coupled",
    "PlantError": "plant",
    "PneumaticLine": "pneumatics",
    "PneumaticParameters": "pneumatics",
    "PressureGate": "closed_loop",
    "PressureHistory": "simulate",
    "ScheduleController": "schedule_qp",
    "ScheduleOptions": "schedule_qp",
    "ScheduleResult": "schedule_qp",
    "ScheduleRun": "runs",
    "SimulationMode": "runs",
    "SimulationResult": "simulate",
    "SimulationRun": "runs",
    "StepResult": "schedule_qp",
    "TrackerModel": "closed_loop",
    "TrackingMetrics": "simulate",
    "UnreachableSpan": "schedule_qp",
    "beam_gate": "closed_loop",
    "bladder_gas": "coupled",
    "build_plant": "plant",
    "disc_modal_mass_kg": "plant",
    "patient_wrench": "coupled",
    "plan_schedule": "schedule_qp",
    "plan_schedule_file": "runs",
    "pose_error": "schedule_qp",
    "simulate_closed_loop": "closed_loop",
    "simulate_commands": "coupled",
    "simulate_run": "runs",
    "simulate_schedule": "simulate",
    "solve_step_cvxpy": "schedule_qp",
    "sphere_shell_modal_mass_kg": "plant",
    "tracking_errors": "simulate",
    "tracking_metrics": "simulate",
    "trapped_gas_stiffness_n_per_m": "pneumatics",
    "with_damping": "plant",
    "with_force_error": "plant",
}


def __getattr__(name: str) -> Any:
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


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
