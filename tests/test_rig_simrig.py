"""The simulated rig as a state machine on an explicit clock: protocol rules, pneumatics, faults."""

import math
import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest

from iabcli.rig import protocol as P
from iabcli.rig.simrig import Fault, SimRig, SimRigConfig, parse_fault


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def make(**kw):
    clock = Clock()
    kw.setdefault("noise_pa", 0.0)
    kw.setdefault("channels", 3)
    kw.setdefault("watchdog_ms", 10_000)
    return SimRig(SimRigConfig(**kw), clock=clock), clock


def send(rig, frame):
    rig.receive(P.encode(frame))
    out, _drop = rig.take_output()
    if not out:
        return None
    dec = P.Decoder()
    items = dec.feed(out)
    assert len(items) == 1
    item = items[0]
    return item if isinstance(item, P.FrameError) else P.parse_reply(item)


def hello(rig):
    r = send(rig, P.hello(0, "ABCD"))
    assert isinstance(r, P.Ack) and r.hello is not None
    return r.hello


def test_hello_reports_rig_and_opens_session():
    rig, _ = make(channels=4, limit_pa=70000, watchdog_ms=250)
    info = hello(rig)
    assert info == P.HelloInfo(1, "iab-sim-1.0", rig.boot_id, 250, (70000,) * 4)
    assert rig.session and rig.state == P.IDLE


def test_commands_before_hello_are_refused_but_vent_is_not():
    rig, _ = make()
    r = send(rig, P.set_pressures(1, [1, 2, 3]))
    assert isinstance(r, P.Nak) and r.code == "NOSESSION"
    r = send(rig, P.vent(77))
    assert isinstance(r, P.Ack) and r.status.state == P.VENTED


def test_unsupported_version_is_refused():
    rig, _ = make()
    r = send(rig, P.hello(0, "AB", version=2))
    assert isinstance(r, P.Nak) and (r.code, r.detail) == ("VERSION", "1")
    assert not rig.session


def test_set_is_atomic_and_range_checked():
    rig, _ = make(limit_pa=50000)
    hello(rig)
    r = send(rig, P.set_pressures(1, [1000, 60000, 2000]))
    assert isinstance(r, P.Nak) and (r.code, r.detail) == ("RANGE", "1")
    assert rig.setpoint_pa.tolist() == [0, 0, 0]  # nothing applied
    r = send(rig, P.set_pressures(2, [1000, 2000]))
    assert isinstance(r, P.Nak) and r.code == "ARGS"
    r = send(rig, P.set_pressures(3, [1000, 50000, 2000]))
    assert isinstance(r, P.Ack) and r.status.state == P.ACTIVE
    assert rig.setpoint_pa.tolist() == [1000, 50000, 2000]


def test_sequence_rules_and_retry_dedupe():
    rig, clock = make(noise_pa=50.0)
    hello(rig)
    first = send(rig, P.set_pressures(1, [10000, 0, 0]))
    executed = rig.executed
    clock.t += 0.05
    again = send(rig, P.set_pressures(1, [10000, 0, 0]))
    # a retry of the same frame gets the cached reply (same uptime and noise sample) and
    # is not executed again
    assert again == first and rig.executed == executed
    r = send(rig, P.set_pressures(1, [20000, 0, 0]))  # same seq, different body
    assert isinstance(r, P.Nak) and (r.code, r.detail) == ("SEQ", "2")
    r = send(rig, P.read(5))  # a gap
    assert isinstance(r, P.Nak) and (r.code, r.detail) == ("SEQ", "2")
    assert rig.setpoint_pa[0] == 10000
    r = send(rig, P.read(2))
    assert isinstance(r, P.Ack)


def test_sequence_wraps_modulo_65536():
    rig, _ = make()
    rig.receive(P.encode(P.hello(65535, "AB")))
    rig.take_output()
    assert isinstance(send(rig, P.read(0)), P.Ack)


def test_hello_retry_is_not_a_new_session_but_a_new_nonce_is():
    rig, _ = make()
    a = send(rig, P.hello(0, "AB"))
    send(rig, P.set_pressures(1, [5000, 0, 0]))
    b = send(rig, P.hello(1, "CD"))
    assert isinstance(b, P.Ack) and rig.state == P.IDLE and rig.setpoint_pa.max() == 0
    assert a.hello == b.hello


