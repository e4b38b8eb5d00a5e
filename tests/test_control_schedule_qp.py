"""The per-step schedule QP: nominal hold, small steps, limits, unreachable targets, OSQP vs cvxpy."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_control_fixtures import ellipsoid_mechanism

from iabcli.control.plant import build_plant
from iabcli.control.schedule_qp import (
    LIMIT_FORCE_FLOOR,
    LIMIT_RATE,
    LIMIT_SKIN,
    ScheduleController,
    ScheduleOptions,
    interpolate_pose,
    limit_names,
    plan_schedule,
    pose_error,
    schedule_times,
    solve_step_cvxpy,
)


@pytest.fixture(scope="module")
def plant():
    return build_plant(ellipsoid_mechanism())


def _hold(target, duration=1.0):
    return np.array([0.0, duration]), np.vstack([target, target])


def test_nominal_target_gives_the_operating_pressures_and_zero_error(plant):
    t, pose = _hold(np.zeros(6), 0.5)
    res = plan_schedule(plant, t, pose)
    assert np.allclose(res.commands_pa, plant.operating_pressures_pa, rtol=0, atol=1e-3)
    assert res.error_mm.max() < 1e-9 and res.error_deg.max() < 1e-9
    assert res.unreachable == ()
    assert set(res.statuses) == {"solved"}


def test_small_step_predicted_by_m_is_tracked_within_the_linearisation_error(plant):
    p_op = plant.operating_pressures_pa
    m = plant.linearise(np.zeros(6), p_op).manipulation()
    dp = np.array([1, -1, 0.5, 0, -0.5, 1, 0, 0.3]) * 1e3
    target = m @ dp
    t, pose = _hold(target, 0.6)
    pose[0] = 0.0
    t = np.array([0.0, 0.01, 0.6])
    pose = np.vstack([np.zeros(6), target, target])
    res = plan_schedule(plant, t, pose)
    # the model reaches the target (the QP relinearises, so it converges on the non-linear model)
    assert res.error_mm[-10:].max() < 1e-4 and res.error_deg[-10:].max() < 1e-4
    # and the pressures that hold it agree with M δP to first order
    p_end = res.model_pressures_pa[-1]
    reached = plant.static_pose(p_end)
    lin_pred = m @ (p_end - p_op)
    err = np.linalg.norm((reached - lin_pred) * np.r_[1, 1, 1, [plant.length_m] * 3])
    size = np.linalg.norm(target * np.r_[1, 1, 1, [plant.length_m] * 3])
    assert err < 0.05 * size


def test_commands_respect_the_pressure_and_rate_limits_and_misses_are_reported(plant):
    target = np.r_[4e-3, 0, 0, 0, 0, 0]
    t, pose = _hold(target, 1.0)
    opts = ScheduleOptions()
    res = plan_schedule(plant, t, pose, opts)
    dt = 1 / opts.rate_hz
    steps = np.abs(np.diff(np.vstack([plant.operating_pressures_pa, res.commands_pa]), axis=0))
    assert steps.max() <= plant.max_rate_pa_s * dt * (1 + 1e-9)
    assert res.commands_pa.min() >= plant.p_min_pa and res.commands_pa.max() <= plant.p_max_pa
    first = res.unreachable[0]
    assert first.t_start_s == 0.0 and np.isclose(first.max_error_mm, 4.0)
    assert "pressure-rate limit" in first.limited_by
    assert res.error_mm[-1] < 1e-3  # reached once the ramp is done
    assert res.limits[0] & LIMIT_RATE


def test_pressure_limit_is_reported_not_clipped_silently(plant):
    op = plant.operating_pressures_pa
    mech = replace(plant.mechanism, p_min_pa=float(op.min()) - 1e3, p_max_pa=float(op.max()) + 1e3)
    narrow = replace(plant, mechanism=mech)
    target = np.r_[0, 0, 3e-3, 0, 0, 0]
    res = plan_schedule(narrow, *_hold(target, 1.0))
    assert res.commands_pa.max() <= narrow.p_max_pa and res.commands_pa.min() >= narrow.p_min_pa
    last = res.unreachable[-1]
    assert "pressure limit" in last.limited_by
    assert last.t_end_s == res.t_s[-1] and last.max_error_mm > 0.5
    assert np.isclose(res.error_mm[-1], pose_error(res.model_pose[-1], target)[0][0])


def test_skin_limit_caps_every_iab_command_and_is_reported(plant):
    """An IAB's skin pressure is its gauge pressure. With the floor 5 kPa below the softest hold
    (the head cannot be moved by loosening alone) a 3 mm anterior correction is reached; with a
    skin limit 1 kPa above the hardest hold it is refused, that limit among the reasons, and no
    command or modelled pressure exceeds the limit."""
    op = plant.operating_pressures_pa
    mech = replace(plant.mechanism, p_min_pa=float(op.min()) - 5e3)
    narrow = replace(plant, mechanism=mech)
    target = np.r_[0, 0, 3e-3, 0, 0, 0]
    t, pose = np.array([0.0, 1.0, 1.8]), np.vstack([np.zeros(6), target, target])
    free = plan_schedule(narrow, t, pose)
    limit = float(op.max()) + 1e3
    assert free.unreachable == () and free.commands_pa.max() > limit + 5e3
    res = plan_schedule(narrow, t, pose, ScheduleOptions(skin_pressure_max_pa=limit))
    assert res.commands_pa.max() <= limit + 1e-6 and res.model_pressures_pa.max() <= limit + 1e-6
    assert res.unreachable and res.unreachable[-1].t_end_s == res.t_s[-1]
    assert "skin-pressure limit" in res.unreachable[-1].limited_by
    assert res.error_mm[-1] > 0.5
    assert np.any(res.limits & LIMIT_SKIN)


def test_skin_limit_never_presses_a_contact_harder_than_its_hold_when_the_hold_exceeds_it(plant):
    """A limit below the hold caps each IAB at its hold pressure (it is never dropped below its
    floor to meet the limit, which would let the head fall)."""
    op = plant.operating_pressures_pa
    opts = ScheduleOptions(skin_pressure_max_pa=0.5 * float(op.min()))
    res = plan_schedule(plant, *_hold(np.r_[0, 0, 1e-3, 0, 0, 0], 1.0), opts)
    assert np.all(res.commands_pa <= op[None, :] + 1e-6)
    assert res.commands_pa.min() >= plant.p_min_pa


@pytest.fixture(scope="module")
def headrest_plant():
    from iabcli.control.runs import _plant
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism

    layout = Path(__file__).resolve().parents[1] / "mechanisms" / "headrest-8iab.yaml"
    return _plant(build_mechanism(load_layout(layout)))


def test_a_supports_skin_pressure_is_its_force_over_its_area_and_is_limited(headrest_plant):
    """The headrest (80 cm², 45 N at the hold: 5.6 kPa) takes more load when the head moves down
    0.6 mm; a 6.2 kPa limit keeps its F_n/A at or below 6.2 kPa (the row follows the pose through
    the linear model; the headrest is a linear spring, so to rounding) and refuses the move for
    that reason; at 7 kPa it is reached."""
    plant = headrest_plant
    sup = int(np.flatnonzero(~plant.actuated_mask)[0])
    area = float(plant.mechanism.support_area_m2[sup])
    target = np.r_[0, 0, -0.6e-3, 0, 0, 0]
    t, pose = np.array([0.0, 0.2, 1.2, 2.0]), np.vstack([np.zeros((2, 6)), target, target])
    res = plan_schedule(plant, t, pose, ScheduleOptions(skin_pressure_max_pa=6.2e3))
    fn = plant.contact_states(res.model_pose, res.model_pressures_pa).normal_n[:, sup]
    assert fn.max() / area <= 6.2e3 * (1 + 1e-6) and fn.max() / area > 6.1e3
    assert res.unreachable and "skin-pressure limit" in res.unreachable[-1].limited_by
    assert res.slack_n.max() < 1e-6
    ok = plan_schedule(plant, t, pose, ScheduleOptions(skin_pressure_max_pa=7e3))
    assert ok.unreachable == ()
    fn = plant.contact_states(ok.model_pose, ok.model_pressures_pa).normal_n[:, sup]
    assert 6.2e3 < fn.max() / area <= 7e3


def test_osqp_step_with_skin_rows_matches_cvxpy(headrest_plant):
    ctrl = ScheduleController(headrest_plant, ScheduleOptions(skin_pressure_max_pa=6.0e3))
    assert ctrl.skin_supports.size == 1
    data, _ = ctrl.step_data(np.r_[0.2e-3, 0, -0.5e-3, 0.002, 0, 0])
    x = solve_step_cvxpy(data)
    res = ctrl.step(np.r_[0.2e-3, 0, -0.5e-3, 0.002, 0, 0])
    act = headrest_plant.actuated_mask
    z_ref = ctrl.p_op + ctrl.p_scale * x[: headrest_plant.n]
    assert np.allclose(res.command_pa[act], z_ref[act], rtol=0, atol=1e-3 * ctrl.p_scale)


def test_normal_force_floor_holds_up_to_the_linearisation_error(plant):
    f_op = plant.contact_state(np.zeros(6), plant.operating_pressures_pa).normal_n
    floor = replace(plant, min_normal_force_n=float(f_op.min()) - 2.0)
    res = plan_schedule(floor, *_hold(np.r_[3e-3, 0, 0, 0, 0, 0], 1.0))
    fmin = min(
        floor.contact_state(u, p).normal_n.min()
        for u, p in zip(res.model_pose, res.model_pressures_pa, strict=False)
    )
    assert fmin >= floor.min_normal_force_n - 0.5
    assert any("normal-force floor" in s.limited_by for s in res.unreachable)
    assert np.any(res.limits & LIMIT_FORCE_FLOOR)


def test_osqp_step_matches_a_cvxpy_solution_of_the_same_qp(plant):
    ctrl = ScheduleController(plant)
    target = np.r_[1e-3, -0.5e-3, 0.2e-3, 0.005, 0.01, -0.004]
    data, _ = ctrl.step_data(target)
    x = solve_step_cvxpy(data)
    z_ref = np.clip(ctrl.p_op + ctrl.p_scale * x[: plant.n], plant.p_min_pa, plant.p_max_pa)
    res = ctrl.step(target)
    assert np.allclose(res.command_pa, z_ref, rtol=0, atol=1e-3 * ctrl.p_scale)


def test_warm_started_workspace_is_reused(plant):
    ctrl = ScheduleController(plant)
    solver = ctrl.solver
    for k in range(5):
        ctrl.step(np.r_[0.2e-3 * k, 0, 0, 0, 0, 0])
    assert ctrl.solver is solver


def test_limit_names_and_time_helpers():
    assert limit_names(0) == ()
    assert limit_names(1 | 4) == ("pressure limit", "normal-force floor")
    ts = schedule_times(np.array([0.0, 1.0]), 4.0)
    assert np.allclose(ts, [0, 0.25, 0.5, 0.75, 1.0])
    pose = interpolate_pose(np.array([0.0, 1.0]), np.array([np.zeros(6), np.ones(6)]), [0.5, 2.0])
    assert np.allclose(pose, [[0.5] * 6, [1.0] * 6])
    mm, deg = pose_error(
        np.r_[1e-3, 0, 0, 0, 0, np.radians(2)], np.r_[0, 0, 0, 0, 0, np.radians(0.5)]
    )
    assert np.isclose(mm[0], 1.0) and np.isclose(deg[0], 1.5)
