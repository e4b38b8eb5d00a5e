"""The trusted workspace's claim checked by ``iab schedule`` + ``iab simulate`` (issue 13, item 5).

The layout (tests/data/box-check-8iab.yaml: the bundled paper-8iab with friction 1.0 and relaxed
requirements) has a trusted workspace that claims a fraction ``s`` ≈ 0.47 of its box
(±3 mm / ±0.2°), limited by the friction cones: claimed corners 1.4 mm from the nominal pose on
every translation axis, far above the schedule's 0.1 mm tolerance. The test

- recomputes each vertex's own reach with an independent LP (scipy's linprog on the analysis'
  linear model) and checks the claim is their minimum;
- writes a trajectory file visiting, from rest, the 12 axis extremes of ``s × box``, 8 seeded
  random vertices of it and its limiting vertex (the one the independent LP finds shortest),
  plans the schedule the way ``iab schedule`` does, writes and reads back the schedule CSV,
  replays it on the nonlinear plant (contacts, valves, tubing, the domes' gas)
  the way ``iab simulate`` does, and requires the head to settle at every target within
  0.1 mm / 0.1°, in the schedule's model and in the simulation (measured: at most 0.015 mm /
  0.030° in the simulation; the largest at the limiting vertex, where the schedule's own 10 %
  cone margin, which the workspace does not keep, binds);
- sends the head to ``1.2 s`` times the limiting vertex and requires the schedule to report it
  unreachable or the simulation to miss it (measured: 0.03 mm / 0.12° off, the friction cones);
- repeats the claimed part with the skin limit at 70 kPa, where it, not the cones, limits the
  claim (s ≈ 0.15): the schedule QP's skin cap and the workspace's agree (measured: at most
  0.001 mm / 0.002° off). Beyond that claim the miss grows too slowly to cross the tolerance at
  1.2 s (0.03°), so the 1.2 s check is made on the cone-limited claim only.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from iabcli.analysis import analyze_mechanism
from iabcli.cli._schedule_options import pneumatics, schedule_table
from iabcli.control.plant import build_plant
from iabcli.control.runs import SimulationMode, plan_schedule_file, simulate_run
from iabcli.control.schedule_qp import pose_error
from iabcli.layout import load_layout
from iabcli.layout.model import build_mechanism
from iabcli.layout.schedule import read_schedule, write_schedule
from iabcli.layout.trajectory import load_trajectory, write_trajectory

LAYOUT = Path(__file__).parent / "data" / "box-check-8iab.yaml"
SEED = 13
#: Per target: ramp from rest, hold (the last row is checked), ramp back, rest [s].
RAMP_S, HOLD_S, BACK_S, REST_S = 0.3, 0.4, 0.2, 0.05
TOL_MM, TOL_DEG = 0.1, 0.1
FACETS = 8


@pytest.fixture(scope="module")
def claim():
    loaded = load_layout(LAYOUT)
    mech = build_mechanism(loaded)
    grasp = analyze_mechanism(mech, loaded, verify=False).grasp
    assert grasp.reach is not None and grasp.linear is not None
    return loaded, mech, grasp


def vertex_limits(grasp, mech) -> np.ndarray:
    """(K,) largest ``t`` with ``t × vertex_k`` reachable in the linear model: pressures within
    the limits the claim used, contact forces ``f₀ + F_int ΔP`` inside the inscribed 8-facet
    friction pyramid and the torsion limit, normal forces above the floor (one small LP each)."""
    reach, lin, op = grasp.reach, grasp.linear, grasp.operating
    n = mech.n
    f0 = np.asarray(op.contact_forces, float).reshape(n, 4)
    fi = np.asarray(lin.internal_force_map, float).reshape(n, 4, n)
    gam = np.broadcast_to(np.asarray(op.gamma_m, float), (n,))
    mu = mech.friction * math.cos(math.pi / FACETS)
    rows, rhs = [-fi[:, 2, :]], [f0[:, 2] - grasp.requirements.min_normal_force_n]
    for j in range(FACETS):
        c, s = math.cos(2 * math.pi * j / FACETS), math.sin(2 * math.pi * j / FACETS)
        rows.append(c * fi[:, 0] + s * fi[:, 1] - mu * fi[:, 2])
        rhs.append(mu * f0[:, 2] - c * f0[:, 0] - s * f0[:, 1])
    for sign in (1.0, -1.0):
        rows.append(sign * fi[:, 3] - gam[:, None] * fi[:, 2])
        rhs.append(gam * f0[:, 2] - sign * f0[:, 3])
    scale = 1e4  # ΔP in units of 10 kPa, t as it is: a well-scaled LP
    a_ub = np.hstack([np.vstack(rows) * scale, np.zeros((len(rows) * n, 1))])
    dp_lo, dp_hi = reach.p_lo_pa - op.pressures_pa, reach.p_hi_pa - op.pressures_pa
    bounds = [(lo / scale, hi / scale) for lo, hi in zip(dp_lo, dp_hi, strict=True)]
    limits = []
    for v in reach.vertices.T:
        w = np.r_[np.ones(3), np.full(3, 0.1)] / np.maximum(np.abs(v), 1e-12)  # rows of order 1
        a_eq = np.hstack([lin.manipulation * scale, -v[:, None]]) * w[:, None]
        res = linprog(
            np.r_[np.zeros(n), -1.0],
            A_ub=a_ub,
            b_ub=np.concatenate(rhs),
            A_eq=a_eq,
            b_eq=np.zeros(6),
            bounds=[*bounds, (0, None)],
            method="highs",
        )
        assert res.status == 0, res.message
        limits.append(res.x[-1])
    return np.array(limits)


def claimed_targets(reach, rng) -> np.ndarray:
    """(20, 6) the 12 axis extremes of ``s × box`` and 8 random vertices of it."""
    s = reach.fraction
    box = np.stack([reach.vertices.max(axis=1), reach.vertices.min(axis=1)])  # (+, −) per axis
    extremes = [s * box[k % 2, k // 2] * np.eye(6)[k // 2] for k in range(12)]
    pick = rng.choice(reach.vertices.shape[1], size=8, replace=False)
    return np.vstack([extremes, s * reach.vertices[:, pick].T])


def visit(tmp_path, loaded, mech, targets, name):
    """Schedule (as ``iab schedule``) and simulate (as ``iab simulate``) a visit of every target
    from rest; per target the (mm, deg) miss at the end of its hold, of the schedule's model and
    of the simulated head, and the schedule's unreachable spans."""
    t, pose, ends = [0.0], [np.zeros(6)], []
    for v in targets:
        t0 = t[-1]
        hold_end = t0 + RAMP_S + HOLD_S
        t += [t0 + RAMP_S, hold_end, hold_end + BACK_S, hold_end + BACK_S + REST_S]
        pose += [v, v, np.zeros(6), np.zeros(6)]
        ends.append(hold_end)
    write_trajectory(tmp_path / f"{name}.csv", np.round(t, 6), np.array(pose))
    traj = load_trajectory(tmp_path / f"{name}.csv")
    run = plan_schedule_file(mech, traj.t_s, traj.pose, pneumatics=pneumatics(loaded, False))
    res = run.result
    out = tmp_path / f"{name}-schedule.csv"
    write_schedule(out, mech.name, loaded.sha256, res.t_s, run.plant.ids, res.commands_pa)
    sched = read_schedule(out, loaded)
    sim = simulate_run(
        mech,
        SimulationMode.OPEN_LOOP,
        schedule=schedule_table(sched, mech.ids),
        target=(traj.t_s, traj.pose),
        pneumatics=pneumatics(loaded, False),
    ).simulation
    ends = np.array(ends)
    k_sched = np.searchsorted(res.t_s, ends - 1e-9)
    k_sim = np.searchsorted(sim.t_s, ends - 1e-9)
    sched_miss = np.column_stack([res.error_mm[k_sched], res.error_deg[k_sched]])
    sim_miss = np.column_stack(pose_error(sim.pose[k_sim], targets))
    return sched_miss, sim_miss, res


