"""Workflows of the ``schedule`` and ``simulate`` commands: one call each, frozen results.

:func:`plan_schedule_file` plans the pressure schedule of a loaded mechanism along a loaded
trajectory; :func:`simulate_run` predicts the head's motion open loop (a schedule replayed) or in
closed loop (the controller fed by a simulated tracker). Both take loaded objects and options
(no file I/O here) and return a frozen result whose :meth:`as_record` is the JSON record the CLI
prints and whose :meth:`summary_lines` is its text. Provenance (layout name, file, hash,
trajectory and schedule paths) is passed in as plain strings and copied into the record.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from ..errors import IabError
from ..mechanism import Mechanism
from .closed_loop import ClosedLoopResult, PressureGate, TrackerModel
from .plant import ContactPlant, PlantError, build_plant
from .pneumatics import PneumaticParameters
from .schedule_qp import ScheduleOptions, ScheduleResult, limit_names, plan_schedule
from .simulate import SimulationResult, TrackingMetrics

__all__ = [
    "ClosedLoopSettings",
    "NoOverlapError",
    "ScheduleRun",
    "SimulationMode",
    "SimulationRun",
    "iab_ids",
    "plan_schedule_file",
    "simulate_run",
    "skin_limit_pa",
]


class SimulationMode(StrEnum):
    """How ``simulate`` drives the head."""

    OPEN_LOOP = "open-loop"
    CLOSED_LOOP = "closed-loop"

    @property
    def label(self) -> str:
        """``open loop`` / ``closed loop``: the progress bar's label."""
        return str(self).replace("-", " ")

    @property
    def task(self) -> str:
        """What a failure message names: ``simulation`` / ``closed-loop simulation``."""
        return "closed-loop simulation" if self is SimulationMode.CLOSED_LOOP else "simulation"


#: Default correction rate κ·f_tracker of the disturbance estimate [1/s] (κ = 0.15 on a 30 Hz
#: tracker, the former default; on a 15 Hz tracker κ = 0.3 keeps the same time constant, and
#: bench_patient_motion measured it better than 0.15 and 0.5 there).
CORRECTION_RATE_PER_S = 4.5


def iab_ids(mechanism: Mechanism) -> tuple[str, ...]:
    """Ids of the pressure-driven contacts (the IABs, the columns of a schedule), in order."""
    return tuple(i for i, a in zip(mechanism.ids, mechanism.actuated_mask, strict=True) if a)


def skin_limit_pa(mechanism: Mechanism) -> float:
    """The sustained skin-pressure limit of a layout [Pa]: its requirements' (the bundled
    defaults, :data:`~iabcli.grasp.requirements.DEFAULT_REQUIREMENTS`, without a block); the one
    source the schedule QP, the reports and the plots use (docs/requirements.md)."""
    from ..grasp.requirements import DEFAULT_REQUIREMENTS

    req = mechanism.requirements if mechanism.requirements is not None else DEFAULT_REQUIREMENTS
    return float(req.skin_pressure_max_pa)


def skin_pressure_record(plant: ContactPlant, pressures_pa, normal_force_n) -> dict:
    """Peak skin pressure per contact [kPa] over a history ((N, n) each) and the layout's limit.

    ``within_limit`` compares the peak with the limit itself (a hold harsher than the limit is
    reported as above it, although the schedule keeps such a contact at its hold)."""
    from ..grasp.skin import skin_pressure_pa

    skin = skin_pressure_pa(plant.mechanism, pressures_pa, normal_force_n)
    peak = np.max(np.atleast_2d(skin), axis=0) / 1e3
    limit_kpa = skin_limit_pa(plant.mechanism) / 1e3
    return {
        "peak_kpa": dict(zip(plant.ids, peak.tolist(), strict=True)),
        "max_kpa": float(peak.max()),
        "limit_kpa": limit_kpa,
        "within_limit": bool(peak.max() <= limit_kpa * (1 + 1e-9)),
    }


def skin_pressure_line(record: Mapping) -> str:
    """The text line of a :func:`skin_pressure_record` (``iab schedule`` and ``iab simulate``)."""
    return (
        f"  skin pressure: max {record['max_kpa']:.1f} kPa (limit {record['limit_kpa']:.1f} kPa)"
        + ("" if record["within_limit"] else "  ABOVE LIMIT")
    )


