"""The simulated rig as a state machine on an explicit clock: protocol v2 rules (handshake,
MACs, replay, link binding, one controller, auth timeout, session limits, over-pressure vent,
bounded input), pneumatics and fault injection."""

import math
import os
import re

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest

from iabcli.rig import auth as A
from iabcli.rig import protocol as P
from iabcli.rig.simrig import Fault, FaultKind, SimRig, SimRigConfig, parse_fault

KEY = bytes(range(32))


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
    kw.setdefault("auth_timeout_s", 1000.0)
    return SimRig(SimRigConfig(**kw), KEY, clock=clock), clock


class Host:
    """One link to the rig, speaking v2 by hand."""

    def __init__(self, rig, key=KEY):
        self.rig, self.key = rig, key
        self.link = rig.open_link("test")
        self.ks = None
        self.seq = 1
        self.closed = None

    def raw(self, data):
        self.rig.receive(self.link, data)
        return self.output()

    def output(self):
        out = self.rig.take_output().get(self.link, (b"", None))
        if out[1] is not None:
            self.closed = out[1]
            self.rig.close_link(self.link, out[1])
        return out[0]

    def hello(self):
        self.hn = A.new_nonce()
        out = self.raw(P.encode(P.hello(self.hn)))
        if not out:
            return None
        return P.parse_challenge(P.decode_line(out[:-1]))

    def auth(self, rn, limits=None, key=None):
        limits = limits or P.SessionLimits((50000,) * self.rig.config.channels, 100_000)
        out = self.raw(P.encode(A.auth_frame(key or self.key, rn, self.hn, limits)))
        if not out:
            return None
        self.ks = A.session_key(self.key, rn, self.hn)
        return P.parse_reply(P.decode_line(out[:-1], self.ks, P.Sender.RIG)).session

    def open(self, limits=None):
        rn = self.hello()
        assert rn is not None
        info = self.auth(rn, limits)
        assert info is not None
        return info

    def send(self, frame):
        out = self.raw(P.encode(frame, self.ks, P.Sender.HOST))
        if not out:
            return None
        return P.parse_reply(P.decode_line(out[:-1], self.ks, P.Sender.RIG))

    def next(self):
        self.seq += 1
        return self.seq


# -- handshake ------------------------------------------------------------------------------


def test_handshake_reports_effective_limits_and_vents():
    rig, _ = make(channels=4, limit_pa=70000, watchdog_ms=250, rate_limit_pa_s=50_000)
    h = Host(rig)
    info = h.open(P.SessionLimits((60000, 80000, 70000, 10000), 90_000))
    assert info == P.SessionInfo(
        "iab-sim-2.0", rig.boot_id, 250, (60000, 70000, 70000, 10000), 50_000
    )
    assert rig.session is not None and rig.state == P.State.IDLE and rig.vented


def test_challenge_discloses_only_a_fresh_nonce():
    rig, _ = make()
    seen = set()
    for _ in range(5):
        h = Host(rig)
        out = h.raw(P.encode(P.hello(A.new_nonce())))
        frame = P.decode_line(out[:-1])
        assert frame.verb == "CHALLENGE" and frame.fields[0] == "2" and len(frame.fields) == 2
        seen.add(frame.fields[1])
    assert len(seen) == 5


def test_retransmitted_hello_gets_the_same_challenge():
    rig, _ = make()
    h = Host(rig)
    rn = h.hello()
    again = h.raw(P.encode(P.hello(h.hn)))
    assert P.parse_challenge(P.decode_line(again[:-1])) == rn
    assert h.hello() != rn  # a new HELLO (new hn): a new nonce


def test_commands_without_a_session_get_silence():
    rig, _ = make()
    h = Host(rig)
    guesses = [
        P.encode(P.set_pressures(2, [1, 2, 3]), bytes(32)),
        P.encode(P.vent(77), bytes(32)),
        b"$74 READ*" + b"%04X" % P.crc16(b"74 READ") + b"\n",
        P.encode(P.Frame(0, "HELLO", ("1", "1A2B3C4D"))),  # v1 HELLO
        P.encode(P.Frame(0, "HELLO", ("3", A.new_nonce()))),
    ]
    for g in guesses:
        assert h.raw(g) == b""
    assert rig.session is None and rig.discarded == len(guesses)


