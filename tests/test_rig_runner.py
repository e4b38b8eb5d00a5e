"""The runner: plan checks, limits never exceeded (property), readback faults, signals, vent.

Runs here use a simulated clock: the rig, the session and the pacing all read one fake clock that
``sleep`` advances, so whole schedules play in milliseconds and deterministically.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import itertools
import signal

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rig_fixtures import (
    KEY,
    DirectLink,
    FakeClock,
    frame_body,
    ramp_schedule,
    write_layout,
    write_sched,
)

from iabcli.errors import InputError, RigFault
from iabcli.layout.schedule import read_schedule
from iabcli.rig import protocol as P
from iabcli.rig.driver import RigSession
from iabcli.rig.hold import BeamHold
from iabcli.rig.runlog import RunLog
from iabcli.rig.runner import RunOptions, run_session
from iabcli.rig.simrig import Fault, FaultKind, SimRig, SimRigConfig


def play(layout, schedule, *, rig_cfg=None, options=RunOptions(), hold=None, on_sleep=None):
    clock = FakeClock()
    rig = SimRig(rig_cfg or SimRigConfig(noise_pa=10.0), KEY, clock=lambda: clock.t)
    session = RigSession(
        DirectLink(rig, clock),
        log=RunLog(None),
        clock=clock,
        reply_timeout_s=options.reply_timeout_s,
        retries=options.retries,
        max_frame_errors=options.max_frame_errors,
    )
    sleep = clock.sleep
    if on_sleep is not None:

        def sleep(dt):
            on_sleep(clock.t)
            clock.sleep(dt)

    try:
        summary = run_session(
            session,
            KEY,
            layout,
            schedule,
            log=session.log,
            options=options,
            hold=hold,
            clock=clock,
            sleep=sleep,
        )
        exc = None
    except RigFault as e:
        summary, exc = e.summary, e
    except InputError as e:  # refused against the rig's limits after the handshake
        summary, exc = None, e
    return summary, exc, rig, session.log.records


def sent_sets(rig):
    out = []
    for _, raw in rig.received:
        _seq, verb, fields = frame_body(raw)
        if verb == "SET":
            out.append([int(x) for x in fields])
    return np.array(out)


@pytest.fixture
def layout(tmp_path):
    return write_layout(tmp_path)


def test_clean_run_plays_every_frame_and_ends_vented(tmp_path, layout):
    t, p = ramp_schedule()
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    s, exc, rig, log = play(layout, sched)
    assert exc is None and s.outcome == "completed" and s.exit_code == 0
    assert s.frames_played == s.frames_planned == 20 + 61 and s.frames_skipped == 0
    assert s.vent_confirmed and rig.state == P.State.VENTED and rig.reason == "HOST"
    assert s.max_readback_error_pa["left"] < 500
    assert set(s.max_tracking_error_pa) == {"left", "right", "temple"}
    events = [r["event"] for r in log]
    assert events[-2:] == ["vent", "summary"]
    last_cmd = [r for r in log if r["event"] == "command"][-1]
    assert last_cmd["verb"] == "VENT"
    # the frames the rig received in the session are exactly the commands logged, in order
    assert [raw.decode().strip() for _, raw in rig.received] == [
        r["frame"] for r in log if r["event"] == "command" and r["verb"] not in ("HELLO", "AUTH")
    ]
    assert [r["verb"] for r in log if r["event"] == "command"][:2] == ["HELLO", "AUTH"]
    # the session carried the layout's limits (50 kPa, 100 kPa/s), tighter than the rig's
    assert s.rig["limits_pa"] == [50000] * 3 and s.rig["rate_pa_s"] == 100_000


def test_heartbeats_keep_a_sparse_schedule_alive(tmp_path, layout):
    t = np.array([0.0, 1.0, 2.0])
    p = np.full((3, 3), 10000.0)
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    s, exc, rig, _log = play(layout, sched, rig_cfg=SimRigConfig(watchdog_ms=200, noise_pa=0.0))
    assert exc is None, exc
    assert s.heartbeats >= 0.9 * 2.0 / 0.05  # every quarter watchdog (50 ms) for 2 s
    times = np.array([t for t, _ in rig.received])
    assert np.diff(times).max() < 0.06
    assert not [e for e in rig.events if e.reason == "WATCHDOG"]


def test_stuck_valve_faults_on_readback_and_vents(tmp_path, layout):
    t, p = ramp_schedule(duration_s=1.5, slope_kpa_s=(20.0, 0.0, 0.0))
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    cfg = SimRigConfig(noise_pa=0.0, faults=(Fault(FaultKind.STUCK, 40, channel=0),))
    s, exc, rig, log = play(
        layout, sched, rig_cfg=cfg, options=RunOptions(tolerance_pa=2000, settle_s=0.2)
    )
    assert isinstance(exc, RigFault) and exc.exit_code == 3
    assert s.fault_kind == "readback"
    assert "readback out of tolerance on IAB 'left' (channel 0)" in s.fault
    assert s.vent_confirmed and rig.state == P.State.VENTED
    assert [r for r in log if r["event"] == "command"][-1]["verb"] == "VENT"


def test_failed_sensor_faults_and_vent_is_reported_unverifiable(tmp_path, layout):
    t, p = ramp_schedule()
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    cfg = SimRigConfig(noise_pa=0.0, faults=(Fault(FaultKind.SENSOR, 30, channel=1),))
    s, _exc, _rig, log = play(layout, sched, rig_cfg=cfg)
    assert (
        s.fault_kind == "sensor" and "pressure sensor failed on IAB 'temple' (channel 1)" in s.fault
    )
    assert s.vent_acked and not s.vent_confirmed
    vent = [r for r in log if r["event"] == "vent"][-1]
    assert vent["unverifiable_channels"] == [1]


def test_sigterm_mid_run_vents_and_exits_3(tmp_path, layout):
    t, p = ramp_schedule()
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    fired = []

    def on_sleep(now):
        if not fired and now > 1000.4:
            fired.append(now)
            os.kill(os.getpid(), signal.SIGTERM)

    old = signal.getsignal(signal.SIGTERM)
    s, exc, rig, _log = play(layout, sched, on_sleep=on_sleep)
    assert signal.getsignal(signal.SIGTERM) is old  # handler restored
    assert (
        isinstance(exc, RigFault)
        and s.outcome == "interrupted"
        and s.fault == "interrupted by SIGTERM"
    )
    assert s.vent_confirmed and rig.state == P.State.VENTED
    assert 0 < s.frames_played < s.frames_planned


def test_beam_hold_transitions(tmp_path, layout):
    t, p = ramp_schedule()
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    hold = BeamHold(None)
    _s, _exc, _rig, log = play(layout, sched, hold=hold)
    states = [
        line.split()[1] + ":" + (line.split("reason=")[1].split()[0] if "reason=" in line else "")
        for line in hold.lines
    ]
    assert states[0] == "HOLD:start" and states[1] == "RESUME:" and states[-1] == "HOLD:end"
    assert [r for r in log if r["event"] == "hold"] == []  # logging is the CLI's on_line hook


# ---------------------------------------------------------------------------------------------
# Property: over random schedules, valid or not, nothing outside the limits ever reaches the rig.


@settings(
    derandomize=True,
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(st.data())
def test_nothing_above_the_limits_is_ever_sent(tmp_path_factory, data):
    tmp = tmp_path_factory.mktemp("prop")
    max_kpa = data.draw(st.sampled_from([30.0, 50.0, 80.0]), label="layout max")
    rate_kpa = data.draw(st.sampled_from([20.0, 100.0, 400.0]), label="rate")
    layout = write_layout(tmp, max=f"{max_kpa} kPa", rate=f"{rate_kpa} kPa/s")
    rig_limit = data.draw(st.sampled_from([25_000, 50_000, 120_000]), label="rig limit")
    n = data.draw(st.integers(1, 25), label="rows")
    dt = data.draw(st.sampled_from([0.01, 0.02, 0.05]), label="dt")
    t = np.arange(n) * dt
    step = st.one_of(st.sampled_from([-1.2, -0.5, 0.0, 0.5, 1.0, 1.2]), st.floats(-1.5, 1.5))
    steps = data.draw(st.lists(st.lists(step, min_size=3, max_size=3), min_size=n, max_size=n))
    frac = st.one_of(st.sampled_from([0.0, 0.3, 0.6, 0.9, 0.99, 1.1]), st.floats(0, 1.2))
    start = [max_kpa * f for f in data.draw(st.lists(frac, min_size=3, max_size=3))]
    p = 1000 * (np.asarray(start)[None, :] + np.cumsum(np.asarray(steps) * rate_kpa * dt, axis=0))
    if data.draw(st.booleans(), label="keep within the layout"):
        # clipping a walk never steepens it; what is left to refuse is the rig's limit
        p = np.clip(p / 1.5, 0, 1000 * max_kpa)
    path = write_sched(tmp, layout, t, p)
    try:
        sched = read_schedule(path, layout)
    except InputError:
        invalid.append(1)
        return  # refused before any rig exists: nothing sent
    cfg = SimRigConfig(noise_pa=0.0, limit_pa=rig_limit, watchdog_ms=10_000)
    _s, exc, rig, _log = play(layout, sched, rig_cfg=cfg)
    sets = sent_sets(rig)
    if isinstance(exc, InputError):
        refused.append(1)
        assert sets.size == 0 and "above the rig's limit" in str(exc)
        assert rig.state == P.State.VENTED  # the handshake, then VENT: nothing else
        return
    played.append(1)
    assert exc is None, exc
    assert sets.min() >= 0 and sets.max() <= min(max_kpa * 1000, rig_limit)
    assert rig.invalid_frames == 0


refused, played, invalid = [], [], []


def test_property_exercised_both_branches():
    # guards the property test above against vacuity (it runs first, in file order)
    assert refused and played and invalid, (len(refused), len(played), len(invalid))


def test_a_failing_log_stops_the_run_vents_and_records_every_frame_sent(tmp_path, layout):
    t, p = ramp_schedule()
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    clock = FakeClock()
    rig = SimRig(SimRigConfig(noise_pa=0.0), KEY, clock=lambda: clock.t)

    class DiskFull(RunLog):
        def write(self, event, **kw):
            if self.count >= 60:
                raise OSError(28, "No space left on device")
            return super().write(event, **kw)

    log = DiskFull(None)
    session = RigSession(DirectLink(rig, clock), log=log, clock=clock)
    with pytest.raises(RigFault) as exc:
        run_session(session, KEY, layout, sched, log=log, clock=clock, sleep=clock.sleep)
    s = exc.value.summary
    assert str(exc.value).startswith("run log write failed (No space left on device)")
    assert str(exc.value).endswith("all channels vented (vent confirmed)")
    assert s.vent_confirmed and s.log_error == "No space left on device"
    sent = [raw.decode().strip() for _, raw in rig.received]
    logged = [r["frame"] for r in log.records if r["event"] == "command"][2:]  # after HELLO/AUTH
    # nothing sent goes unrecorded: every frame is in the log or reported as sent unlogged
    assert sent == logged + s.unlogged_frames
    assert s.unlogged_frames and all(" VENT*" in f for f in s.unlogged_frames)
    assert rig.state == P.State.VENTED


def test_transient_excursions_hold_and_resume_the_beam(tmp_path, layout):
    t, p = ramp_schedule()
    sched = read_schedule(write_sched(tmp_path, layout, t, p), layout)
    hold = BeamHold(None)
    cfg = SimRigConfig(noise_pa=800.0, seed=7)  # noisy sensor: readings cross 1 kPa now and then
    _s, exc, _rig, _log = play(
        layout,
        sched,
        rig_cfg=cfg,
        hold=hold,
        options=RunOptions(tolerance_pa=20_000, hold_tolerance_pa=1000),
    )
    assert exc is None, exc
    states = [line.split()[1] for line in hold.lines]
    reasons = [line.split("reason=")[1].split()[0] for line in hold.lines if "reason=" in line]
    assert states.count("RESUME") >= 2 and "tolerance" in reasons
    assert all(a != b for a, b in itertools.pairwise(states))  # strictly alternating transitions
    assert states[-1] == "HOLD" and reasons[-1] == "end"


def test_workflow_prepare_dry_run_and_run_on_the_in_process_rig(tmp_path, layout):
    from iabcli.rig.runner import RunResult, dry_run, prepare_run, run_schedule

    t, p = ramp_schedule()
    path = write_sched(tmp_path, layout, t, p)
    prepared = prepare_run(path, layout.path, rig_url=None)
    d = dry_run(prepared)
    rec = d.as_record()
    assert rec["channels"] == 3 and len(rec["frames"]) == 2 + 81 + 1
    assert rec["frames"][1]["frame"] == "$1 AUTH 3 50000 50000 50000 100000 <tag>*<CRC>"
    result = run_schedule(prepared, log_path=tmp_path / "run.jsonl")
    assert isinstance(result, RunResult)
    r = result.as_record()
    assert r["outcome"] == "completed" and r["vent_confirmed"] and r["log"].endswith("run.jsonl")
    assert r["unlogged_frames"] == [] and r["log_error"] is None
    with pytest.raises(AttributeError):
        result.summary.outcome = "x"  # frozen