def with_skin_limit(options: ScheduleOptions, mechanism: Mechanism) -> ScheduleOptions:
    """``options`` with the layout's skin-pressure limit where they set none."""
    if options.skin_pressure_max_pa is not None:
        return options
    from dataclasses import replace

    return replace(options, skin_pressure_max_pa=skin_limit_pa(mechanism))


class NoOverlapError(IabError, ValueError):
    """The target trajectory and the simulated times do not overlap."""


Progress = Callable[[float, float], None]


def with_tissue(mechanism: Mechanism, params: PneumaticParameters | None) -> Mechanism:
    """The mechanism pressing through series scalp tissue when ``params`` asks for it."""
    from dataclasses import replace

    from .pneumatics import TissueCompliantActuator

    k = None if params is None else params.tissue_stiffness_n_per_m
    if not k:
        return mechanism
    acts = tuple(TissueCompliantActuator(a, float(k)) for a in mechanism.actuators)
    return replace(mechanism, actuators=acts)


def _plant(mechanism: Mechanism, damping_ratio: float = 0.3) -> ContactPlant:
    """The plant; an actuator model's domain error while building it is a PlantError."""
    try:
        return build_plant(mechanism, damping_ratio=damping_ratio)
    except PlantError:
        raise
    except ValueError as exc:  # e.g. standoffs the membrane table does not cover
        raise PlantError(str(exc)) from None


def _span_record(sp) -> dict:
    return {
        "t_start_s": sp.t_start_s,
        "t_end_s": sp.t_end_s,
        "max_error_mm": sp.max_error_mm,
        "max_error_deg": sp.max_error_deg,
        "limited_by": list(sp.limited_by),
    }


