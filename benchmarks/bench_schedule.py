"""Benchmark the schedule QP: warm-started OSQP (set up once) vs a cvxpy problem rebuilt and
solved every step, on the same steps, in the same run.

Layout: the bundled paper-8iab.yaml (8 IABs) with its real actuator model when it builds, else
its real contacts with the analytic dome actuator (printed). Trajectory: the bundled
drift-breathing.csv at 100 Hz.

Ours runs first, alone (clean timings): it updates the persistent OSQP workspace and solves
warm; the QP data of every step are kept. The baseline then builds a fresh ``cvxpy.Problem``
from the very same data and solves it (OSQP through cvxpy, the same solver, so the ratio is the
price of rebuilding and cold-starting). Both
solutions are compared. Also printed: the whole controller step (relinearisation of the
non-linear plant + QP update + solve), which is what a 1 kHz loop must fit in.

Run:  python benchmarks/bench_schedule.py [--seconds 20] [--baseline-every 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def paper_mechanism():
    """(mechanism, description): the real paper-8iab build, else its contacts + analytic domes."""
    from iabcli.control.plant import build_plant
    from iabcli.errors import IabError
    from iabcli.layout import load_layout
    from iabcli.layout import model as lm

    loaded = load_layout(REPO / "mechanisms" / "paper-8iab.yaml")
    try:
        mech = lm.build_mechanism(loaded)
        build_plant(mech)
        return loaded, mech, "paper-8iab (membrane actuator model)"
    except (ImportError, ValueError, RuntimeError, IabError) as exc:  # the membrane is optional
        from iabcli.grasp.actuators import AnalyticDomeActuator
        from iabcli.mechanism import Mechanism

        head = lm.build_head(loaded)
        con = lm.build_contacts(loaded, head)
        ids, mounts, axes = lm.iab_arrays(loaded)
        L = loaded.layout
        n = len(ids)
        radius = np.array([L.iab_types[i.type].radius_m for i in L.iabs])
        thick = np.array([L.iab_types[i.type].thickness_m for i in L.iabs])
        acts = tuple(AnalyticDomeActuator(disc_radius_m=float(r)) for r in radius)
        mech = Mechanism(
            name=L.name,
            ids=tuple(ids),
            mounts_m=mounts,
            axes=axes,
            points_m=con.points_m,
            frames=con.frames,
            standoff_m=con.standoff_m,
            curvatures_per_m=np.column_stack([con.k1, con.k2]),
            actuators=acts,
            disc_radius_m=radius,
            thickness_m=thick,
            contact_model=L.contact.model,
            friction=L.contact.friction,
            torsional_friction_m=L.contact.torsional_friction_m,
            p_min_pa=L.pressure.min_pa,
            p_max_pa=L.pressure.max_pa,
            max_rate_pa_s=L.pressure.max_rate_pa_s,
            time_constant_s=L.pressure.time_constant_s,
            head_mass_kg=L.head.mass_kg,
            head_inertia_kg_m2=head.inertia_tensor(L.head.mass_kg),
            head_com_m=head.centre_of_volume_m,
            correction_box=np.zeros(6),
            valves=np.array([i.valve for i in L.iabs]),
            iab_density_kg_m3=np.full(n, 1070.0),
        )
        why = str(exc).splitlines()[0][:90]
        return loaded, mech, f"paper-8iab contacts + analytic dome actuator (membrane model: {why})"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="trajectory length used [s]")
    ap.add_argument(
        "--baseline-every", type=int, default=5, help="run the cvxpy baseline every k-th step"
    )
    args = ap.parse_args(argv)

    from iabcli.control.plant import build_plant
    from iabcli.control.schedule_qp import (
        ScheduleController,
        ScheduleOptions,
        interpolate_pose,
        schedule_times,
        solve_step_cvxpy,
    )
    from iabcli.layout.trajectory import load_trajectory

    _loaded, mech, what = paper_mechanism()
    plant = build_plant(mech)
    traj = load_trajectory(REPO / "mechanisms" / "trajectories" / "drift-breathing.csv")
    keep = traj.t_s <= args.seconds
    opts = ScheduleOptions()
    ctrl = ScheduleController(plant, opts)
    ts = schedule_times(traj.t_s[keep], opts.rate_hz)
    targets = interpolate_pose(traj.t_s[keep], traj.pose[keep], ts + ctrl.dt)
    # pass 1: ours alone (clean timings); the QP data of every step are kept for the baseline
    solve, step, datas, commands = [], [], [], []
    for target in targets:
        r = ctrl.step(target)
        solve.append(r.solve_time_s)
        step.append(r.step_time_s)
        datas.append(ctrl.last_data)
        commands.append(r.command_pa)
    # pass 2: the baseline rebuilds and solves the very same QPs with cvxpy
    base, diff = [], []
    for k in range(0, len(datas), args.baseline_every):
        t0 = time.perf_counter()
        x = solve_step_cvxpy(datas[k], solver="OSQP")
        base.append(time.perf_counter() - t0)
        z_ref = np.clip(ctrl.p_op + ctrl.p_scale * x[: plant.n], plant.p_min_pa, plant.p_max_pa)
        diff.append(np.max(np.abs(commands[k] - z_ref)))
    solve, step, base = (np.array(v) * 1e3 for v in (solve, step, base))
    print(
        f"layout: {what}; {plant.n} IABs; {len(ts)} steps at {opts.rate_hz:g} Hz "
        f"({args.seconds:g} s of drift-breathing)"
    )
    print(f"QP size: {plant.n + 1} variables, {ctrl.m} constraints")
    print(
        f"ours     warm-started OSQP solve     median {np.median(solve):.4f} ms  p99 {np.percentile(solve, 99):.4f} ms  max {solve.max():.3f} ms"
    )
    print(
        f"ours     whole controller step        median {np.median(step):.4f} ms  p99 {np.percentile(step, 99):.4f} ms"
    )
    print(
        f"baseline cvxpy rebuild + solve (OSQP) median {np.median(base):.4f} ms  p99 {np.percentile(base, 99):.4f} ms  ({base.size} steps)"
    )
    print(
        f"ratio baseline/ours: {np.median(base) / np.median(solve):.0f}x (solve), "
        f"{np.median(base) / np.median(step):.1f}x (whole step)"
    )
    print(
        f"max |command difference| ours vs baseline: {max(diff):.3g} Pa "
        f"(of a {plant.p_max_pa - plant.p_min_pa:.3g} Pa range)"
    )
    ok = np.median(step) <= 1.0
    print(f"median whole step <= 1 ms (1 kHz with headroom): {'yes' if ok else 'NO'}")


if __name__ == "__main__":
    main()
