"""The plan of a run: ramp-in at the layout's rate, refusals naming row and column, limits and
rates of every planned frame (property)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rig_fixtures import ramp_schedule, write_layout, write_sched

from iabcli.errors import InputError
from iabcli.layout.schedule import read_schedule
from iabcli.rig.plan import build_plan, session_limits


@pytest.fixture
def layout(tmp_path):
    return write_layout(tmp_path)


def test_plan_ramps_in_from_vented_at_the_layout_rate(tmp_path, layout):
    t, p = ramp_schedule()
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    plan = build_plan(sched, layout, channels=8, rig_limits_pa=[50000] * 8)
    ramp = [f for f in plan.frames if f.phase == "ramp-in"]
    # first row peaks at 20 kPa on 'right' (valve 2); 100 kPa/s -> 0.2 s of ramp at 10 ms
    assert len(ramp) == 20 and plan.ramp_in_s == pytest.approx(0.2)
    assert ramp[0].pressures_pa == (0,) * 8
    first = next(f for f in plan.frames if f.phase == "schedule")
    assert first.t_s == pytest.approx(0.2) and first.row == 1 and first.line == 3
    assert first.pressures_pa[:3] == (10000, 15000, 20000)  # valves 0, 1, 2 = left, temple, right
    w = np.array([f.pressures_pa for f in plan.frames], dtype=float)
    tt = np.array([f.t_s for f in plan.frames])
    assert np.all(np.abs(np.diff(w, axis=0)) <= 100_000 * np.diff(tt)[:, None] + 1)
    assert plan.channel_ids[:3] == ("left", "temple", "right")


def test_plan_refuses_pressure_above_the_rig_limit_naming_row_and_column(tmp_path, layout):
    t, p = ramp_schedule()
    path = write_sched(tmp_path, layout, t, p)
    sched = read_schedule(path, layout)
    with pytest.raises(InputError) as exc:
        build_plan(sched, layout, channels=8, rig_limits_pa=[50000, 50000, 18000] + [50000] * 5)
    assert exc.value.one_line() == (
        f"{path}:3: right: row 1: pressure above the rig's limit for channel 2 "
        "(got 20 kPa, expected <= 18 kPa)"
    )


def test_plan_refuses_a_valve_the_rig_does_not_have(tmp_path):
    layout = write_layout(tmp_path, valves=(0, 1, 9))
    t, p = ramp_schedule()
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    with pytest.raises(InputError) as exc:
        build_plan(sched, layout, channels=8, rig_limits_pa=[50000] * 8)
    assert exc.value.one_line().endswith(
        "iabs[2].valve: IAB 'temple' uses valve channel 9 but the rig has 8 channels (0..7)"
    )
    assert exc.value.line is not None


def test_plan_refuses_rows_too_close_to_pace(tmp_path, layout):
    t = np.array([0.0, 0.0005, 0.1])
    p = np.full((3, 3), 1000.0)
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    with pytest.raises(InputError, match=r"row 2: rows 0.5 ms apart"):
        build_plan(sched, layout)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(st.data())
def test_plan_frames_respect_limits_and_rates(data):
    class L:
        pass

    n = data.draw(st.integers(1, 30))
    max_pa = data.draw(st.floats(5_000, 200_000))
    min_pa = data.draw(st.floats(0, max_pa / 2))
    rate = data.draw(st.floats(1_000, 500_000))
    dt = data.draw(st.floats(0.002, 0.2))
    t = np.arange(n) * dt
    p = np.clip(
        data.draw(st.floats(min_pa, max_pa))
        + np.cumsum(
            np.asarray(data.draw(st.lists(st.floats(-1, 1), min_size=n, max_size=n))) * rate * dt
        ),
        min_pa,
        max_pa,
    )

    layout = L()
    layout.path = "layout.yaml"
    layout.line_of = lambda key: None
    layout.layout = L()
    layout.layout.pressure = L()
    (
        layout.layout.pressure.min_pa,
        layout.layout.pressure.max_pa,
        layout.layout.pressure.max_rate_pa_s,
    ) = min_pa, max_pa, rate
    iab = L()
    iab.id, iab.valve = "a", 3
    layout.layout.iabs = [iab]
    sched = L()
    sched.path, sched.ids, sched.t_s, sched.pressures_pa, sched.lines = (
        None,
        ("a",),
        t,
        p[:, None],
        tuple(range(n)),
    )
    plan = build_plan(sched, layout, channels=6, rig_limits_pa=[10**6] * 6)
    w = np.array([f.pressures_pa for f in plan.frames], dtype=float)
    tt = np.array([f.t_s for f in plan.frames])
    assert w.shape[1] == 6 and np.all(w[:, [0, 1, 2, 4, 5]] == 0)
    sched_rows = np.array([f.phase == "schedule" for f in plan.frames])
    assert np.all(w[sched_rows, 3] <= math.floor(max_pa + 1e-9)) and np.all(
        w[sched_rows, 3] >= math.ceil(min_pa - 1e-9)
    )
    assert np.all(w[:, 3] <= max_pa) and np.all(w >= 0)
    if len(tt) > 1:
        assert np.all(np.abs(np.diff(w[:, 3])) <= rate * (1 + 1e-6) * np.diff(tt) + 1.0)


def test_session_limits_are_the_layouts_rounded_down(tmp_path):
    lay = write_layout(tmp_path, max="15 psi", rate="10 psi/s")
    lim = session_limits(lay, 3)
    assert lim.limits_pa == (math.floor(15 * 6894.757293168361),) * 3
    assert lim.rate_pa_s == math.floor(10 * 6894.757293168361)