@dataclass(frozen=True)
class ScheduleRun:
    """A planned schedule with its plant and provenance (:func:`plan_schedule_file`).

    Attributes
    ----------
    plant : ContactPlant
    result : ScheduleResult
    source : provenance strings (``layout``, ``layout_file``, ``layout_sha256``, ``trajectory``,
        ``schedule``) copied into the record
    """

    plant: ContactPlant
    result: ScheduleResult
    source: Mapping[str, str | None] = field(default_factory=dict)

    @property
    def tolerance_mm(self) -> float:
        return 1e3 * self.result.options.report_position_m

    @property
    def tolerance_deg(self) -> float:
        return float(np.degrees(self.result.options.report_angle_rad))

    def schedule_columns(self) -> tuple[tuple[str, ...], np.ndarray]:
        """The schedule file's columns: the IABs' ids and commands (N, k) [Pa] (a passive
        support has no valve, so no column)."""
        act = self.plant.actuated_mask
        return iab_ids(self.plant.mechanism), self.result.commands_pa[:, act]

    def missed_rows(self) -> np.ndarray:
        """Indices of the rows whose model pose misses the target by more than the tolerance."""
        res = self.result
        return np.flatnonzero(
            (res.error_mm > self.tolerance_mm) | (res.error_deg > self.tolerance_deg)
        )

    def as_record(self) -> dict:
        """The JSON record of ``iab schedule --json`` (SI-derived units in the key names)."""
        res, plant = self.result, self.plant
        cause = np.concatenate([[0], res.limits[:-1]])
        return {
            **self.source,
            "rows": int(res.t_s.size),
            "rate_hz": res.options.rate_hz,
            "duration_s": float(res.t_s[-1] - res.t_s[0]),
            "operating_pressures_kpa": dict(
                zip(plant.ids, (plant.operating_pressures_pa / 1e3).tolist(), strict=True)
            ),
            "pressure_range_kpa": [  # the IABs' (a passive support has no pressure)
                float(res.commands_pa[:, plant.actuated_mask].min() / 1e3),
                float(res.commands_pa[:, plant.actuated_mask].max() / 1e3),
            ],
            "limits_kpa": [plant.p_min_pa / 1e3, plant.p_max_pa / 1e3],
            "model_error": {
                "max_mm": float(res.error_mm.max()),
                "max_deg": float(res.error_deg.max()),
                "p90_mm": float(np.percentile(res.error_mm, 90)),
                "p90_deg": float(np.percentile(res.error_deg, 90)),
            },
            "tolerance": {"mm": self.tolerance_mm, "deg": self.tolerance_deg},
            "reachable": not res.unreachable,
            "unreachable": [_span_record(s) for s in res.unreachable],
            "unreachable_steps": [
                {
                    "t_s": float(res.t_s[k]),
                    "error_mm": float(res.error_mm[k]),
                    "error_deg": float(res.error_deg[k]),
                    "limited_by": list(limit_names(int(cause[k]))),
                }
                for k in self.missed_rows()
            ],
            "max_contact_slack_n": float(res.slack_n.max()),
            "skin_pressure": skin_pressure_record(
                plant,
                res.model_pressures_pa,
                plant.contact_states(res.model_pose, res.model_pressures_pa).normal_n,
            ),
            "qp": {
                "median_solve_ms": 1e3 * float(np.median(res.solve_time_s)),
                "median_step_ms": 1e3 * float(np.median(res.step_time_s)),
                "max_step_ms": 1e3 * float(res.step_time_s.max()),
                "statuses": res.statuses,
            },
        }

    def summary_lines(self) -> list[str]:
        """The text report of ``iab schedule``."""
        rec, res, plant = self.as_record(), self.result, self.plant
        tol_mm, tol_deg = self.tolerance_mm, self.tolerance_deg
        n_iab = len(iab_ids(plant.mechanism))
        lo, hi = rec["pressure_range_kpa"]
        me = rec["model_error"]
        out = [
            f"wrote {rec.get('schedule')}: {rec['rows']} rows x {n_iab} IABs at "
            f"{rec['rate_hz']:g} Hz over {rec['duration_s']:g} s for layout {rec.get('layout')!r}",
            f"  pressures {lo:.2f}–{hi:.2f} kPa "
            f"(limits {plant.p_min_pa / 1e3:.4g}–{plant.p_max_pa / 1e3:.4g} kPa)",
            f"  model pose vs target: max {me['max_mm']:.3f} mm / {me['max_deg']:.3f} deg, "
            f"p90 {me['p90_mm']:.3f} mm / {me['p90_deg']:.3f} deg",
            f"  QP: median {rec['qp']['median_solve_ms']:.3f} ms solve, "
            f"{rec['qp']['median_step_ms']:.3f} ms per step",
            skin_pressure_line(rec["skin_pressure"]),
        ]
        if not res.unreachable:
            return [*out, f"  every target reached within {tol_mm:g} mm / {tol_deg:g} deg"]
        out.append(
            f"  {len(self.missed_rows())} of {res.t_s.size} rows miss their target by more than "
            f"{tol_mm:g} mm / {tol_deg:g} deg:"
        )
        for s in res.unreachable[:20]:
            why = ", ".join(s.limited_by) or "tracking/smoothness trade-off"
            out.append(
                f"    t = {s.t_start_s:.3f}–{s.t_end_s:.3f} s: up to {s.max_error_mm:.3f} mm / "
                f"{s.max_error_deg:.3f} deg off (limited by {why})"
            )
        if len(res.unreachable) > 20:
            out.append(f"    ... {len(res.unreachable) - 20} more spans (see --json)")
        return out


def plan_schedule_file(
    mechanism: Mechanism,
    t_traj,
    pose_traj,
    options: ScheduleOptions = ScheduleOptions(),
    *,
    source: Mapping[str, str | None] | None = None,
    progress: Progress | None = None,
    pneumatics: PneumaticParameters | None = None,
) -> ScheduleRun:
    """Plan the schedule of a loaded layout along a loaded trajectory (``iab schedule``).

    Parameters
    ----------
    mechanism : Mechanism
    t_traj, pose_traj : (N,), (N, 6) target trajectory [s; m, rad]
    options : ScheduleOptions (without a skin-pressure limit of its own: the layout's, see
        :func:`skin_limit_pa`)
    source : provenance strings for the record
    progress : callable(done, total), optional
    pneumatics : the layout's pneumatics (only its series tissue stiffness matters here)

    Raises
    ------
    PlantError
        The layout holds no head (no operating point, no elastic hold).
    RuntimeError, ValueError
        The solver failed or the model left the actuator model's domain.
    """
    plant = _plant(with_tissue(mechanism, pneumatics))
    opts = with_skin_limit(options, mechanism)
    res = plan_schedule(plant, t_traj, pose_traj, opts, progress=progress)
    return ScheduleRun(plant, res, dict(source or {}))