def test_wrong_key_auth_is_silent_and_three_close_the_link():
    rig, _ = make()
    h = Host(rig, key=bytes(32))
    for _i in range(3):
        rn = h.hello()
        assert rn is not None
        assert h.auth(rn) is None
        assert rig.session is None
    assert h.closed == "3 bad AUTHs"


def test_a_challenge_is_consumed_by_its_first_auth():
    rig, _ = make()
    h = Host(rig)
    rn = h.hello()
    bad = A.auth_frame(bytes(32), rn, h.hn, P.SessionLimits((1000,) * 3, 1000))
    assert h.raw(P.encode(bad)) == b""
    assert h.auth(rn) is None  # the right tag, but the challenge is gone: a new HELLO is needed
    assert h.open() is not None


def test_auth_with_more_channels_than_the_rig_is_refused_fewer_accepted():
    rig, _ = make(channels=3)
    h = Host(rig)
    rn = h.hello()
    assert h.auth(rn, P.SessionLimits((1000,) * 4, 1000)) is None
    info = h.open(P.SessionLimits((1000, 2000), 1000))
    assert info.channels == 2
    r = h.send(P.set_pressures(h.next(), [500, 600]))
    assert isinstance(r, P.Ack) and r.status.state == P.State.ACTIVE
    assert rig.setpoint_pa.tolist() == [500, 600, 0]  # channel 2 stays vented


def test_retransmitted_auth_gets_the_cached_ack():
    rig, _ = make()
    h = Host(rig)
    rn = h.hello()
    frame = P.encode(A.auth_frame(KEY, rn, h.hn, P.SessionLimits((1000,) * 3, 1000)))
    first = h.raw(frame)
    assert first and h.raw(b"\n" + frame) == first


# -- one controller, link binding -----------------------------------------------------------


CHALLENGE_RE = rb"\$0 CHALLENGE 2 [0-9A-F]{32}\*[0-9A-F]{4}\n"


def stranger_view(rig, session_ks=None):
    """What a peer without the key sees on a new link, reply by reply (nonces blanked): guessed
    frames, HELLO, a wrong-key AUTH and a SET under the K_s it would give, three times; a frame
    MAC'd with the real session key (``session_ks``), too. Returns the view and the nonces."""
    s = Host(rig, key=bytes(32))
    guesses = [
        P.encode(P.read(74), bytes(32)),
        P.encode(P.set_pressures(3, [9, 9, 9]), session_ks or bytes(32)),
        P.encode(P.vent(rig.session.window.last_seq + 1 if rig.session else 5), bytes(32)),
        b"$2 READ*" + b"%04X" % P.crc16(b"2 READ") + b"\n",
    ]
    view, nonces = [], []
    for g in guesses:
        view.append(s.raw(g))
    for _ in range(3):
        s.hn = A.new_nonce()
        out = s.raw(P.encode(P.hello(s.hn)))
        if re.fullmatch(CHALLENGE_RE, out):
            nonces.append(P.parse_challenge(P.decode_line(out[:-1])))
            view.append(b"CHALLENGE")
        else:
            view.append(out)
        rn = nonces[-1] if nonces else A.new_nonce()
        bad = A.auth_frame(bytes(32), rn, s.hn, P.SessionLimits((120_000,) * 3, 10**6))
        view.append(s.raw(P.encode(bad)))
        ks = A.session_key(bytes(32), rn, s.hn)
        view.append(s.raw(P.encode(P.set_pressures(2, [110_000] * 3), ks)))
    view.append(s.closed)
    return view, nonces


