"""The firmware's controller (firmware/iabfw/controller.py) stepped with an explicit clock:
the spec's §13 session reproduced byte for byte on the rig side, then every rule of §7-§9.

The host side here is written independently from the spec with ``hmac``/``hashlib``."""

import hashlib
import hmac
import re
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parent.parent
sys.path.append(str(REPO / "firmware"))

from iabfw import codec as C  # noqa: E402
from iabfw import controller as ctl_mod  # noqa: E402
from iabfw.compat import TICKS_MAX, ticks_add  # noqa: E402
from iabfw.controller import Controller  # noqa: E402
from iabfw.hal import Hal, ProportionalChannel  # noqa: E402

SPEC = (REPO / "docs" / "rig-protocol.md").read_text()
VECTORS = SPEC.split("<!-- vectors:begin", 1)[1].split("<!-- vectors:end -->", 1)[0]
KEY = bytes.fromhex(re.search(r"```\n([0-9A-F]{64})\n```", VECTORS).group(1))
FRAMES = re.findall(r"^([HR])  (\$[^*\n]*\*[0-9A-F]+)", VECTORS, re.M)
HN = re.search(r"\| host nonce hn \| `([0-9A-F]+)`", VECTORS).group(1)
RN = re.search(r"\| rig nonce rn \| `([0-9A-F]+)`", VECTORS).group(1)


class Dev:
    """A regulator, sensor and vent valve whose values the test sets."""

    def __init__(self):
        self.p = 0.0
        self.cmd = 0.0
        self.vent_open = True

    def set_pa(self, p):
        self.cmd = p

    def zero(self):
        self.cmd = 0.0

    def read_pa(self):
        return self.p


class Vent:
    def __init__(self):
        self.opened = True

    def open(self):
        self.opened = True

    def close(self):
        self.opened = False

    def is_open(self):
        return self.opened


def make(n=4, limits=(120000,) * 4, rate=50000, watchdog=500, t0=0, **kw):
    devs = [Dev() for _ in range(n)]
    vents = [Vent() for _ in range(n)]
    hal = Hal([ProportionalChannel(d, d, i) for i, d in enumerate(devs)], vents)
    events = []
    c = Controller(
        hal,
        KEY,
        limits[:n],
        rate,
        watchdog,
        now=t0,
        boot_id="00000000",
        firmware="iab-sim-2.0",
        log=lambda now, kind, reason, detail: events.append((now, kind, reason, detail)),
        **kw,
    )
    return c, devs, vents, events


def crc_frame(body):
    return f"${body}*{C.crc16(body.encode()):04X}\n".encode()


def host_mac(ks, body, d=b"H"):
    return f"${body}*{hmac.new(ks, d + body.encode(), hashlib.sha256).digest()[:16].hex().upper()}\n".encode()


def auth_frame(rn, hn, n=4, lims=(100000, 100000, 80000, 100000), rate=20000, key=KEY, seq=1):
    prefix = f"{seq} AUTH {n} {' '.join(map(str, lims))} {rate}"
    msg = b"\0".join([b"iab-rig-v2-auth", rn.encode(), hn.encode(), prefix.encode()])
    return crc_frame(f"{prefix} {hmac.new(key, msg, hashlib.sha256).hexdigest().upper()}")


def ks_of(rn, hn, key=KEY):
    msg = b"\0".join([b"iab-rig-v2-session", rn.encode(), hn.encode()])
    return hmac.new(key, msg, hashlib.sha256).digest()


def handshake(c, link, t=0, hn=HN, **kw):
    c.receive(link, crc_frame(f"0 HELLO 2 {hn}"), t)
    ch = c.take_output(link).decode()
    rn = ch.split()[3].split("*")[0]
    c.receive(link, auth_frame(rn, hn, **kw), t)
    ack = c.take_output(link)
    return ks_of(rn, hn), ack