@dataclass(frozen=True)
class ClosedLoopSettings:
    """Options of a closed-loop run (:func:`simulate_run`).

    Attributes
    ----------
    rate_hz : control rate [Hz]
    tracker : TrackerModel
    feedback_gain : κ of the pose-offset estimate; None: :data:`CORRECTION_RATE_PER_S` divided
        by the tracker rate (0.15 at 30 Hz, 0.3 at 15 Hz: the same correction per second)
    model_error : the simulated IABs push (1 + this) times what the model believes
    lead_in_s : settle this long on the first target before the trajectory [s]
    gain_error_sd : standard deviation of independent per-IAB force-gain errors (seeded by
        ``model_seed``) on top of ``model_error``
    damping_error, friction_error : relative errors of the true head's damping and friction
    hysteresis_pa : bladder play of the true head [Pa]
    patient_motion : (t (M,), pose (M, 6)) the head's own motion, or None
    model_seed : seed of the per-IAB errors
    controller : "qp" (the per-step schedule QP) or "mpc" (the MPC over the pneumatic chain)
    pressure_gate : also hold the beam on the bladder pressures (PressureGate), or None
    """

    rate_hz: float = 50.0
    tracker: TrackerModel = field(default_factory=TrackerModel)
    feedback_gain: float | None = None
    model_error: float = 0.0
    lead_in_s: float = 0.0
    gain_error_sd: float = 0.0
    damping_error: float = 0.0
    friction_error: float = 0.0
    hysteresis_pa: float = 0.0
    patient_motion: tuple | None = None
    model_seed: int = 0
    controller: str = "qp"
    pressure_gate: PressureGate | None = None

    @property
    def gain(self) -> float:
        """κ in use (module docs of :mod:`iabcli.control.closed_loop`)."""
        if self.feedback_gain is not None:
            return float(self.feedback_gain)
        return float(min(1.0, CORRECTION_RATE_PER_S / self.tracker.rate_hz))

    def schedule_options(self) -> ScheduleOptions:
        """The controller's QP: at ``rate_hz``, its linearisation reused while the model moved
        less than 2 kPa / 50 µm (the measurements correct the model; 3× fewer plant calls)."""
        return ScheduleOptions(rate_hz=self.rate_hz, relinearise_pa=2e3, relinearise_m=50e-6)

    def force_factors(self, n: int) -> np.ndarray:
        """(n,) true/model force ratios: ``(1 + model_error)(1 + gain_error_sd · N(0, 1))``."""
        rng = np.random.default_rng(self.model_seed)
        per_iab = 1.0 + self.gain_error_sd * rng.standard_normal(n)
        return (1.0 + self.model_error) * np.clip(per_iab, 0.1, None)

    def true_plant(self, plant: ContactPlant) -> ContactPlant:
        """The simulated head: the model with these errors."""
        from dataclasses import replace

        from .plant import with_damping, with_force_error

        truth = with_force_error(plant, self.force_factors(plant.n))
        if self.friction_error:
            mech = replace(truth.mechanism, friction=plant.friction * (1 + self.friction_error))
            truth = replace(truth, mechanism=mech)
        if self.damping_error:
            truth = with_damping(truth, plant.damping_ratio * (1 + self.damping_error))
        return truth