def test_watchdog_vents_latches_and_needs_a_new_hello():
    rig, clock = make(watchdog_ms=200)
    hello(rig)
    send(rig, P.set_pressures(1, [20000, 0, 0]))
    clock.t += 0.199
    rig.service()
    assert rig.state == P.ACTIVE
    send(rig, P.heartbeat(2))  # feeds the watchdog
    clock.t += 0.15
    rig.service()
    assert rig.state == P.ACTIVE
    clock.t += 0.1
    rig.service()
    assert (rig.state, rig.reason) == (P.VENTED, "WDOG")
    vent = [e for e in rig.events if e.kind == "vent"][-1]
    assert vent.t == pytest.approx(100.0 + 0.199 + 0.2)  # fired at its deadline
    r = send(rig, P.set_pressures(3, [1000, 0, 0]))
    assert isinstance(r, P.Nak) and (r.code, r.detail) == ("VENTED", "WDOG")
    r = send(rig, P.read(4))  # still readable
    assert isinstance(r, P.Ack) and r.status.reason == "WDOG"
    hello(rig)
    assert isinstance(send(rig, P.set_pressures(1, [1000, 0, 0])), P.Ack)


def test_nak_does_not_feed_the_watchdog():
    rig, clock = make(watchdog_ms=100)
    hello(rig)
    send(rig, P.set_pressures(1, [1000, 0, 0]))
    for _ in range(5):
        clock.t += 0.03
        send(rig, P.read(9))  # out of order: NAK SEQ
    rig.service()
    assert rig.reason == "WDOG"


def test_first_order_regulator_matches_closed_form():
    tau = 0.05
    rig, clock = make(time_constant_s=tau, max_slew_pa_s=1e9)
    hello(rig)
    send(rig, P.set_pressures(1, [20000, 10000, 0]))
    for dt in (0.01, 0.037, 0.2):
        clock.t += dt
        rig.service()
    t = 0.247
    assert rig.pressure_pa[0] == pytest.approx(20000 * (1 - math.exp(-t / tau)), rel=1e-9)
    assert rig.pressure_pa[1] == pytest.approx(10000 * (1 - math.exp(-t / tau)), rel=1e-9)


def test_integration_does_not_depend_on_step_size():
    a, ca = make(max_slew_pa_s=100_000)
    b, cb = make(max_slew_pa_s=100_000)
    for rig in (a, b):
        hello(rig)
        send(rig, P.set_pressures(1, [40000, 5000, 0]))
    ca.t += 0.3
    a.service()
    for _ in range(300):
        cb.t += 0.001
        b.service()
    np.testing.assert_allclose(a.pressure_pa, b.pressure_pa, rtol=1e-9, atol=1e-6)


def test_slew_limit_then_exponential():
    tau, slew = 0.05, 100_000.0
    rig, clock = make(time_constant_s=tau, max_slew_pa_s=slew)
    hello(rig)
    send(rig, P.set_pressures(1, [40000, 0, 0]))
    clock.t += 0.1
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(10000.0)  # still on the slew limit
    # linear until the error is slew*tau = 5 kPa, i.e. for 0.35 s, then exponential
    clock.t += 0.25 + 0.1
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(40000 - 5000 * math.exp(-0.1 / tau))


def test_supply_and_relief_limits():
    rig, clock = make(limit_pa=50000, supply_pa=30000, max_slew_pa_s=1e9)
    hello(rig)
    send(rig, P.set_pressures(1, [45000, 0, 0]))
    clock.t += 2.0
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(30000)  # supply limited
    rig2, clock2 = make(limit_pa=50000, relief_pa=20000, max_slew_pa_s=1e9)
    hello(rig2)
    send(rig2, P.set_pressures(1, [45000, 0, 0]))
    clock2.t += 2.0
    rig2.service()
    assert rig2.pressure_pa[0] == pytest.approx(20000)  # relief valve


def test_vent_drains_with_exhaust_time_constant():
    rig, clock = make(max_slew_pa_s=1e9, vent_time_constant_s=0.03)
    hello(rig)
    send(rig, P.set_pressures(1, [30000, 0, 0]))
    clock.t += 1.0
    send(rig, P.read(2))
    p0 = rig.pressure_pa[0]
    send(rig, P.vent(3))
    clock.t += 0.06
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(p0 * math.exp(-2.0))


def test_sensor_noise_is_seeded():
    def readings(seed):
        rig, _clock = make(noise_pa=25.0, seed=seed)
        hello(rig)
        return [send(rig, P.read(i)).status.measured_pa for i in range(1, 6)]

    assert readings(3) == readings(3)
    assert readings(3) != readings(4)
    spread = np.std(np.array(readings(5)))
    assert 5 < spread < 60


def test_fault_crc_corrupts_the_chosen_replies():
    rig, _ = make(faults=(Fault("crc", 2, count=1),))
    hello(rig)
    r = send(rig, P.read(1))
    assert isinstance(r, P.FrameError) and r.reason == "crc"
    assert isinstance(send(rig, P.read(1)), P.Ack)  # the retry gets the cached reply intact