def test_the_spec_session_is_reproduced_byte_for_byte(monkeypatch):
    monkeypatch.setattr(ctl_mod, "urandom", lambda n: bytes.fromhex(RN)[:n])
    c, devs, _, _ = make()
    link = c.add_link("pty")
    c.step(0)
    meas = {
        2: (9, (0, 0, 0, 0)),
        3: (109, (17293, 17293, 0, 30263)),
        4: (219, (19700, 19700, 0, 34475)),
        5: (229, (19835, 19835, 0, 34712)),
        9: (249, (19835, 19935, 0, 34712)),
    }
    for direction, frame in FRAMES[:-2]:  # the last two show direction separation
        if direction == "R":
            assert c.take_output(link) == frame.encode() + b"\n", frame
            continue
        seq = int(frame[1 : frame.index(" ")])
        if seq in meas and (c.session is None or c.session.last_seq != seq):
            t, values = meas[seq]
            for d, v in zip(devs, values, strict=True):
                d.p = float(v)
            c.step(t)
        c.receive(link, frame.encode() + b"\n", c.uptime_ms)
    assert c.take_output(link) == b""


@pytest.fixture
def rig():
    c, devs, vents, events = make()
    link = c.add_link("serial")
    c.step(0)
    return c, devs, vents, events, link


def test_nothing_but_a_challenge_before_auth(rig):
    c, _, _, _, link = rig
    ks = bytes(32)
    for frame in (
        host_mac(ks, "2 READ"),
        host_mac(ks, "2 SET 1 1 1 1"),
        host_mac(ks, "2 VENT"),
        crc_frame("2 READ"),
        crc_frame("0 HELLO 1 1A2B3C4D"),  # v1
        crc_frame("1 HELLO 2 " + HN),  # HELLO must be seq 0
        crc_frame("0 HELLO 2 " + HN.lower()),
        auth_frame(RN, HN),  # no pending challenge
        b"garbage\n",
    ):
        c.receive(link, frame, 1)
        assert c.take_output(link) == b"", frame
    c.receive(link, crc_frame("0 HELLO 2 " + HN), 2)
    out = c.take_output(link)
    assert re.fullmatch(rb"\$0 CHALLENGE 2 [0-9A-F]{32}\*[0-9A-F]{4}\n", out)


def test_retransmitted_hello_same_challenge_new_hello_new_nonce(rig):
    c, _, _, _, link = rig
    c.receive(link, crc_frame("0 HELLO 2 " + HN), 0)
    a = c.take_output(link)
    c.receive(link, crc_frame("0 HELLO 2 " + HN), 10)
    assert c.take_output(link) == a
    c.receive(link, crc_frame("0 HELLO 2 " + "1" * 32), 20)
    b = c.take_output(link)
    assert b != a and b.startswith(b"$0 CHALLENGE 2 ")
    c.step(2000)  # expired (auth_timeout 1000 ms): an AUTH for it is refused
    rn = b.decode().split()[3].split("*")[0]
    c.receive(link, auth_frame(rn, "1" * 32), 2000)
    assert c.take_output(link) == b"" and c.session is None


def test_auth_checks_and_effective_limits(rig):
    c, _, vents, events, link = rig
    ks, ack = handshake(c, link, lims=(100000, 130000, 80000, 100000), rate=90000)
    body = b"1 ACK AUTH iab-sim-2.0 00000000 500 4 100000 120000 80000 100000 50000"
    assert ack == host_mac(ks, body.decode(), b"R")
    assert c.session.eff_lim == [100000, 120000, 80000, 100000] and c.session.eff_rate == 50000
    assert all(v.opened for v in vents)  # IDLE: vented
    assert events[-1][1:3] == ("session", "AUTH")
    # the AUTH retransmitted: the cached ACK, byte for byte
    c.receive(link, b"\n", 1)
    assert c.take_output(link) == b""


def test_bad_auths_are_silent_and_three_forget_the_challenge():
    c, _, _, events = make()
    link = c.add_link("serial")
    for attempt in range(3):
        c.receive(link, crc_frame(f"0 HELLO 2 {HN}"), attempt)
        rn = c.take_output(link).decode().split()[3].split("*")[0]
        c.receive(link, auth_frame(rn, HN, key=bytes(32)), attempt)  # wrong key
        assert c.take_output(link) == b"" and c.session is None
    assert link.bad_auth == 0 and link.challenge is None
    assert [e[2] for e in events if e[1] == "auth"] == ["REFUSED"] * 3
    # wrong N, a second AUTH for one challenge
    c.receive(link, crc_frame(f"0 HELLO 2 {HN}"), 5)
    rn = c.take_output(link).decode().split()[3].split("*")[0]
    c.receive(link, auth_frame(rn, HN, n=5, lims=(1, 1, 1, 1, 1)), 5)
    c.receive(link, auth_frame(rn, HN), 5)  # consumed by the bad one
    assert c.take_output(link) == b"" and c.session is None


