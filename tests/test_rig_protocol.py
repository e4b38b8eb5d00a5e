"""Protocol v2 codec: the spec's test vectors, round trips, corruption and wrong keys refused,
direction separation, replay window, resynchronisation after garbage, bounded input."""

import math
import os
import re
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from iabcli.errors import IabError, RigError
from iabcli.rig import auth as A
from iabcli.rig import protocol as P

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "docs" / "rig-protocol.md"

field_chars = st.sampled_from([chr(c) for c in range(0x21, 0x7F) if chr(c) not in "$*"])
fields = st.text(field_chars, min_size=1, max_size=64)
verbs = st.sampled_from(["SET", "READ", "HEARTBEAT", "VENT", "ACK", "NAK", "XYZ"])
keys = st.binary(min_size=32, max_size=32)
mac_frames = st.builds(
    P.Frame, st.integers(0, P.SEQ_MAX), verbs, st.lists(fields, max_size=5).map(tuple)
)
crc_frames = st.builds(
    P.Frame,
    st.integers(0, P.SEQ_MAX),
    st.sampled_from(["HELLO", "CHALLENGE", "AUTH"]),
    st.lists(fields, max_size=5).map(tuple),
)
senders = st.sampled_from(list(P.Sender))

SETTINGS = settings(derandomize=True, max_examples=200, deadline=None)


def test_errors_are_project_errors():
    assert issubclass(P.FrameError, RigError) and issubclass(P.ProtocolError, IabError)


def test_crc_catalogue_check_value():
    assert P.crc16(b"123456789") == 0x29B1
    assert P.crc16(b"") == 0xFFFF


# -- the spec's test vectors, checked against the codec (an implementation independent of the
#    script that computed them with hashlib/hmac and a bitwise CRC)


def _spec_block():
    text = SPEC.read_text()
    return text.split("<!-- vectors:begin", 1)[1].split("<!-- vectors:end -->", 1)[0]


def _spec_frames():
    return re.findall(r"^([HR])  (\$[^*]*\*[0-9A-F]+)", _spec_block(), flags=re.M)


def _spec_value(name):
    return re.search(rf"\| {re.escape(name)} \| `([^`]*)` \|", _spec_block()).group(1)


TEST_KEY = bytes(range(32))


def test_spec_vectors_are_up_to_date():
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "make_protocol_vectors.py"), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr


def test_spec_handshake_vectors_match_the_codec():
    hn, rn = _spec_value("host nonce hn"), _spec_value("rig nonce rn")
    frames = _spec_frames()
    assert frames[0] == ("H", P.encode(P.hello(hn)).decode().strip())
    assert frames[1] == ("R", P.encode(P.challenge(rn)).decode().strip())
    limits = P.SessionLimits((100000, 100000, 80000, 100000), 20000)
    auth = A.auth_frame(TEST_KEY, rn, hn, limits)
    assert frames[2] == ("H", P.encode(auth).decode().strip())
    assert auth.fields[-1] == _spec_value("AUTH tag")
    ks = A.session_key(TEST_KEY, rn, hn)
    assert ks.hex().upper() == _spec_value("K_s (hex)")
    # the rig's side: the tag verifies, and the effective limits are the minima
    req = A.verify_auth(auth, TEST_KEY, rn, hn, max_channels=4)
    assert req == limits
    info = P.SessionInfo("iab-sim-2.0", "00000000", 500, (100000, 100000, 80000, 100000), 20000)
    assert frames[3] == ("R", P.encode(P.ack_auth(info), ks, P.Sender.RIG).decode().strip())


def test_spec_session_vectors_decode_and_re_encode():
    hn, rn = _spec_value("host nonce hn"), _spec_value("rig nonce rn")
    ks = A.session_key(TEST_KEY, rn, hn)
    session = _spec_frames()[4:]
    assert len(session) >= 16
    for d, text in session:
        sender = P.Sender(d)
        wire = text.encode() + b"\n"
        if text.startswith("$2 READ"):
            continue  # the direction-separation pair, checked below
        frame = P.decode_line(wire[:-1], ks, sender)
        assert P.encode(frame, ks, sender) == wire
        other = P.Sender.RIG if sender == P.Sender.HOST else P.Sender.HOST
        with pytest.raises(P.FrameError, match="mac"):
            P.decode_line(wire[:-1], ks, other)  # reflected: refused
        if sender == P.Sender.RIG:
            P.parse_reply(frame)