def test_a_strangers_view_is_the_same_whether_or_not_a_session_is_active():
    rig, clock = make()
    idle, n_idle = stranger_view(rig)
    assert idle == [b""] * 4 + [b"CHALLENGE", b"", b""] * 3 + ["3 bad AUTHs"]
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [1000, 2000, 3000]))
    clock.t += 0.2
    deadline, last_seq = rig.watchdog_deadline, rig.session.window.last_seq
    busy, n_busy = stranger_view(rig, h.ks)  # a decoy CHALLENGE: the same view
    assert busy == idle
    assert len(set(n_idle + n_busy)) == 6  # every nonce fresh
    # the session was not disturbed in any way
    assert rig.session.link == h.link and rig.state == P.State.ACTIVE
    assert rig.watchdog_deadline == deadline and rig.session.window.last_seq == last_seq
    assert rig.setpoint_pa.tolist() == [1000, 2000, 3000]
    r = h.send(P.read(h.next()))
    assert isinstance(r, P.Ack) and r.status.state == P.State.ACTIVE
    h.send(P.vent(h.next()))
    rig.close_link(h.link)
    after, _ = stranger_view(rig)
    assert after == idle


def test_a_key_holder_on_a_second_link_gets_a_macd_busy_and_no_session():
    rig, _ = make()
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [1000, 2000, 3000]))
    other = Host(rig)
    rn = other.hello()
    assert rn is not None  # a decoy, indistinguishable from a real challenge
    auth = P.encode(A.auth_frame(KEY, rn, other.hn, P.SessionLimits((50000,) * 3, 100_000)))
    out = other.raw(auth)
    ks = A.session_key(KEY, rn, other.hn)
    assert P.parse_reply(P.decode_line(out[:-1], ks, P.Sender.RIG)) == P.Nak(
        1, "AUTH", P.NakCode.BUSY
    )
    with pytest.raises(P.FrameError):
        P.decode_line(out[:-1], bytes(32), P.Sender.RIG)  # unreadable without the key
    assert other.raw(b"\n" + auth) == out  # a retransmission: the same NAK, byte for byte
    assert rig.session.link == h.link and other.link != h.link and other.closed is None
    assert other.raw(P.encode(P.set_pressures(2, [9, 9, 9]), ks)) == b""  # no session there
    for g in (P.encode(P.read(3), bytes(32)), P.encode(P.set_pressures(9, [9, 9, 9]), h.ks)):
        assert other.raw(g) == b""  # even a frame MAC'd with the real K_s: wrong link
    r = h.send(P.read(h.next()))
    assert isinstance(r, P.Ack) and r.status.state == P.State.ACTIVE
    assert rig.setpoint_pa.tolist() == [1000, 2000, 3000]
    assert [e.reason for e in rig.events if e.kind == "auth"] == ["busy"]
    # a challenge issued during the session is a real one: once the session ends, it works
    rn2 = other.hello()
    rig.close_link(h.link)
    assert other.auth(rn2) is not None and rig.session.link == other.link


def test_the_spec_busy_vector_is_reproduced(monkeypatch):
    import re as _re
    from pathlib import Path

    spec = (Path(__file__).resolve().parent.parent / "docs" / "rig-protocol.md").read_text()
    hn = _re.search(r"\| host nonce hn \| `([0-9A-F]+)`", spec).group(1)
    rn = _re.search(r"\| rig nonce rn \| `([0-9A-F]+)`", spec).group(1)
    busy = _re.search(r"another link holds a session \(§7.2\) \| `([^`]+)`", spec).group(1)
    rig, _ = make(channels=4)
    Host(rig).open()
    other = Host(rig)
    rig._random = lambda n: bytes.fromhex(rn)[:n]
    other.hn = hn
    assert other.raw(P.encode(P.hello(hn))) == P.encode(P.challenge(rn))
    limits = P.SessionLimits((100000, 100000, 80000, 100000), 20000)
    assert other.raw(P.encode(A.auth_frame(KEY, rn, hn, limits))) == busy.encode() + b"\n"