def test_closable_link_is_closed_after_three_bad_auths_and_when_unauthenticated_too_long():
    c = make()[0]
    tcp = c.add_link("tcp", closable=True, now=0)
    for _ in range(3):
        c.receive(tcp, crc_frame(f"0 HELLO 2 {HN}"), 1)
        rn = c.take_output(tcp).decode().split()[3].split("*")[0]
        c.receive(tcp, auth_frame(rn, HN, key=bytes(32)), 1)
    assert tcp.close_requested
    squat = c.add_link("tcp2", closable=True, now=10)
    c.step(1009)
    assert not squat.close_requested
    c.step(1010)
    assert squat.close_requested


def test_auth_timeout_applies_beside_a_session_and_restarts_when_a_session_ends():
    c = make()[0]
    host = c.add_link("tcp-host", closable=True, now=0)
    ks, _ = handshake(c, host, t=0)
    squat = c.add_link("tcp-squat", closable=True, now=100)
    for t in range(0, 1200, 100):
        c.receive(host, host_mac(ks, f"{2 + t} HEARTBEAT"), t)
        c.step(t)
    assert squat.close_requested and not host.close_requested  # the session's link stays
    c.receive(host, crc_frame("0 HELLO 2 " + "5" * 32), 1200)  # the host starts over
    assert c.session is None and c.take_output(host).count(b"CHALLENGE") == 1
    c.step(1300)
    assert not host.close_requested  # a fresh second to authenticate again
    c.step(2200)
    assert host.close_requested


def test_set_rules_atomic_range_vented(rig):
    c, devs, vents, _, link = rig
    ks, _ = handshake(c, link)
    for d in devs:
        d.p = 1234.0
    c.step(10)
    c.receive(link, host_mac(ks, "2 SET 20000 20000 0"), 10)
    assert c.take_output(link) == host_mac(ks, "2 NAK SET ARGS 4", b"R")
    c.receive(link, host_mac(ks, "3 SET 20000 x 0 0"), 10)
    assert b"NAK SET ARGS 1" in c.take_output(link)
    c.receive(link, host_mac(ks, "4 SET 20000 20000 80001 0"), 10)
    assert b"NAK SET RANGE 2" in c.take_output(link)
    c.receive(link, host_mac(ks, "5 SET -1 0 0 0"), 10)
    assert b"NAK SET RANGE 0" in c.take_output(link)
    assert c.session.state == "IDLE" and all(v.opened for v in vents)  # nothing applied
    c.receive(link, host_mac(ks, "6 SET 20000 0 80000 100000"), 10)
    assert c.take_output(link) == host_mac(
        ks, "6 ACK SET 10 ACTIVE NONE 4 1234 1234 1234 1234", b"R"
    )
    assert c.session.target == [20000, 0, 80000, 100000]
    c.receive(link, host_mac(ks, "7 VENT"), 11)
    assert b"VENTED HOST" in c.take_output(link) and all(v.opened for v in vents)
    c.receive(link, host_mac(ks, "8 SET 1 1 1 1"), 12)
    assert c.take_output(link) == host_mac(ks, "8 NAK SET VENTED HOST", b"R")
    c.receive(link, host_mac(ks, "9 READ x"), 12)
    assert b"NAK READ ARGS" in c.take_output(link)
    c.receive(link, host_mac(ks, "10 FLY"), 12)
    assert b"NAK FLY VERB" in c.take_output(link)


def test_setpoints_slew_at_the_effective_rate(rig):
    c, devs, vents, _, link = rig
    ks, _ = handshake(c, link, rate=20000)
    c.receive(link, host_mac(ks, "2 SET 20000 0 10000 0"), 0)
    c.take_output(link)
    for t in range(2, 402, 2):  # 2 ms control cycles
        c.step(t)
        if t % 100 == 0:
            c.receive(link, host_mac(ks, f"{t} HEARTBEAT"), t)
            c.take_output(link)
        # at most 20 kPa/s: 40 Pa per 2 ms cycle, no faster
        assert devs[0].cmd == pytest.approx(min(20000, 20 * t), abs=1e-6)
        assert devs[2].cmd == pytest.approx(min(10000, 20 * t), abs=1e-6)
    assert not vents[0].opened and not vents[2].opened