def test_the_schedule_starts_from_the_hold_the_claim_is_made_at(claim):
    """The premise: the layout's requirements ask for the hold the plant of ``iab schedule`` and
    ``iab simulate`` is built at (mid-range, cone margin 0.3)."""
    _, mech, grasp = claim
    plant = build_plant(mech)
    assert np.allclose(plant.operating_pressures_pa, grasp.operating.pressures_pa, rtol=1e-6)


def test_the_claimed_fraction_is_the_shortest_vertex_reach(claim):
    _, mech, grasp = claim
    limits = vertex_limits(grasp, mech)
    assert grasp.reach.fraction > 0.3  # a claim the 0.1 mm tolerance can measure
    assert math.isclose(grasp.reach.fraction, limits.min(), rel_tol=1e-5)


def test_every_claimed_vertex_is_reached_and_a_box_20_percent_larger_is_not(claim, tmp_path):
    loaded, mech, grasp = claim
    reach = grasp.reach
    worst = int(np.argmin(vertex_limits(grasp, mech)))  # the independent LP's shortest vertex
    targets = claimed_targets(reach, np.random.default_rng(SEED))
    targets = np.vstack([targets, reach.fraction * reach.vertices[:, worst]])
    assert np.max(np.abs(targets[:, :3])) > 1e-3  # corners well beyond the tolerance
    sched_miss, sim_miss, _ = visit(tmp_path, loaded, mech, targets, "claimed")
    assert np.all(sched_miss <= [TOL_MM, TOL_DEG]), sched_miss
    assert np.all(sim_miss <= [TOL_MM, TOL_DEG]), sim_miss
    # 20 % beyond the claim along the limiting vertex
    beyond = 1.2 * reach.fraction * reach.vertices[:, worst]
    sched_miss, sim_miss, res = visit(tmp_path, loaded, mech, beyond[None, :], "beyond")
    missed = np.any(sched_miss > [TOL_MM, TOL_DEG]) or np.any(sim_miss > [TOL_MM, TOL_DEG])
    assert missed, (sched_miss, sim_miss)
    end = RAMP_S + HOLD_S
    (span,) = [u for u in res.unreachable if u.t_start_s <= end <= u.t_end_s + 1e-9]
    assert "friction cone" in span.limited_by


