"""The figure for the note: how much of the time the head stays within 0.5 mm and 0.5° on the
bundled paper-8iab layout following the bundled drift-breathing trajectory, closed loop on a
simulated tracker (defaults: 30 Hz, 30 ms latency, 0.1 mm / 0.05° noise per axis, seed 0).

In the same run, the baseline: the open-loop schedule (``iab schedule``) replayed on the same
simulated head. Both are run twice: with a perfect model, and with the simulated IABs pushing
``--model-error`` (default 10 %) harder than the model believes, which is where feedback earns
its keep. The closed loop gets a 2 s lead-in on the first target (a real session starts the
correction with the loop settled); errors are measured over the trajectory's own 60 s. Printed: max / p90 errors and the fraction of time within the tolerances, and the
ratio of the closed-loop to the open-loop fraction.

Run:  python benchmarks/bench_closed_loop.py [--seconds 60] [--model-error 0.1]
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


def _line(name, m, seconds):
    return (
        f"{name:<34} max {m.max_error_mm:6.3f} mm / {m.max_error_deg:6.3f} deg   p90 "
        f"{m.p90_error_mm:6.3f} mm / {m.p90_error_deg:6.3f} deg   within 0.5 mm & 0.5 deg "
        f"{100 * m.fraction_within:6.2f}%   ({seconds:.0f} s wall)"
    )


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="trajectory length used [s]")
    ap.add_argument(
        "--model-error", type=float, default=0.1, help="force error of the simulated IABs"
    )
    ap.add_argument("--feedback-gain", type=float, default=0.15)
    ap.add_argument(
        "--lead-in",
        type=float,
        default=2.0,
        help="closed loop settles this long on the first target before the trajectory [s]",
    )
    args = ap.parse_args(argv)

    from iabcli.control.closed_loop import TrackerModel, simulate_closed_loop
    from iabcli.control.plant import build_plant, with_force_error
    from iabcli.control.schedule_qp import ScheduleOptions, plan_schedule
    from iabcli.control.simulate import simulate_schedule, tracking_metrics
    from iabcli.layout.trajectory import load_trajectory

    _, mech, what = paper_mechanism()
    plant = build_plant(mech)
    traj = load_trajectory(REPO / "mechanisms" / "trajectories" / "drift-breathing.csv")
    keep = traj.t_s <= args.seconds
    t, pose = traj.t_s[keep], traj.pose[keep]
    opts = ScheduleOptions()
    tracker = TrackerModel()
    print(
        f"layout: {what}; trajectory drift-breathing, {t[-1] - t[0]:g} s; control {opts.rate_hz:g} Hz; "
        f"tracker {tracker.rate_hz:g} Hz, {1e3 * tracker.latency_s:g} ms, noise "
        f"{1e3 * tracker.noise_m:g} mm / {np.degrees(tracker.noise_rad):g} deg; feedback gain "
        f"{args.feedback_gain:g}; head modes {plant.natural_frequencies_hz().min():.1f}–"
        f"{plant.natural_frequencies_hz().max():.1f} Hz"
    )
    t0 = time.perf_counter()
    sched = plan_schedule(plant, t, pose, opts)
    print(
        f"schedule: {sched.t_s.size} rows in {time.perf_counter() - t0:.1f} s, "
        f"{len(sched.unreachable)} unreachable spans"
    )
    rows = []
    for err in (0.0, args.model_error):
        truth = with_force_error(plant, 1.0 + err)
        t0 = time.perf_counter()
        ol = simulate_schedule(
            truth, sched.t_s, sched.commands_pa, initial_pressures_pa=plant.operating_pressures_pa
        )
        t_ol = time.perf_counter() - t0
        inside = ol.t_s <= t[-1] + 1e-9
        m_ol = tracking_metrics(ol.t_s[inside], ol.pose[inside], t, pose)
        t0 = time.perf_counter()
        cl = simulate_closed_loop(
            plant,
            t,
            pose,
            opts,
            tracker,
            args.feedback_gain,
            true_plant=truth,
            lead_in_s=args.lead_in,
        )
        t_cl = time.perf_counter() - t0
        sim = cl.simulation
        inside = (sim.t_s >= t[0] - 1e-9) & (sim.t_s <= t[-1] + 1e-9)
        m_cl = tracking_metrics(sim.t_s[inside], sim.pose[inside], t, pose)
        label = "perfect model" if err == 0 else f"IABs {100 * err:+.0f}% vs model"
        print(_line(f"open loop (baseline), {label}", m_ol, t_ol))
        print(_line(f"closed loop (ours),   {label}", m_cl, t_cl))
        ratio = (
            f"{m_cl.fraction_within / m_ol.fraction_within:.2f}"
            if m_ol.fraction_within > 0
            else "inf (open loop never within)"
        )
        print(
            f"  ratio closed/open fraction within: {ratio}; closed/open p90 error "
            f"{m_cl.p90_error_mm / max(m_ol.p90_error_mm, 1e-12):.2f} (mm), "
            f"{m_cl.p90_error_deg / max(m_ol.p90_error_deg, 1e-12):.2f} (deg); median controller step "
            f"{1e3 * np.median(cl.step_time_s):.3f} ms"
        )
        rows.append((err, m_ol, m_cl))
    print(
        "figure for the note: closed loop on paper-8iab + drift-breathing, "
        f"{100 * rows[0][2].fraction_within:.1f}% of the time within 0.5 mm and 0.5 deg "
        f"(perfect model), {100 * rows[1][2].fraction_within:.1f}% with {100 * args.model_error:.0f}% "
        "force error"
    )


if __name__ == "__main__":
    main()
