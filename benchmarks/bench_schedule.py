"""Benchmark the schedule QP: warm-started OSQP (set up once) vs a cvxpy problem rebuilt and
solved every step, on the same steps, in the same run.

Layout: the bundled paper-8iab.yaml (8 IABs) with its real actuator model when it builds, else
its real contacts with the analytic dome actuator (printed). Trajectory: the bundled
drift-breathing.csv at 100 Hz.

Ours runs first, alone (clean timings): the library call of ``iab schedule``,
:func:`iabcli.control.runs.plan_schedule_file`, which updates the persistent OSQP workspace and
solves warm; the QP data of every step are kept as it runs (outside its timed regions). The
baseline then builds a fresh ``cvxpy.Problem`` from the very same data and solves it (OSQP
through cvxpy, the same solver, so the ratio is the price of rebuilding and cold-starting). Both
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
    """(mechanism, description): the real paper-8iab build, else its contacts + analytic domes
    (the layout reader's own build, with the analytic dome in place of the membrane table)."""
    from iabcli.control.plant import build_plant
    from iabcli.errors import IabError
    from iabcli.grasp.actuators import AnalyticDomeActuator
    from iabcli.layout import load_layout
    from iabcli.layout import model as lm

    loaded = load_layout(REPO / "mechanisms" / "paper-8iab.yaml")
    try:
        mech = lm.build_mechanism(loaded)
        build_plant(mech)
        return mech, "paper-8iab (membrane actuator model)"
    except (ImportError, ValueError, RuntimeError, IabError) as exc:  # the membrane is optional
        why = str(exc).splitlines()[0][:90]
    real = lm.make_actuator
    lm.make_actuator = lambda t, m, *a, **k: AnalyticDomeActuator(disc_radius_m=t.radius_m)
    try:
        mech = lm.build_mechanism(loaded)
    finally:
        lm.make_actuator = real
    return mech, f"paper-8iab contacts + analytic dome actuator (membrane model: {why})"


class _KeepStepData:
    """Keep the QP data of every controller step while the library plans (the copy is taken
    after ``step`` returns, outside the step's own solve and step timings)."""

    def __init__(self):
        from iabcli.control import schedule_qp

        self.module, self.step = schedule_qp, schedule_qp.ScheduleController.step
        self.datas, self.controller = [], None

    def __enter__(self):
        keep = self

        def step(ctrl, target):
            r = keep.step(ctrl, target)
            keep.controller = ctrl
            keep.datas.append(ctrl.last_data)
            return r

        self.module.ScheduleController.step = step
        return self

    def __exit__(self, *exc):
        self.module.ScheduleController.step = self.step


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="trajectory length used [s]")
    ap.add_argument(
        "--baseline-every", type=int, default=5, help="run the cvxpy baseline every k-th step"
    )
    args = ap.parse_args(argv)

    from iabcli.control.runs import plan_schedule_file
    from iabcli.control.schedule_qp import ScheduleOptions, solve_step_cvxpy
    from iabcli.layout.trajectory import load_trajectory

    mech, what = paper_mechanism()
    traj = load_trajectory(REPO / "mechanisms" / "trajectories" / "drift-breathing.csv")
    keep = traj.t_s <= args.seconds
    opts = ScheduleOptions()
    # pass 1: ours alone (clean timings), the QP data of every step kept for the baseline
    with _KeepStepData() as kept:
        t0 = time.perf_counter()
        run = plan_schedule_file(mech, traj.t_s[keep], traj.pose[keep], opts)
        wall_s = time.perf_counter() - t0
    res, plant, ctrl = run.result, run.plant, kept.controller
    ts, solve, step, commands = res.t_s, res.solve_time_s, res.step_time_s, res.commands_pa
    assert len(kept.datas) == ts.size  # one QP per schedule row
    # pass 2: the baseline rebuilds and solves the very same QPs with cvxpy
    base, diff = [], []
    for k in range(0, len(kept.datas), args.baseline_every):
        t0 = time.perf_counter()
        x = solve_step_cvxpy(kept.datas[k], solver="OSQP")
        base.append(time.perf_counter() - t0)
        z_ref = np.clip(ctrl.p_op + ctrl.p_scale * x[: plant.n], plant.p_min_pa, plant.p_max_pa)
        diff.append(np.max(np.abs(commands[k] - z_ref)))
    solve, step, base = (np.array(v) * 1e3 for v in (solve, step, base))
    print(
        f"layout: {what}; {plant.n} IABs; {len(ts)} steps at {opts.rate_hz:g} Hz "
        f"({args.seconds:g} s of drift-breathing)"
    )
    print(f"QP size: {plant.n + 1} variables, {ctrl.m} constraints")
    print(f"ours     plan_schedule_file (iab schedule's library call): {wall_s:.2f} s wall")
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