def test_closing_the_session_link_vents_at_once_and_ends_the_session():
    rig, clock = make()
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [20000, 20000, 20000]))
    clock.t += 0.3
    rig.close_link(h.link, "closed by the peer")
    assert rig.session is None and rig.vented
    vent = rig.vents()[-1]
    assert vent.reason == P.VentReason.LINK and vent.t == clock.t
    other = Host(rig)
    assert other.open() is not None  # a new handshake, and the old K_s is useless
    assert other.raw(P.encode(P.set_pressures(9, [1, 1, 1]), h.ks)) == b""


def test_a_new_hello_on_the_session_link_vents_and_restarts():
    rig, _ = make()
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [5000, 0, 0]))
    assert h.hello() is not None
    assert rig.session is None and rig.vents()[-1].reason == P.VentReason.NEWSESSION


def test_unauthenticated_links_are_closed_after_the_auth_timeout():
    rig, clock = make(auth_timeout_s=1.0)
    squat = Host(rig)
    clock.t += 0.9
    rig.service()
    assert squat.output() == b"" and squat.closed is None
    clock.t += 0.2
    rig.service()
    squat.output()
    assert squat.closed.startswith("no AUTH within 1000 ms")


def test_watchdog_vents_ends_the_session_and_closes_the_link():
    rig, clock = make(watchdog_ms=200)
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [5000, 0, 0]))
    clock.t += 0.25
    rig.service()
    h.output()
    assert rig.session is None and rig.vents()[-1].reason == P.VentReason.WATCHDOG
    assert h.closed == "watchdog: session ended"


# -- commands -------------------------------------------------------------------------------


def test_set_is_atomic_and_checked_against_the_session_limits():
    rig, _ = make(limit_pa=120_000)
    h = Host(rig)
    h.open(P.SessionLimits((103_400, 103_400, 50_000), 100_000))
    r = h.send(P.set_pressures(h.next(), [1000, 110_000, 2000]))
    assert isinstance(r, P.Nak) and (r.code, r.detail) == (P.NakCode.RANGE, "1")
    r = h.send(P.set_pressures(h.next(), [1000, 1000, 50_001]))
    assert isinstance(r, P.Nak) and (r.code, r.detail) == (P.NakCode.RANGE, "2")
    assert rig.setpoint_pa.tolist() == [0, 0, 0]  # nothing applied
    r = h.send(P.set_pressures(h.next(), [1000, 2000]))
    assert isinstance(r, P.Nak) and (r.code, r.detail) == (P.NakCode.ARGS, "3")
    r = h.send(P.set_pressures(h.next(), [1000, 103_400, 2000]))
    assert isinstance(r, P.Ack) and r.status.state == P.State.ACTIVE


def test_replay_and_stale_frames_are_discarded_silently():
    rig, _ = make()
    h = Host(rig)
    h.open()
    sent = []
    for _ in range(4):
        f = P.set_pressures(h.next(), [1000 * h.seq, 0, 0])
        sent.append(P.encode(f, h.ks, P.Sender.HOST))
        assert isinstance(h.send(f), P.Ack)
    before = rig.setpoint_pa.tolist()
    for raw in sent[:-1]:
        assert h.raw(raw) == b""  # replayed on the session's own link: stale
    assert rig.setpoint_pa.tolist() == before
    # the exact last command: the cached reply, byte for byte, not executed again
    executed = rig.executed
    again = h.raw(sent[-1])
    assert again and rig.executed == executed
    # seq may skip; it must only increase
    h.seq += 10
    assert isinstance(h.send(P.read(h.next())), P.Ack)


def test_vent_latches_and_set_after_vent_is_refused():
    rig, _ = make()
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [1000, 0, 0]))
    r = h.send(P.Frame(h.next(), "VENT", ("junk",)))  # fields ignored: a VENT still vents
    assert r.status.state == P.State.VENTED and r.status.reason == P.VentReason.HOST
    r = h.send(P.set_pressures(h.next(), [1, 1, 1]))
    assert isinstance(r, P.Nak) and (r.code, r.detail) == (P.NakCode.VENTED, "HOST")
    assert isinstance(h.send(P.Frame(h.next(), "XYZ")), P.Nak)