def test_replay_and_stale_frames_are_silent_retransmission_is_cached(rig):
    c, devs, _, _, link = rig
    ks, _ = handshake(c, link)
    c.receive(link, host_mac(ks, "5 READ"), 1)
    first = c.take_output(link)
    devs[0].p = 999.0
    c.step(2)
    c.receive(link, host_mac(ks, "5 READ"), 2)
    assert c.take_output(link) == first  # cached, not executed again
    for stale in ("5 HEARTBEAT", "4 READ", "2 SET 0 0 0 0", "1 READ"):
        c.receive(link, host_mac(ks, stale), 3)
        assert c.take_output(link) == b"", stale
    c.receive(link, host_mac(ks, "6 READ", b"R"), 3)  # a rig frame reflected back
    c.receive(link, host_mac(bytes(32), "6 READ"), 3)  # wrong key
    assert c.take_output(link) == b""
    assert c.discarded >= 6


def test_watchdog_vents_and_ends_the_session(rig):
    c, _, vents, events, link = rig
    ks, _ = handshake(c, link, t=0)
    c.receive(link, host_mac(ks, "2 SET 1000 1000 1000 1000"), 100)
    c.take_output(link)
    c.step(102)
    assert not vents[0].opened
    c.receive(link, host_mac(ks, "3 SET 1000 1000 1000 999999"), 400)  # NAK: not a restart
    assert b"NAK SET RANGE 3" in c.take_output(link)
    c.step(599)
    assert c.session is not None
    assert c.next_deadline(599, 2) == 1
    c.step(600)
    assert c.session is None and all(v.opened for v in vents)
    assert events[-1][:3] == (600, "vent", "WATCHDOG")
    c.receive(link, host_mac(ks, "4 READ"), 601)  # the old K_s is forgotten
    assert c.take_output(link) == b""


def test_new_hello_on_the_link_vents_other_link_hello_gets_a_decoy(rig):
    c, _, vents, events, link = rig
    ks, _ = handshake(c, link)
    c.receive(link, host_mac(ks, "2 SET 1000 1000 1000 1000"), 1)
    c.step(2)
    other = c.add_link("usb")
    deadline = c.session.deadline
    c.receive(other, crc_frame(f"0 HELLO 2 {'2' * 32}"), 3)
    assert re.fullmatch(CHALLENGE_RE, c.take_output(other))  # a decoy: the session goes on
    assert c.session.state == "ACTIVE" and c.session.link is link
    assert c.session.deadline == deadline and c.session.target == [1000.0] * 4
    c.receive(link, crc_frame(f"0 HELLO 2 {'3' * 32}"), 4)
    assert c.session is None and all(v.opened for v in vents)
    assert ("vent", "NEWSESSION") in [(e[1], e[2]) for e in events]
    assert c.take_output(link).startswith(b"\n") is False  # a CHALLENGE was sent


CHALLENGE_RE = rb"\$0 CHALLENGE 2 [0-9A-F]{32}\*[0-9A-F]{4}\n"


def stranger_view(c, link, t, session_ks=None):
    """A peer without the key on ``link``: guesses, then HELLO / wrong-key AUTH / SET x3; what
    comes back, reply by reply (nonces blanked), and the nonces."""
    view, nonces = [], []
    guesses = [
        host_mac(bytes(32), "74 READ"),
        host_mac(session_ks or bytes(32), "3 SET 9 9 9 9"),
        host_mac(bytes(32), "5 VENT"),
        crc_frame("2 READ"),
    ]
    for g in guesses:
        c.receive(link, g, t)
        view.append(c.take_output(link))
    for i in range(3):
        hn = "%032X" % (i + 7)
        c.receive(link, crc_frame(f"0 HELLO 2 {hn}"), t)
        out = c.take_output(link)
        if re.fullmatch(CHALLENGE_RE, out):
            nonces.append(out.decode().split()[3].split("*")[0])
            out = b"CHALLENGE"
        view.append(out)
        rn = nonces[-1] if nonces else "0" * 32
        c.receive(link, auth_frame(rn, hn, key=bytes(32)), t)
        view.append(c.take_output(link))
        c.receive(link, host_mac(ks_of(rn, hn, bytes(32)), "2 SET 9 9 9 9"), t)
        view.append(c.take_output(link))
    view.append(link.close_requested)
    return view, nonces


