"""Closed loop against the patient's own motion: the issue's table.

For paper-8iab with the defaults (5 m line, 4 mm bore; 15 Hz tracker, 150 ms latency, 0.1 mm / 0.05
deg noise; ±20 % per-IAB force-gain errors, seed 0; 50 Hz control; 2 s lead-in to settle the gain
errors; feedback gain 0.3 = 4.5/s at 15 Hz), on each bundled patient-motion file
(mechanisms/patient-motion/): the fraction of beam-on time within 0.5 mm / 0.5 deg and within 0.4
mm / 0.2 deg (the beam gated on the delivered measurements at the same tolerance), the beam-hold
fraction, and the largest error (all of the time, and while the beam is on at each tolerance), for
the per-step QP and for the MPC over the chain's delay as ``iab simulate`` runs them (the layout's
skin-pressure limit caps the commands; paper-8iab's hold already exceeds it, so no IAB may press
harder than at the hold) and the QP without that cap ("nocap"), each with the beam gated on the
tracker alone and ("+P") also on the bladder pressures
(:class:`~iabcli.control.closed_loop.PressureGate`, 1.5 kPa; the gate does not act on the loop, so
both come from one run; "P res": its largest residual over the file; "skin": the share of control
steps the skin cap bound). Baseline in the same run: the
same head with the pressures held at the operating point (feedback off), gated the same way.

Run:  python benchmarks/bench_patient_motion.py [--files cough swallow ...]  (drift: 20 min)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from bench_schedule import REPO, paper_mechanism  # noqa: E402

TOLERANCES = ((0.5, 0.5), (0.4, 0.2))


def _figures(cl, t_hold, pose_hold, tol_mm, tol_deg, pressure: bool):
    from iabcli.control.closed_loop import beam_gate
    from iabcli.control.simulate import tracking_errors

    sim = cl.simulation
    inside = (sim.t_s >= t_hold[0] - 1e-9) & (sim.t_s <= t_hold[-1] + 1e-9)
    on = beam_gate(
        cl.measurement_t_s,
        cl.measurements,
        cl.tracker.latency_s,
        t_hold,
        pose_hold,
        sim.t_s,
        tol_mm,
        tol_deg,
        cl.pressure_alarm_t_s if pressure else None,
    )[inside]
    e_mm, e_deg = tracking_errors(sim.t_s[inside], sim.pose[inside], t_hold, pose_hold)
    ok = (e_mm <= tol_mm) & (e_deg <= tol_deg)
    within = float(ok[on].mean()) if on.any() else float("nan")
    on_max = float(e_mm[on].max()) if on.any() else float("nan")
    return within, float(1 - on.mean()), float(e_mm.max()), float(e_deg.max()), on_max


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", nargs="*", default=["drift", "breathing", "swallow", "cough"])
    args = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits

    from iabcli.control.closed_loop import PressureGate, TrackerModel, simulate_closed_loop
    from iabcli.control.plant import build_plant
    from iabcli.control.pneumatics import PneumaticParameters
    from iabcli.control.runs import ClosedLoopSettings, with_skin_limit
    from iabcli.control.schedule_qp import LIMIT_SKIN
    from iabcli.layout.trajectory import load_trajectory

    mech, what = paper_mechanism()
    plant = build_plant(mech)
    tracker = TrackerModel(rate_hz=15.0, latency_s=0.150)
    settings = ClosedLoopSettings(rate_hz=50.0, tracker=tracker, gain_error_sd=0.2, lead_in_s=2.0)
    truth = settings.true_plant(plant)
    # the QP as iab simulate runs it: the layout's skin-pressure limit caps every command
    capped = with_skin_limit(settings.schedule_options(), mech)
    print(
        f"layout: {what}; 5 m / 4 mm lines; tracker 15 Hz, 150 ms; gain factors "
        + " ".join(f"{f:.2f}" for f in settings.force_factors(plant.n))
    )
    header = (
        f"{'file':<10} {'controller':<11} {'on&<=0.5/0.5':>12} {'hold':>6} {'on&<=0.4/0.2':>12} "
        f"{'hold':>6} {'max mm':>7} {'max deg':>7} {'on max .5':>9} {'on max .4':>9} {'P res kPa':>9} {'skin':>6} {'CPU s':>6}"
    )
    print(header)
    for name in args.files:
        motion = load_trajectory(REPO / "mechanisms" / "patient-motion" / f"{name}.csv")
        t_hold = np.array([motion.t_s[0], motion.t_s[-1]])
        pose_hold = np.zeros((2, 6))
        for label, gain, kind, opts in (
            ("QP", settings.gain, "qp", capped),
            ("MPC", settings.gain, "mpc", capped),
            ("held P", 1e-9, "qp", capped),
            ("QP nocap", settings.gain, "qp", settings.schedule_options()),
        ):
            t0 = time.process_time()
            with threadpool_limits(1):
                cl = simulate_closed_loop(
                    plant,
                    t_hold,
                    pose_hold,
                    opts,
                    tracker,
                    gain,
                    true_plant=truth,
                    lead_in_s=settings.lead_in_s,
                    pneumatics=PneumaticParameters(),
                    patient_motion=(motion.t_s, motion.pose),
                    controller=kind,
                    pressure_gate=PressureGate(),
                )
            cpu = time.process_time() - t0
            # the pressure gate's largest residual over the file's span [kPa], and the share of
            # steps whose commands the skin-pressure cap bound
            steps = cl.command_t_s >= t_hold[0] - 1e-9
            resid = float(cl.pressure_residual_pa[steps].max()) / 1e3
            skin = float(np.mean(cl.limits[steps] & LIMIT_SKIN > 0))
            # the gate does not act on the loop: both policies from the same run
            for gate, pressure in (("", False), ("+P", True)):
                a = _figures(cl, t_hold, pose_hold, *TOLERANCES[0], pressure)
                b = _figures(cl, t_hold, pose_hold, *TOLERANCES[1], pressure)
                print(
                    f"{name:<10} {label + gate:<11} {100 * a[0]:11.2f}% {100 * a[1]:5.1f}% "
                    f"{100 * b[0]:11.2f}% {100 * b[1]:5.1f}% {a[2]:7.3f} {a[3]:7.3f} "
                    f"{a[4]:9.3f} {b[4]:9.3f} {resid:9.2f} {100 * skin:5.0f}% {cpu:6.1f}"
                )


if __name__ == "__main__":
    main()