def test_direction_separation_vector():
    hn, rn = _spec_value("host nonce hn"), _spec_value("rig nonce rn")
    ks = A.session_key(TEST_KEY, rn, hn)
    pair = [t for _, t in _spec_frames() if t.startswith("$2 READ")]
    assert pair == [
        P.encode(P.read(2), ks, P.Sender.HOST).decode().strip(),
        P.encode(P.read(2), ks, P.Sender.RIG).decode().strip(),
    ]
    assert pair[0] != pair[1]


# -- properties


@SETTINGS
@given(mac_frames, keys, senders)
def test_mac_round_trip(frame, key, sender):
    try:
        line = P.encode(frame, key, sender)
    except ValueError:
        return  # too long for one line: refused at encoding, never sent
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert P.decode_line(line[:-1], key, sender) == frame
    assert P.decode_line(line[:-1] + b"\r", key, sender) == frame


@SETTINGS
@given(crc_frames)
def test_crc_round_trip(frame):
    try:
        line = P.encode(frame)
    except ValueError:
        return
    assert P.decode_line(line[:-1]) == frame


@SETTINGS
@given(mac_frames, keys, senders, st.data())
def test_any_changed_byte_is_refused(frame, key, sender, data):
    try:
        line = P.encode(frame, key, sender)
    except ValueError:
        return
    i = data.draw(st.integers(0, len(line) - 1), label="index")
    new = data.draw(st.integers(0, 255).filter(lambda b: b != line[i]), label="byte")
    bad = line[:i] + bytes([new]) + line[i + 1 :]
    dec = P.Decoder(key, sender)
    out = dec.feed(bad) + dec.feed(b"\n")
    got = [x for x in out if isinstance(x, P.Frame)]
    if i == len(line) - 1 and new == 0x0D:
        assert got == [frame]  # LF turned into CR: the intact frame, at the next LF
    else:
        assert got == [], (bad, out)


@SETTINGS
@given(mac_frames, keys, keys, senders)
def test_wrong_key_is_refused(frame, key, other, sender):
    if key == other:
        return
    try:
        line = P.encode(frame, key, sender)
    except ValueError:
        return
    with pytest.raises(P.FrameError) as e:
        P.decode_line(line[:-1], other, sender)
    assert e.value.reason == "mac"
    with pytest.raises(P.FrameError):
        P.decode_line(line[:-1], None, sender)  # no session: every MAC'd frame refused


@SETTINGS
@given(mac_frames, keys)
def test_crc_form_of_a_mac_verb_is_refused(frame, key):
    body = frame.body()
    line = b"$" + body + b"*" + b"%04X" % P.crc16(body)
    if len(line) + 1 > P.MAX_LINE_BYTES:
        return
    with pytest.raises(P.FrameError) as e:
        P.decode_line(line, key, P.Sender.HOST)
    assert e.value.reason == "check"


@SETTINGS
@given(st.lists(st.integers(0, 50), min_size=1, max_size=30), st.data())
def test_replay_window_executes_each_new_seq_once(seqs, data):
    w = P.ReplayWindow(1, b"1 AUTH")
    executed = []
    history = []
    for s in seqs:
        frame = P.read(s)
        verdict = w.classify(frame)
        if verdict == P.Acceptance.NEW:
            assert s > w.last_seq
            w.accept(frame, b"reply")
            executed.append(s)
        elif verdict == P.Acceptance.RETRANSMISSION:
            assert s == w.last_seq
        else:
            assert s < w.last_seq or (s == w.last_seq and frame.body() != w.last_body)
        history.append(frame)
    assert executed == sorted(set(executed))  # strictly increasing: nothing executed twice
    # any earlier frame replayed now is refused, except the exact last one (cached reply)
    replay = data.draw(st.sampled_from(history))
    v = w.classify(replay)
    if replay.seq < w.last_seq:
        assert v == P.Acceptance.STALE