def test_set_checks_come_in_the_documented_order():
    rig, _ = make()
    h = Host(rig)
    h.open()
    h.send(P.vent(h.next()))
    r = h.send(P.Frame(h.next(), "SET", ("1", "x")))
    assert (r.code, r.detail) == (P.NakCode.ARGS, "3")
    r = h.send(P.Frame(h.next(), "SET", ("1", "x", "2")))
    assert (r.code, r.detail) == (P.NakCode.ARGS, "1")
    r = h.send(P.set_pressures(h.next(), [1, 999_999, 1]))
    assert (r.code, r.detail) == (P.NakCode.RANGE, "1")
    r = h.send(P.set_pressures(h.next(), [1, 1, 1]))
    assert r.code == P.NakCode.VENTED


def test_nak_does_not_feed_the_watchdog():
    rig, clock = make(watchdog_ms=100)
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [1000, 0, 0]))
    for _ in range(3):
        clock.t += 0.04
        h.send(P.set_pressures(h.next(), [999_999, 0, 0]))
    rig.service()
    assert rig.vents()[-1].reason == P.VentReason.WATCHDOG


# -- over-pressure, sensor, bounded input ---------------------------------------------------


def test_overpressure_vents_after_50_ms_whatever_the_host_says():
    rig, clock = make(limit_pa=120_000, faults=(Fault(FaultKind.SURGE, 4, channel=1),))
    h = Host(rig)
    h.open(P.SessionLimits((50_000,) * 3, 1_000_000))  # frames 1 (HELLO), 2 (AUTH)
    h.send(P.set_pressures(h.next(), [10_000, 10_000, 0]))
    h.send(P.read(h.next()))  # frame 4: channel 1's regulator fails open
    t_over = None
    for _ in range(400):
        clock.t += 0.002
        rig.service()
        if t_over is None and rig.pressure_pa[1] > 55_000:
            t_over = clock.t
        if rig.vented:
            break
        h.send(P.heartbeat(h.next()))  # the host keeps the session alive: it must not matter
    assert rig.vents()[-1].reason == P.VentReason.OVERPRESSURE
    assert 0.05 < clock.t - t_over <= 0.05 + 0.004
    r = h.send(P.read(h.next()))
    assert r.status.state == P.State.VENTED and r.status.reason == P.VentReason.OVERPRESSURE


def test_failed_sensor_while_active_vents():
    rig, _ = make(faults=(Fault(FaultKind.SENSOR, 3, channel=2),))
    h = Host(rig)
    h.open()
    r = h.send(P.set_pressures(h.next(), [1000, 0, 0]))  # frame 3
    assert math.isnan(r.status.measured_pa[2])
    rig.service()
    assert rig.vents()[-1].reason == P.VentReason.SENSOR


def test_input_is_bounded_while_stalled():
    rig, clock = make(faults=(Fault(FaultKind.STALL, 3, seconds=5.0),))
    h = Host(rig)
    h.open()
    h.send(P.read(h.next()))  # frame 3 stalls the firmware
    for _ in range(500):
        rig.receive(h.link, b"x" * 100_000)  # 50 MB
    assert rig.buffered_bytes() <= P.MAX_BUFFER_BYTES
    clock.t += 6
    rig.service()


def test_input_is_bounded_before_authentication():
    rig, _ = make()
    links = [rig.open_link() for _ in range(4)]
    for lid in links:
        for _ in range(100):
            rig.receive(lid, b"$" + b"A" * 65_535)
    assert rig.buffered_bytes() <= 4 * P.MAX_BUFFER_BYTES


# -- pneumatics ------------------------------------------------------------------------------


def _pressurise(rig, values, limits=None):
    h = Host(rig)
    h.open(limits or P.SessionLimits((50000,) * 3, P.MAX_RATE_PA_S))
    h.send(P.set_pressures(h.next(), values))
    return h


def test_first_order_regulator_matches_closed_form():
    tau = 0.05
    rig, clock = make(time_constant_s=tau, max_slew_pa_s=1e9, rate_limit_pa_s=P.MAX_RATE_PA_S)
    _pressurise(rig, [20000, 10000, 0])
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
        _pressurise(rig, [40000, 5000, 0])
    ca.t += 0.3
    a.service()
    for _ in range(300):
        cb.t += 0.001
        b.service()
    np.testing.assert_allclose(a.pressure_pa, b.pressure_pa, rtol=1e-9, atol=1e-6)