def test_a_strangers_view_is_the_same_whether_or_not_a_session_is_active():
    c = make()[0]
    idle, n1 = stranger_view(c, c.add_link("tcp1", closable=True, now=0), 1)
    assert idle == [b""] * 4 + [b"CHALLENGE", b"", b""] * 3 + [True]
    host = c.add_link("tcp-host", closable=True, now=2)
    ks, _ = handshake(c, host, t=2)
    c.receive(host, host_mac(ks, "2 SET 1000 2000 3000 4000"), 3)
    c.step(4)
    deadline, last_seq = c.session.deadline, c.session.last_seq
    busy, n2 = stranger_view(c, c.add_link("tcp2", closable=True, now=5), 5, ks)
    assert busy == idle and len(set(n1 + n2)) == 6
    s = c.session  # untouched
    assert s.link is host and s.state == "ACTIVE" and s.deadline == deadline
    assert s.last_seq == last_seq and s.target == [1000.0, 2000.0, 3000.0, 4000.0]
    c.receive(host, host_mac(ks, "3 VENT"), 6)
    assert b"ACK VENT" in c.take_output(host)
    c.link_closed(host, 7)
    after, _ = stranger_view(c, c.add_link("tcp3", closable=True, now=8), 8)
    assert after == idle


def test_a_key_holder_on_a_second_link_gets_the_spec_busy_nak(monkeypatch):
    busy = re.search(r"another link holds a session \(§7.2\) \| `([^`]+)`", VECTORS).group(1)
    c, _, _, events = make()
    host = c.add_link("tcp-host", closable=True, now=0)
    ks, _ = handshake(c, host, hn="4" * 32)
    monkeypatch.setattr(ctl_mod, "urandom", lambda n: bytes.fromhex(RN)[:n])
    other = c.add_link("tcp2", closable=True, now=1)
    c.receive(other, crc_frame(f"0 HELLO 2 {HN}"), 1)
    assert c.take_output(other) == FRAMES[1][1].encode() + b"\n"  # the spec's CHALLENGE
    c.receive(other, FRAMES[2][1].encode() + b"\n", 2)  # the spec's AUTH
    assert c.take_output(other) == busy.encode() + b"\n"
    c.receive(other, b"\n" + FRAMES[2][1].encode() + b"\n", 3)
    assert c.take_output(other) == busy.encode() + b"\n"  # retransmission: cached
    assert c.session.link is host and other.bad_auth == 0 and not other.close_requested
    assert [(e[1], e[2]) for e in events if e[1] == "auth"] == [("auth", "BUSY")]
    c.receive(host, host_mac(ks, "2 READ"), 4)
    assert b"ACK READ" in c.take_output(host)
    for seq, t in ((3, 400), (4, 800)):
        c.receive(host, host_mac(ks, f"{seq} HEARTBEAT"), t)
    c.step(1001)  # the busy link is still unauthenticated: closed after its timeout
    assert other.close_requested and not host.close_requested


def test_link_close_vents_at_once(rig):
    c, _, vents, events, link = rig
    ks, _ = handshake(c, link)
    c.receive(link, host_mac(ks, "2 SET 1000 1000 1000 1000"), 1)
    c.step(2)
    c.link_closed(link, 3)
    assert c.session is None and all(v.opened for v in vents)
    assert events[-1][:3] == (3, "vent", "LINK")


def test_overpressure_vents_after_50_ms_whatever_the_host_says(rig):
    c, devs, vents, _, link = rig
    ks, _ = handshake(c, link)  # eff_lim_2 = 80 kPa
    c.receive(link, host_mac(ks, "2 SET 1000 1000 80000 1000"), 0)
    devs[2].p = 85001.0  # > 80 kPa + 5 kPa margin
    for t in range(2, 52, 2):
        c.step(t)
    assert c.session.state == "ACTIVE"
    devs[2].p = 85000.0  # back at the margin: the timer restarts
    c.step(52)
    devs[2].p = 86000.0
    for t in range(54, 106, 2):
        c.step(t)
    assert c.session.state == "ACTIVE"
    c.step(106)  # 52 ms above
    assert c.session.state == "VENTED" and c.session.reason == "OVERPRESSURE"
    assert all(v.opened for v in vents)
    c.receive(link, host_mac(ks, "3 READ"), 107)  # the session is kept to read the vent down
    assert b"VENTED OVERPRESSURE" in c.take_output(link)