@dataclass(frozen=True)
class SimulationRun:
    """A simulated run (:func:`simulate_run`).

    Attributes
    ----------
    mode : SimulationMode
    plant : ContactPlant (the controller's model)
    simulation : SimulationResult (the true head)
    metrics : TrackingMetrics or None (no trajectory)
    target : (t (M,), pose (M, 6)) or None
    closed_loop : ClosedLoopResult or None
    settings : ClosedLoopSettings or None
    damping_ratio, tolerance_mm, tolerance_deg
    source : provenance strings
    pneumatics : PneumaticParameters of the true head
    cpu_s : CPU time of the simulation [s]
    """

    mode: SimulationMode
    plant: ContactPlant
    simulation: SimulationResult
    metrics: TrackingMetrics | None
    target: tuple | None
    closed_loop: ClosedLoopResult | None
    settings: ClosedLoopSettings | None
    damping_ratio: float
    tolerance_mm: float
    tolerance_deg: float
    source: Mapping[str, str | None] = field(default_factory=dict)
    pneumatics: PneumaticParameters = field(default_factory=PneumaticParameters)
    cpu_s: float = 0.0

    def tracking_record(self) -> dict | None:
        """Tracking metrics; in closed loop with the beam gate's figures added."""
        if self.metrics is None:
            return None
        rec = self.metrics.as_dict()
        cl = self.closed_loop
        if cl is not None and cl.beam_on is not None and self.target is not None:
            from .simulate import tracking_errors

            sim = self.simulation
            tt, tp = self.target
            inside = (sim.t_s >= tt[0] - 1e-9) & (sim.t_s <= tt[-1] + 1e-9)
            e_mm, e_deg = tracking_errors(sim.t_s[inside], sim.pose[inside], tt, tp)
            on = cl.beam_on[inside]
            ok = (e_mm <= self.tolerance_mm) & (e_deg <= self.tolerance_deg)
            rec["beam_hold_fraction"] = float(1.0 - on.mean())
            rec["beam_on_fraction_within"] = float(ok[on].mean()) if on.any() else None
            rec["beam_on_max_error_mm"] = float(e_mm[on].max()) if on.any() else None
            rec["beam_on_max_error_deg"] = float(e_deg[on].max()) if on.any() else None
        return rec

    def as_record(self) -> dict:
        """The JSON record of ``iab simulate --json``."""
        plant, sim = self.plant, self.simulation
        rec: dict = {
            **self.source,
            "mode": str(self.mode),
            "natural_frequencies_hz": plant.natural_frequencies_hz().tolist(),
            "damping_ratio": self.damping_ratio,
            "time_constant_s": plant.time_constant_s,
        }
        if self.closed_loop is not None and self.settings is not None:
            cl, st, tr = self.closed_loop, self.settings, self.settings.tracker
            rec["closed_loop"] = {
                "control_rate_hz": st.rate_hz,
                "tracker_rate_hz": tr.rate_hz,
                "tracker_latency_s": tr.latency_s,
                "tracker_noise_mm": 1e3 * tr.noise_m,
                "tracker_noise_deg": float(np.degrees(tr.noise_rad)),
                "seed": tr.seed,
                "feedback_gain": st.gain,
                "model_error": st.model_error,
                "lead_in_s": st.lead_in_s,
                "median_step_ms": 1e3 * float(np.median(cl.step_time_s)),
                "limited_by": list(cl.limited_by()),
                "gain_error_sd": st.gain_error_sd,
                "force_factors": st.force_factors(plant.n).tolist(),
                "damping_error": st.damping_error,
                "friction_error": st.friction_error,
                "hysteresis_kpa": st.hysteresis_pa / 1e3,
                "patient_motion": st.patient_motion is not None,
                "integrator": cl.integrator,
                "controller": str(st.controller),
            }
            if st.pressure_gate is not None and cl.pressure_alarm_t_s is not None:
                rec["closed_loop"]["pressure_gate_kpa"] = st.pressure_gate.threshold_pa / 1e3
                rec["closed_loop"]["pressure_alarm_steps"] = int(cl.pressure_alarm_t_s.size)
        pn = self.pneumatics
        from .coupled import coupled_modes_hz

        rec["coupled_modes_hz"] = coupled_modes_hz(plant, pn)[:12].tolist()
        rec["pneumatics"] = {
            "line_length_m": pn.line_length_m,
            "line_bore_m": pn.line_bore_m,
            "supply_kpa": pn.supply_pa / 1e3,
            "regulator_flow_l_min": pn.regulator_flow_m3_s * 60e3,
            "polytropic_index": pn.polytropic_index,
            "gas_stiffness": pn.gas_stiffness,
            "line_segments": pn.segments,
            "tissue_stiffness_n_per_m": pn.tissue_stiffness_n_per_m,
        }
        rec["cpu_s"] = self.cpu_s
        rec["realtime_factor"] = (
            float(sim.t_s[-1] - sim.t_s[0]) / self.cpu_s if self.cpu_s > 0 else None
        )
        pose = sim.pose
        rec.update(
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
                    float(sim.pressures_pa[:, plant.actuated_mask].min() / 1e3),
                    float(sim.pressures_pa[:, plant.actuated_mask].max() / 1e3),
                ],
                "skin_pressure": skin_pressure_record(plant, sim.pressures_pa, sim.normal_force_n),
                "tracking": self.tracking_record(),
            }
        )
        return rec

    def summary_lines(self) -> list[str]:
        """The text report of ``iab simulate``."""
        rec = self.as_record()
        closed = self.mode is SimulationMode.CLOSED_LOOP
        what = "closed loop" if closed else f"schedule {rec.get('schedule')}"
        f_hz = rec["natural_frequencies_hz"]
        lo, hi = rec["pressure_range_kpa"]
        c_hz = rec["coupled_modes_hz"] or [float("nan")]
        out = [
            f"simulated {rec['duration_s']:g} s of {what} on layout {rec.get('layout')!r} "
            f"(head modes {min(f_hz):.1f}–{max(f_hz):.1f} Hz at held pressures, lowest "
            f"{min(c_hz):.1f} Hz with the pneumatic chain; damping ratio {self.damping_ratio:g})",
            f"  peak motion {rec['peak_translation_mm']:.3f} mm / "
            f"{rec['peak_rotation_deg']:.3f} deg; pressures {lo:.2f}–{hi:.2f} kPa",
            f"  contacts: min normal force {rec['min_normal_force_n']:.2f} N, max cone "
            f"utilisation {rec['max_cone_utilisation']:.2f}"
            + ("  CONTACT LOST" if rec["contact_lost"] else ""),
        ]
        m = self.metrics
        if m is not None:
            out += [
                f"  tracking error: max {m.max_error_mm:.3f} mm / {m.max_error_deg:.3f} deg, "
                f"p90 {m.p90_error_mm:.3f} mm / {m.p90_error_deg:.3f} deg",
                f"  within {self.tolerance_mm:g} mm and {self.tolerance_deg:g} deg: "
                f"{100 * m.fraction_within:.1f}% of the time "
                f"({100 * m.fraction_within_mm:.1f}% / {100 * m.fraction_within_deg:.1f}%)",
            ]
        tr = rec["tracking"]
        if tr is not None and "beam_hold_fraction" in tr:
            within = tr["beam_on_fraction_within"]
            alarms = rec.get("closed_loop", {}).get("pressure_alarm_steps")
            out.append(
                f"  beam gate: held {100 * tr['beam_hold_fraction']:.1f}% of the time"
                + ("" if alarms is None else f" (pressure alarm at {alarms} step(s))")
                + "; beam on "
                + ("never" if within is None else f"{100 * within:.1f}% within tolerance")
            )
        out.append(skin_pressure_line(rec["skin_pressure"]))
        if closed:
            c = rec["closed_loop"]
            out.append(
                f"  closed loop at {c['control_rate_hz']:g} Hz on a {c['tracker_rate_hz']:g} Hz "
                f"tracker ({1e3 * c['tracker_latency_s']:g} ms latency, noise "
                f"{c['tracker_noise_mm']:g} mm / {c['tracker_noise_deg']:g} deg), median "
                f"controller step {c['median_step_ms']:.3f} ms"
            )
        return out