def test_session_rate_limit_then_exponential():
    tau = 0.05
    rig, clock = make(time_constant_s=tau, max_slew_pa_s=1e9)
    _pressurise(rig, [40000, 0, 0], P.SessionLimits((50000,) * 3, 100_000))
    clock.t += 0.1
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(10000.0)  # slewed at the session's rate
    # linear until the error is rate*tau = 5 kPa, i.e. for 0.35 s, then exponential
    clock.t += 0.25 + 0.1
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(40000 - 5000 * math.exp(-0.1 / tau))


def test_supply_and_relief_limits():
    rig, clock = make(limit_pa=50000, supply_pa=30000, max_slew_pa_s=1e9)
    _pressurise(rig, [45000, 0, 0])
    clock.t += 2.0
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(30000)  # supply limited
    rig2, clock2 = make(limit_pa=50000, relief_pa=20000, max_slew_pa_s=1e9)
    _pressurise(rig2, [45000, 0, 0])
    clock2.t += 2.0
    rig2.service()
    assert rig2.pressure_pa[0] == pytest.approx(20000)  # relief valve


def test_vent_drains_with_exhaust_time_constant():
    rig, clock = make(max_slew_pa_s=1e9, vent_time_constant_s=0.03, rate_limit_pa_s=10**7)
    h = _pressurise(rig, [30000, 0, 0], P.SessionLimits((50000,) * 3, 10**7))
    clock.t += 1.0
    h.send(P.read(h.next()))
    p0 = rig.pressure_pa[0]
    h.send(P.vent(h.next()))
    clock.t += 0.06
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(p0 * math.exp(-2.0))


def test_sensor_noise_is_seeded():
    def readings(seed):
        rig, _clock = make(noise_pa=25.0, seed=seed)
        h = Host(rig)
        h.open()
        return [h.send(P.read(h.next())).status.measured_pa for _ in range(5)]

    assert readings(3) == readings(3)
    assert readings(3) != readings(4)
    assert 5 < np.std(np.array(readings(5))) < 60


# -- faults ---------------------------------------------------------------------------------


def test_fault_crc_corrupts_the_chosen_replies():
    rig, _ = make(faults=(Fault(FaultKind.CRC, 3, count=1),))
    h = Host(rig)
    h.open()
    with pytest.raises(P.FrameError, match="mac"):
        h.send(P.read(h.next()))
    assert isinstance(h.send(P.read(h.next())), P.Ack)


def test_fault_drop_closes_the_link_and_the_rig_vents():
    rig, _ = make(faults=(Fault(FaultKind.DROP, 4),))
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [1000, 0, 0]))
    assert h.send(P.read(h.next())) is None
    assert h.closed and rig.session is None
    assert rig.vents()[-1].reason == P.VentReason.LINK


def test_fault_reboot_vents_ends_the_session_and_is_silent():
    rig, _clock = make(faults=(Fault(FaultKind.REBOOT, 4),), boot_s=0.2)
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [1000, 0, 0]))
    boot = rig.boot_id
    assert h.send(P.read(h.next())) is None
    assert rig.session is None and rig.boot_id != boot
    assert rig.vents()[-1].reason == P.VentReason.BOOT
    assert h.closed == "rig rebooted"


def test_fault_stuck_regulator_still_vents():
    rig, clock = make(faults=(Fault(FaultKind.STUCK, 4, channel=0),), max_slew_pa_s=1e9)
    h = Host(rig)
    h.open()
    h.send(P.set_pressures(h.next(), [20000, 0, 0]))
    clock.t += 0.5
    h.send(P.read(h.next()))  # frame 4: stuck now
    p = rig.pressure_pa[0]
    h.send(P.set_pressures(h.next(), [40000, 0, 0]))
    clock.t += 0.5
    rig.service()
    assert rig.pressure_pa[0] == pytest.approx(p)
    h.send(P.vent(h.next()))
    clock.t += 0.5
    rig.service()
    assert rig.pressure_pa[0] < 100