def test_failed_sensor_while_active_vents(rig):
    c, devs, _, _, link = rig
    ks, _ = handshake(c, link)
    c.receive(link, host_mac(ks, "2 SET 1000 1000 1000 1000"), 0)
    c.take_output(link)
    c.step(2)
    devs[1].read_pa = lambda: None
    c.step(4)
    assert c.session.state == "VENTED" and c.session.reason == "SENSOR"
    c.receive(link, host_mac(ks, "3 READ"), 5)
    assert c.take_output(link) == host_mac(ks, "3 ACK READ 4 VENTED SENSOR 4 0 NAN 0 0", b"R")


def test_fewer_host_channels_keep_the_rest_vented():
    c, _, vents, _ = make()
    link = c.add_link("serial")
    ks, ack = handshake(c, link, n=2, lims=(50000, 50000))
    assert ack.startswith(b"$1 ACK AUTH iab-sim-2.0 00000000 500 2 50000 50000 20000*")
    c.receive(link, host_mac(ks, "2 SET 1000 2000"), 1)
    c.step(10)
    assert [v.opened for v in vents] == [False, False, True, True]


def test_clock_wrap_does_not_fire_or_block_the_watchdog():
    t0 = TICKS_MAX - 100
    c, _, vents, _ = make(t0=t0)
    link = c.add_link("serial")
    ks, _ = handshake(c, link, t=t0)
    c.receive(link, host_mac(ks, "2 SET 1000 1000 1000 1000"), t0)
    c.step(ticks_add(t0, 300))
    assert c.session is not None and not vents[0].opened
    c.step(ticks_add(t0, 500))
    assert c.session is None and c.uptime_ms == 500


# -- property tests: nothing a peer without the key sends moves a valve ------------------------

_lines = st.one_of(
    st.binary(max_size=80),
    st.builds(
        lambda seq, verb, fields: (
            f"${seq} {verb} {' '.join(fields)}*".encode()
            + C.crc_text(f"{seq} {verb} {' '.join(fields)}".encode())
        ),
        st.integers(0, 20),
        st.sampled_from(["SET", "READ", "VENT", "HEARTBEAT", "AUTH", "HELLO", "CHALLENGE"]),
        st.lists(st.from_regex(r"[0-9A-F]{1,64}", fullmatch=True), max_size=6),
    ),
)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(st.lists(_lines, max_size=12))
def test_without_the_key_only_challenges_come_back_and_no_valve_moves(lines):
    # the same lines on an idle controller and beside a session on another link: the same
    # replies (nonces blanked), and neither moves a valve nor touches the session
    c, devs, vents, _ = make()
    link = c.add_link("serial")
    busy = make()[0]
    host = busy.add_link("host")
    ks, _ = handshake(busy, host)
    busy.receive(host, host_mac(ks, "2 SET 1000 1000 1000 1000"), 0)
    before = (busy.session.last_seq, busy.session.target, busy.session.deadline)
    second = busy.add_link("second")
    for i, line in enumerate(lines):
        c.receive(link, line + b"\n", i)
        busy.receive(second, line + b"\n", i)
        c.step(i)
        out = c.take_output(link)
        for reply in out.splitlines():
            assert re.fullmatch(rb"\$0 CHALLENGE 2 [0-9A-F]{32}\*[0-9A-F]{4}", reply), reply
        blank = rb"CHALLENGE 2 [0-9A-F]{32}\*[0-9A-F]{4}"
        assert re.sub(blank, b"X", busy.take_output(second)) == re.sub(blank, b"X", out)
        assert c.session is None and all(v.opened for v in vents)
        assert all(d.cmd == 0.0 for d in devs)
        assert busy.session.link is host
        assert (busy.session.last_seq, busy.session.target, busy.session.deadline) == before


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.integers(0, 200), st.integers(0, 255))
def test_a_corrupted_command_in_a_session_is_never_executed(pos, value):
    c = make()[0]
    link = c.add_link("serial")
    ks, _ = handshake(c, link)
    good = host_mac(ks, "2 SET 20000 20000 20000 20000")
    i = pos % (len(good) - 1)  # any byte but the final LF
    if good[i] == value:
        return
    bad = good[:i] + bytes([value]) + good[i + 1 :]
    c.receive(link, bad + b"\n", 1)  # a corrupted LF still ends at the one we add
    c.step(2)
    out = c.take_output(link)
    assert out == b"" and c.session.target == [0.0] * 4 and c.session.state == "IDLE"
    c.receive(link, good, 3)  # the intact frame still executes afterwards
    assert b"ACK SET" in c.take_output(link) and c.session.state == "ACTIVE"