def simulate_run(
    mechanism: Mechanism,
    mode: SimulationMode,
    *,
    schedule: tuple | None = None,
    target: tuple | None = None,
    settings: ClosedLoopSettings | None = None,
    damping_ratio: float = 0.3,
    tolerance_mm: float = 0.5,
    tolerance_deg: float = 0.5,
    pneumatics: PneumaticParameters | None = None,
    source: Mapping[str, str | None] | None = None,
    progress: Progress | None = None,
) -> SimulationRun:
    """Simulate the head of a loaded layout (``iab simulate``).

    Parameters
    ----------
    mechanism : Mechanism
    mode : SimulationMode
    schedule : (t (N,) [s], pressures (N, n) [Pa] in the mechanism's contact order, or (N, k)
        for its k IABs only, :func:`iab_ids`: passive supports take no input), open loop
    target : (t (M,) [s], pose (M, 6) [m, rad]), required in closed loop
    settings : ClosedLoopSettings, closed loop
    damping_ratio : ζ of the slowest head mode
    pneumatics : the true head's pneumatic chain (default: :class:`PneumaticParameters`'s)
    tolerance_mm, tolerance_deg : tolerances of the "fraction within" figures
    source : provenance strings for the record
    progress : callable(done, total), optional

    Raises
    ------
    PlantError
        The layout holds no head.
    NoOverlapError
        The target does not overlap the simulated times (open loop).
    RuntimeError, ValueError
        The integration or a controller step failed.
    """
    import time

    from .coupled import simulate_commands
    from .simulate import tracking_metrics

    pneu = PneumaticParameters() if pneumatics is None else pneumatics
    plant = _plant(with_tissue(mechanism, pneu), damping_ratio)
    cl = None
    from threadpoolctl import threadpool_limits  # (a dependency: pyproject.toml)

    # BLAS threads only spin on the simulator's small (6 to 100) matrices: one thread
    with threadpool_limits(1):
        cpu0 = time.process_time()
        if mode is SimulationMode.CLOSED_LOOP:
            from .closed_loop import Controller, simulate_closed_loop

            if settings is None or (target is None and settings.patient_motion is None):
                raise ValueError("closed loop needs a target trajectory or patient motion")
            if target is None:  # hold the operating point's pose while the patient moves
                assert settings.patient_motion is not None
                t_pm = np.asarray(settings.patient_motion[0], dtype=float)
                target = (np.array([t_pm[0], t_pm[-1]]), np.zeros((2, 6)))
            cl = simulate_closed_loop(
                plant,
                target[0],
                target[1],
                with_skin_limit(settings.schedule_options(), mechanism),
                settings.tracker,
                settings.gain,
                true_plant=settings.true_plant(plant),
                progress=progress,
                lead_in_s=settings.lead_in_s,
                pneumatics=pneu,
                patient_motion=settings.patient_motion,
                hysteresis_pa=settings.hysteresis_pa,
                gate_mm=tolerance_mm,
                gate_deg=tolerance_deg,
                controller=Controller(settings.controller),
                pressure_gate=settings.pressure_gate,
            )
            sim = cl.simulation
        else:
            if schedule is None:
                raise ValueError("open loop needs a schedule")
            commands = np.asarray(schedule[1], dtype=float)
            act = plant.actuated_mask
            if commands.shape[-1] == int(act.sum()) < plant.n:  # IAB columns only: supports idle
                full = np.tile(plant.operating_pressures_pa, (commands.shape[0], 1))
                full[:, act] = commands
                commands = full
            sim = simulate_commands(plant, schedule[0], commands, pneu, progress=progress)
        cpu = time.process_time() - cpu0
    metrics = None
    if target is not None:
        t_traj, pose_traj = np.asarray(target[0], float), np.asarray(target[1], float)
        inside = (sim.t_s >= t_traj[0] - 1e-9) & (sim.t_s <= t_traj[-1] + 1e-9)
        if not np.any(inside):
            raise NoOverlapError(
                f"trajectory covers {t_traj[0]:g}–{t_traj[-1]:g} s but the schedule "
                f"{sim.t_s[0]:g}–{sim.t_s[-1]:g} s (expected overlapping times)"
            )
        metrics = tracking_metrics(
            sim.t_s[inside], sim.pose[inside], t_traj, pose_traj, tolerance_mm, tolerance_deg
        )
    return SimulationRun(
        mode,
        plant,
        sim,
        metrics,
        target,
        cl,
        settings,
        float(damping_ratio),
        float(tolerance_mm),
        float(tolerance_deg),
        dict(source or {}),
        pneu,
        float(cpu),
    )