def test_with_the_skin_limit_binding_the_schedule_and_the_claim_agree(claim, tmp_path):
    """The same layout with the skin limit at 70 kPa, just above its 64 kPa hold: the claim
    (about 0.15 of the box) is now limited by the skin-pressure limit, which caps every IAB in
    the schedule QP the way it caps them in the workspace. The limiting vertex and 4 random
    ones are reached within the tolerance, with no command above the limit."""
    loaded, mech, _ = claim
    mech = replace(mech, requirements=replace(mech.requirements, skin_pressure_max_pa=70e3))
    grasp = analyze_mechanism(mech, loaded, verify=False).grasp
    reach = grasp.reach
    assert reach.limited_by.startswith("skin-pressure limit") and reach.fraction > 0.1
    limits = vertex_limits(grasp, mech)
    assert math.isclose(reach.fraction, limits.min(), rel_tol=1e-5)
    pick = np.random.default_rng(SEED).choice(reach.vertices.shape[1], size=4, replace=False)
    chosen = np.r_[int(np.argmin(limits)), pick]
    targets = reach.fraction * reach.vertices[:, chosen].T
    sched_miss, sim_miss, res = visit(tmp_path, loaded, mech, targets, "skin")
    assert np.all(sched_miss <= [TOL_MM, TOL_DEG]), sched_miss
    assert np.all(sim_miss <= [TOL_MM, TOL_DEG]), sim_miss
    assert res.commands_pa.max() <= 70e3 + 1e-6