def test_replay_window_same_seq_other_body_is_stale():
    w = P.ReplayWindow(5, P.read(5).body())
    assert w.classify(P.read(5)) == P.Acceptance.RETRANSMISSION
    assert w.classify(P.heartbeat(5)) == P.Acceptance.STALE
    assert w.classify(P.read(4)) == P.Acceptance.STALE
    assert w.classify(P.read(6)) == P.Acceptance.NEW


@SETTINGS
@given(st.binary(max_size=600), st.lists(mac_frames, min_size=1, max_size=4), keys)
def test_resynchronises_after_garbage(garbage, good, key):
    wires = []
    for f in good:
        with contextlib.suppress(ValueError):
            wires.append((f, P.encode(f, key, P.Sender.RIG)))
    dec = P.Decoder(key, P.Sender.RIG)
    out = dec.feed(garbage + b"\n" + b"".join(w for _, w in wires))
    got = [x for x in out if isinstance(x, P.Frame)]
    assert got[len(got) - len(wires) :] == [f for f, _ in wires]


@SETTINGS
@given(st.lists(mac_frames, min_size=1, max_size=4), keys, st.data())
def test_decoder_is_independent_of_chunking(good, key, data):
    wires = []
    for f in good:
        with contextlib.suppress(ValueError):
            wires.append((f, P.encode(f, key, P.Sender.RIG)))
    stream = b"".join(w for _, w in wires)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8), label="cuts"))
    dec = P.Decoder(key, P.Sender.RIG)
    got, prev = [], 0
    for c in [*cuts, len(stream)]:
        got += dec.feed(stream[prev:c])
        prev = c
    assert got == [f for f, _ in wires]


def test_line_splitter_is_bounded_and_drops_overlong_lines():
    sp = P.LineSplitter()
    for _ in range(1000):
        sp.feed(b"x" * 1000)  # 1 MB without a LF
        assert sp.next_line() is None
        assert sp.pending <= P.MAX_BUFFER_BYTES
    assert sp.overlong >= 1
    sp.feed(b"tail\n$ok\n")
    assert sp.next_line() == b"$ok"  # the overlong line ends at its LF; the next is intact


def test_line_splitter_overflow_is_counted_not_stored():
    sp = P.LineSplitter(max_buffer=4096)
    sp.feed(b"a\n" * 4000)
    assert sp.pending == 4096 and sp.overflow == 8000 - 4096


def test_seq_grammar_and_limits():
    key = bytes(32)
    ok = P.encode(P.read(P.SEQ_MAX), key)
    assert P.decode_line(ok[:-1], key, P.Sender.HOST).seq == P.SEQ_MAX
    with pytest.raises(ValueError):
        P.encode(P.read(P.SEQ_MAX + 1), key)
    body = b"4294967296 READ"
    line = b"$" + body + b"*" + P.frame_mac(key, P.Sender.HOST, body)
    with pytest.raises(P.FrameError, match="sequence"):
        P.decode_line(line, key, P.Sender.HOST)
    body = b"01 READ"  # leading zero
    with pytest.raises(P.FrameError):
        P.decode_line(
            b"$" + body + b"*" + P.frame_mac(key, P.Sender.HOST, body), key, P.Sender.HOST
        )


def test_a_mac_verb_without_a_key_cannot_be_encoded():
    with pytest.raises(ValueError, match="session key"):
        P.encode(P.read(2))


def test_parse_reply_status_and_nak():
    key = bytes(32)
    st_ = P.Status(12, P.State.ACTIVE, P.VentReason.NONE, (1.0, math.nan))
    f = P.decode_line(P.encode(P.ack_status(7, "READ", st_), key, P.Sender.RIG)[:-1], key)
    r = P.parse_reply(f)
    assert r.status.state == P.State.ACTIVE and math.isnan(r.status.measured_pa[1])
    n = P.parse_reply(P.nak(8, "SET", P.NakCode.RANGE, "2"))
    assert n.code == P.NakCode.RANGE and n.code.number == 3 and n.detail == "2"
    with pytest.raises(P.ProtocolError):
        P.parse_reply(P.Frame(3, "ACK", ("READ", "1", "ACTIVE", "WDOG", "1", "0")))  # v1 reason
