"""Speed and agreement of the closed-loop simulator: the new one (the coupled head with its
pneumatic chain, fixed-step exponential integrator; :mod:`iabcli.control.coupled`) against the
current one (solve_ivp RK45 period by period on first-order valves), in the same run, on the
bundled paper-8iab layout following the bundled drift-breathing trajectory.

1. Agreement, short case: both simulators on the same first-order plant (the new one with line
   length 0 and gas stiffness off), same controller, tracker and noise: the largest difference of
   the true head's pose, and the fraction-within figures of both.
2. Speed on the same span: CPU seconds per simulated second of each; their ratio.
3. The issue's speed figure: ``--seconds`` (60) simulated with the defaults (5 m line, 15 Hz
   tracker, 150 ms latency, ±20 % per-IAB gain errors, seed 0): CPU time and the ratio to real
   time (target: >= 10).

0. The chain's figures at paper-8iab's operating point (``--chain``; docs/pneumatics.md quotes
   them): bladder gas volume and compliance, trapped-gas over constant-pressure stiffness, the
   line's first resonance, −3 dB bandwidth (lumped and Nichols), and the coupled head's modes.

CPU time is the process's (time.process_time), BLAS limited to one thread (threadpoolctl).

Run:  python benchmarks/bench_closed_loop.py [--seconds 60] [--short 6]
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

#: Largest pose difference of the two simulators on the short case (a 20th of the tracker
#: noise; measured 0.6 um / 0.0002 deg).
AGREE_M = 2e-6
AGREE_RAD = np.radians(0.001)


def _run(plant, t, pose, settings, **kw):
    from iabcli.control.closed_loop import simulate_closed_loop

    t0 = time.process_time()
    cl = simulate_closed_loop(
        plant,
        t,
        pose,
        settings.schedule_options(),
        settings.tracker,
        settings.gain,
        true_plant=settings.true_plant(plant),
        lead_in_s=settings.lead_in_s,
        **kw,
    )
    return cl, time.process_time() - t0


def _within(cl, t, pose, tol_mm=0.5, tol_deg=0.5):
    from iabcli.control.simulate import tracking_metrics

    sim = cl.simulation
    inside = (sim.t_s >= t[0] - 1e-9) & (sim.t_s <= t[-1] + 1e-9)
    return tracking_metrics(sim.t_s[inside], sim.pose[inside], t, pose, tol_mm, tol_deg)


def chain_figures(plant) -> None:
    from iabcli.control.coupled import CoupledHead, bladder_gas
    from iabcli.control.pneumatics import (
        ATMOSPHERE_PA,
        PneumaticLine,
        PneumaticParameters,
        ladder_response,
        line_response,
        trapped_gas_stiffness_n_per_m,
    )

    p, s = plant.operating_pressures_pa, plant.standoff_m
    vol, dvdp = bladder_gas(plant, p)
    gain = plant.actuators_eval.force_gain_n_per_pa(p, s)
    k_n = plant.actuators_eval.normal_stiffness_n_per_m(p, s)
    k_gas = trapped_gas_stiffness_n_per_m(gain, vol, dvdp, p + ATMOSPHERE_PA)
    rigid = trapped_gas_stiffness_n_per_m(gain, vol, 0.0, p + ATMOSPHERE_PA)
    print(
        f"0. gas volume {1e6 * vol.min():.1f}–{1e6 * vol.max():.1f} cm³, dV/dP "
        f"{1e9 * dvdp.min():.3f}–{1e9 * dvdp.max():.3f} cm³/kPa; trapped-gas stiffness "
        f"{k_gas.min() / 1e3:.1f}–{k_gas.max() / 1e3:.1f} kN/m = {np.min(k_gas / k_n):.1f}–"
        f"{np.max(k_gas / k_n):.1f}x the constant-pressure {k_n.min() / 1e3:.2f}–"
        f"{k_n.max() / 1e3:.2f} kN/m (rigid wall: {rigid.min() / 1e3:.1f}–"
        f"{rigid.max() / 1e3:.1f} kN/m)"
    )
    par = PneumaticParameters()
    p_abs = p[0] + ATMOSPHERE_PA
    c_b = vol[0] / (par.polytropic_index * p_abs) + dvdp[0]
    line = PneumaticLine(par, p_abs, c_b)
    f = np.linspace(0.05, 80.0, 4000)
    lumped, nichols = ladder_response(f, line), line_response(f, par, p_abs, c_b, "nichols")

    def bw(h):
        return f[np.argmax(np.abs(h) < 10 ** (-3 / 20))]

    print(
        f"   {par.line_length_m:g} m x {1e3 * par.line_bore_m:g} mm line: sound {5e3 / line.sound_speed_m_s:.1f} ms, "
        f"first resonance {line.first_resonance_rad_s() / (2 * np.pi):.2f} Hz (peak "
        f"{np.abs(lumped).max():.2f} lumped, {np.abs(nichols).max():.2f} Nichols), -3 dB "
        f"{bw(lumped):.1f} Hz lumped, {bw(nichols):.1f} Hz Nichols"
    )
    for name, params in (("first-order", PneumaticParameters.first_order()), ("default", par)):
        head = CoupledHead(plant, params, 0.01)
        ev = np.linalg.eigvals(head.jacobian(head.initial_state()))
        hz = np.sort(np.abs(ev[np.imag(ev) > 1e-3])) / (2 * np.pi)
        print(f"   coupled modes, {name} chain: " + " ".join(f"{h:.1f}" for h in hz[:10]) + " Hz")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="span of the speed figure [s]")
    ap.add_argument("--short", type=float, default=6.0, help="span of the comparison [s]")
    ap.add_argument("--chain", action="store_true", help="print the chain's figures first")
    args = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits

    from iabcli.control.closed_loop import Integrator, TrackerModel
    from iabcli.control.plant import build_plant
    from iabcli.control.pneumatics import PneumaticParameters
    from iabcli.control.runs import ClosedLoopSettings
    from iabcli.layout.trajectory import load_trajectory

    mech, what = paper_mechanism()
    plant = build_plant(mech)
    traj = load_trajectory(REPO / "mechanisms" / "trajectories" / "drift-breathing.csv")
    print(f"layout: {what}; trajectory drift-breathing")
    if args.chain:
        chain_figures(plant)
    with threadpool_limits(1):
        keep = traj.t_s <= args.short
        t, pose = traj.t_s[keep], traj.pose[keep]
        same = ClosedLoopSettings(rate_hz=50.0, tracker=TrackerModel(), gain_error_sd=0.0)
        old, cpu_old = _run(plant, t, pose, same, integrator=Integrator.RK45)
        new, cpu_new = _run(plant, t, pose, same, pneumatics=PneumaticParameters.first_order())
        as_was = ClosedLoopSettings(rate_hz=100.0, tracker=TrackerModel(), gain_error_sd=0.0)
        as_was_opts = {"integrator": Integrator.RK45}
        _, cpu_was = _run(plant, t, pose, as_was, **as_was_opts)
        dev = np.abs(old.simulation.pose - new.simulation.pose)
        span = float(t[-1] - t[0])
        agree = dev[:, :3].max() <= AGREE_M and dev[:, 3:].max() <= AGREE_RAD
        print(
            f"1. agreement over {span:g} s (first-order valves, 50 Hz control, 30 Hz tracker): "
            f"max |pose difference| {1e6 * dev[:, :3].max():.2f} um / "
            f"{np.degrees(dev[:, 3:].max()):.5f} deg (agree within {1e6 * AGREE_M:g} um / "
            f"{np.degrees(AGREE_RAD):g} deg: {'yes' if agree else 'NO'}); within 0.5 mm & "
            f"0.5 deg: current {100 * _within(old, t, pose).fraction_within:.2f}%, new "
            f"{100 * _within(new, t, pose).fraction_within:.2f}%"
        )
        print(
            f"2. speed over {span:g} s: current (RK45) {cpu_old / span:.3f} s CPU per simulated s, "
            f"new {cpu_new / span:.3f}; new is {cpu_old / cpu_new:.1f}x faster (the current "
            f"simulator at its former 100 Hz default control rate: {cpu_was / span:.3f}, "
            f"{cpu_was / cpu_new:.1f}x)"
        )
        keep = traj.t_s <= args.seconds
        t, pose = traj.t_s[keep], traj.pose[keep]
        tracker = TrackerModel(rate_hz=15.0, latency_s=0.150)
        full = ClosedLoopSettings(rate_hz=50.0, tracker=tracker, gain_error_sd=0.2, lead_in_s=2.0)
        cl, cpu = _run(plant, t, pose, full, pneumatics=PneumaticParameters())
        simulated = float(cl.simulation.t_s[-1] - cl.simulation.t_s[0])
        m5, m4 = _within(cl, t, pose), _within(cl, t, pose, 0.4, 0.2)
        print(
            f"3. defaults (5 m line, 15 Hz / 150 ms tracker, +-20 % gain errors, seed 0, 2 s "
            f"lead-in): {simulated:g} s simulated in {cpu:.2f} s CPU = {simulated / cpu:.1f}x "
            f"real time (current simulator, extrapolated: "
            f"{simulated * cpu_old / span:.1f} s CPU = {span / cpu_old:.2f}x real time at 50 Hz, "
            f"{simulated * cpu_was / span:.1f} s at 100 Hz); "
            f"within 0.5 mm & 0.5 deg {100 * m5.fraction_within:.2f}%, 0.4 mm & 0.2 deg "
            f"{100 * m4.fraction_within:.2f}%; >= 10x real time: "
            f"{'yes' if simulated / cpu >= 10 else 'NO'}"
        )
        if not agree:
            raise SystemExit("the new simulator does not agree with the current one")


if __name__ == "__main__":
    main()