def test_fault_stall_holds_input_while_the_watchdog_runs():
    rig, clock = make(watchdog_ms=100, faults=(Fault("stall", 3, seconds=0.5),))
    hello(rig)
    send(rig, P.set_pressures(1, [10000, 0, 0]))
    assert send(rig, P.read(2)) is None
    clock.t += 0.2
    rig.service()
    assert rig.reason == "WDOG"
    clock.t += 0.4
    rig.service()
    out, _ = rig.take_output()
    assert P.parse_reply(P.decode_line(out[:-1])).verb == P.READ  # answered after the stall


def test_fault_drop_requests_link_drop():
    rig, _ = make(faults=(Fault("drop", 2),))
    hello(rig)
    rig.receive(P.encode(P.read(1)))
    out, drop = rig.take_output()
    assert drop and out == b""


def test_fault_stuck_valve_and_failed_sensor():
    rig, clock = make(
        max_slew_pa_s=1e9, faults=(Fault("stuck", 3, channel=0), Fault("sensor", 3, channel=2))
    )
    hello(rig)
    send(rig, P.set_pressures(1, [10000, 10000, 10000]))
    clock.t += 0.5
    r = send(rig, P.set_pressures(2, [30000, 30000, 30000]))
    assert math.isnan(r.status.measured_pa[2])
    clock.t += 0.5
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(10000, rel=1e-3)  # stuck
    assert rig.pressure_pa[1] == pytest.approx(30000, rel=1e-3)
    send(rig, P.vent(3))
    clock.t += 0.5
    rig.service()
    assert rig.pressure_pa.max() < 10  # the exhaust still works


def test_fault_reboot_vents_forgets_session_and_is_silent():
    rig, clock = make(boot_s=0.2, faults=(Fault("reboot", 3),))
    hello(rig)
    old = rig.boot_id
    send(rig, P.set_pressures(1, [10000, 0, 0]))
    assert send(rig, P.read(2)) is None
    assert rig.boot_id != old and not rig.session and rig.setpoint_pa.max() == 0
    assert send(rig, P.read(2)) is None  # still booting
    clock.t += 0.25
    r = send(rig, P.read(2))
    assert isinstance(r, P.Nak) and r.code == "NOSESSION"


@pytest.mark.parametrize(
    "text, fault",
    [
        ("drop:5", Fault("drop", 5)),
        ("crc:3", Fault("crc", 3)),
        ("crc:3:2", Fault("crc", 3, count=2)),
        ("stall:4:0.5", Fault("stall", 4, seconds=0.5)),
        ("stuck:2:1", Fault("stuck", 2, channel=1)),
        ("sensor:2", Fault("sensor", 2)),
        ("reboot:9", Fault("reboot", 9)),
    ],
)
def test_parse_fault(text, fault):
    assert parse_fault(text) == fault
    assert parse_fault(fault.describe()) == fault


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "melt:3",
            "unknown fault 'melt' (expected one of drop, crc, stall, stuck, sensor, reboot)",
        ),
        ("drop", "bad fault 'drop' (expected drop:N)"),
        ("drop:0", "bad frame count in fault 'drop:0' (expected N >= 1)"),
        (
            "stall:2:-1",
            "bad argument in fault 'stall:2:-1' (expected a positive number of seconds)",
        ),
        ("stuck:2:x", "bad argument in fault 'stuck:2:x' (expected a channel >= 0)"),
    ],
)
def test_parse_fault_errors(text, message):
    with pytest.raises(ValueError) as exc:
        parse_fault(text)
    assert str(exc.value) == message


def test_invalid_frames_are_ignored_silently():
    rig, _ = make()
    rig.receive(b"$1 READ*0000\ngarbage\n")
    out, _ = rig.take_output()
    assert out == b"" and rig.invalid_frames == 2


def test_malformed_vent_still_vents():
    rig, _ = make()
    hello(rig)
    send(rig, P.set_pressures(1, [1000, 0, 0]))
    r = send(rig, P.Frame(2, P.VENT, ("oops",)))
    assert isinstance(r, P.Ack) and rig.state == P.VENTED


def test_set_checks_come_in_the_documented_order():
    rig, _ = make(limit_pa=50000)
    hello(rig)
    send(rig, P.vent(1))
    assert (send(rig, P.Frame(2, P.SET, ("1", "2"))).code) == "ARGS"
    assert (send(rig, P.Frame(3, P.SET, ("1", "x", "2"))).detail) == "1"
    assert (send(rig, P.set_pressures(4, [1, 2, 60000])).code) == "RANGE"
    assert (send(rig, P.set_pressures(5, [1, 2, 3])).code) == "VENTED"
    assert isinstance(send(rig, P.read(6)), P.Ack)