def test_fault_replay_injects_old_frames_that_are_refused():
    rig, _ = make(faults=(Fault(FaultKind.REPLAY, 7),))
    h = Host(rig)
    h.open()
    for k in range(4):
        h.send(P.set_pressures(h.next(), [1000 * (k + 1), 0, 0]))
    discarded = rig.discarded
    r = h.send(P.read(h.next()))  # frame 7: the last 8 controller frames are re-sent
    assert isinstance(r, P.Ack)
    assert rig.discarded > discarded
    assert rig.setpoint_pa.tolist() == [4000, 0, 0]
    assert rig.attacks and rig.attacks[0].kind == FaultKind.REPLAY


@pytest.mark.parametrize(
    "text, fault",
    [
        ("drop:5", Fault(FaultKind.DROP, 5)),
        ("crc:3", Fault(FaultKind.CRC, 3)),
        ("crc:3:2", Fault(FaultKind.CRC, 3, count=2)),
        ("stall:4:0.5", Fault(FaultKind.STALL, 4, seconds=0.5)),
        ("stuck:2:1", Fault(FaultKind.STUCK, 2, channel=1)),
        ("sensor:2", Fault(FaultKind.SENSOR, 2)),
        ("reboot:9", Fault(FaultKind.REBOOT, 9)),
        ("surge:3:2", Fault(FaultKind.SURGE, 3, channel=2)),
        ("squat:2:1.5", Fault(FaultKind.SQUAT, 2, seconds=1.5)),
        ("replay:6", Fault(FaultKind.REPLAY, 6)),
        ("stranger:4", Fault(FaultKind.STRANGER, 4)),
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
            "unknown fault 'melt' (expected one of drop, crc, stall, stuck, sensor, reboot, "
            "surge, squat, replay, stranger)",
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


def test_config_refuses_a_fault_channel_the_rig_lacks():
    with pytest.raises(ValueError, match=r"channel 5 outside 0\.\.2"):
        SimRigConfig(channels=3, faults=(Fault(FaultKind.SURGE, 1, channel=5),))


def test_invalid_frames_are_ignored_silently():
    rig, _ = make()
    h = Host(rig)
    assert h.raw(b"$1 READ*0000\ngarbage\n") == b""
    assert rig.invalid_frames == 2


def test_watchdog_also_ends_a_vented_session_left_silent():
    rig, clock = make(watchdog_ms=200)
    h = Host(rig)
    h.open()
    h.send(P.vent(h.next()))
    clock.t += 0.25
    rig.service()
    h.output()
    assert rig.session is None and h.closed == "watchdog: session ended"
    assert Host(rig).open() is not None  # the rig is free for the next controller


def test_serve_workflow_creates_the_key_and_stops(tmp_path):
    import stat
    import threading

    from iabcli.rig.keyfile import load_key
    from iabcli.rig.simrig import serve

    infos, events, stop = [], [], threading.Event()

    def ready(info):
        infos.append(info)
        stop.set()

    path = tmp_path / "cfg" / "rig.key"
    serve(SimRigConfig(channels=2), path, on_ready=ready, on_event=events.append, stop=stop)
    info = infos[0]
    assert info.key_created and info.loopback and info.url.startswith("socket://127.0.0.1:")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and len(load_key(path)) == 32
    assert info.as_record()["channels"] == 2


def test_a_crowd_of_squatters_evicts_its_oldest_never_the_newcomer():
    rig, clock = make()
    squatters = []
    for _ in range(20):
        clock.t += 0.001
        squatters.append(Host(rig))
    for s in squatters:
        s.output()
    closed = [s for s in squatters if s.closed]
    assert len(closed) == 4 and all(s.closed.startswith("evicted") for s in closed)
    assert closed == squatters[:4]  # the oldest ones
    host = Host(rig)  # the real host, arriving last, is served
    assert host.open() is not None
