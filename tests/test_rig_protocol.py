"""Protocol v1 framing: CRC vector, round trips, corruption detection, resynchronisation."""

import math
import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from iabcli.rig import protocol as P

field_chars = st.sampled_from([chr(c) for c in range(0x21, 0x7F) if chr(c) not in "$*"])
fields = st.text(field_chars, min_size=1, max_size=32)
verbs = st.text(st.sampled_from("ABCDEFGHIJKLMNOPQRSTUVWXYZ"), min_size=1, max_size=12)
frames = st.builds(
    P.Frame, st.integers(0, P.SEQ_MODULUS - 1), verbs, st.lists(fields, max_size=12).map(tuple)
)

SETTINGS = settings(derandomize=True, max_examples=300, deadline=None)


def test_crc_catalogue_check_value():
    # CRC-16/CCITT-FALSE ("CRC-16/IBM-3740") check value from the CRC catalogue
    assert P.crc16(b"123456789") == 0x29B1
    assert P.crc16(b"") == 0xFFFF


def test_crc_matches_bitwise_definition():
    def bitwise(data):
        crc = 0xFFFF
        for b in data:
            crc ^= b << 8
            for _ in range(8):
                crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        return crc

    for data in (b"0 HELLO 1 AB", b"12 SET 0 1000 20000", bytes(range(256))):
        assert P.crc16(data) == bitwise(data)


@pytest.mark.parametrize(
    "frame, wire",
    [
        # the test vectors of docs/rig-protocol.md, section 2.1
        (P.hello(0, "1A2B3C4D"), b"$0 HELLO 1 1A2B3C4D*33B2\n"),
        (P.set_pressures(12, [0, 1000, 20000]), b"$12 SET 0 1000 20000*EEBD\n"),
        (P.read(2), b"$2 READ*FADB\n"),
        (P.vent(5), b"$5 VENT*FA64\n"),
        (P.nak(6, "SET", "VENTED", "HOST"), b"$6 NAK SET VENTED HOST*66C8\n"),
    ],
)
def test_spec_test_vectors(frame, wire):
    assert P.encode(frame) == wire
    assert P.decode_line(wire[:-1]) == frame


@SETTINGS
@given(frames)
def test_round_trip(frame):
    line = P.encode(frame)
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert P.decode_line(line[:-1]) == frame
    assert P.decode_line(line[:-1] + b"\r") == frame


@SETTINGS
@given(frames, st.data())
def test_any_single_corrupted_byte_is_detected(frame, data):
    line = P.encode(frame)
    i = data.draw(st.integers(0, len(line) - 1), label="index")
    new = data.draw(st.integers(0, 255).filter(lambda b: b != line[i]), label="byte")
    bad = line[:i] + bytes([new]) + line[i + 1 :]
    dec = P.Decoder()
    out = dec.feed(bad) + dec.feed(b"\n")  # a following LF ends whatever the corruption left open
    got = [x for x in out if isinstance(x, P.Frame)]
    if i == len(line) - 1 and new == P.CR:
        # LF turned into CR: the frame is intact and is still delivered, unchanged, once the
        # next LF ends the line (a trailing CR is allowed); nothing corrupted gets through
        assert got == [frame]
    else:
        assert got == [], (bad, out)
        assert dec.errors >= 1


def test_lf_corrupted_to_cr_delivers_the_intact_frame_only():
    line = P.encode(P.read(3))
    dec = P.Decoder()
    assert dec.feed(line[:-1] + b"\r") == []
    assert dec.feed(b"\n") == [P.read(3)]


@SETTINGS
@given(st.binary(max_size=300), st.lists(frames, min_size=1, max_size=5))
def test_resynchronises_after_garbage(garbage, good):
    dec = P.Decoder()
    out = dec.feed(garbage + b"\n" + b"".join(P.encode(f) for f in good))
    got = [x for x in out if isinstance(x, P.Frame)]
    assert got[-len(good) :] == good


@SETTINGS
@given(st.lists(frames, min_size=1, max_size=5), st.data())
def test_decoder_is_independent_of_chunking(good, data):
    stream = b"".join(P.encode(f) for f in good)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8), label="cuts"))
    dec = P.Decoder()
    got = []
    prev = 0
    for c in [*cuts, len(stream)]:
        got += dec.feed(stream[prev:c])
        prev = c
    assert got == good


def test_garbage_without_lf_costs_only_the_next_frame():
    f1, f2 = P.read(1), P.read(2)
    out = P.Decoder().feed(b"\x00\xffnoise" + P.encode(f1) + P.encode(f2))
    assert [x for x in out if isinstance(x, P.Frame)] == [f2]
    assert isinstance(out[0], P.FrameError)


def test_overlong_line_is_discarded_once_and_stream_recovers():
    dec = P.Decoder()
    out = dec.feed(b"$" + b"A" * 2000)
    out += dec.feed(b"tail*0000\n" + P.encode(P.read(5)))
    errs = [x for x in out if isinstance(x, P.FrameError)]
    assert len(errs) == 1 and errs[0].reason == "length"
    assert [x for x in out if isinstance(x, P.Frame)] == [P.read(5)]


@pytest.mark.parametrize(
    "line, reason",
    [
        (b"12 READ*0000", "syntax"),  # no '$'
        (b"$12 READ*00", "syntax"),  # short CRC
        (b"$12 READ*abcd", "syntax"),  # lower-case hex
        (b"$012 READ*0000", "syntax"),  # leading zero in seq
        (b"$65536 READ*0000", "syntax"),  # seq out of range
        (b"$12 read*0000", "syntax"),  # lower-case verb
        (b"$12  READ*0000", "syntax"),  # double space
        (b"$12 READ $x*0000", "syntax"),  # '$' inside
        (b"$12 READ*0000", "crc"),
    ],
)
def test_decode_rejects(line, reason):
    with pytest.raises(P.FrameError) as exc:
        P.decode_line(line)
    assert exc.value.reason == reason


def test_encode_refuses_unrepresentable_frames():
    for bad in (
        P.Frame(70000, "READ"),
        P.Frame(1, "read"),
        P.Frame(1, "SET", ("a b",)),
        P.Frame(1, "SET", ("x*",)),
        P.Frame(1, "SET", ("",)),
    ):
        with pytest.raises(ValueError):
            P.encode(bad)
    with pytest.raises(TypeError):
        P.set_pressures(1, [1.5])
    with pytest.raises(ValueError):
        P.set_pressures(1, [])


def test_status_and_hello_replies_parse():
    st_ = P.Status(123456, P.ACTIVE, "NONE", (1000.0, math.nan, -12.0))
    ack = P.parse_reply(P.decode_line(P.encode(P.ack_status(7, P.SET, st_))[:-1]))
    assert ack.seq == 7 and ack.verb == P.SET
    assert ack.status.uptime_ms == 123456 and ack.status.state == P.ACTIVE
    assert ack.status.measured_pa[0] == 1000.0 and math.isnan(ack.status.measured_pa[1])
    info = P.HelloInfo(1, "fw-2.3", "0000BEEF", 500, (50000, 60000))
    h = P.parse_reply(P.decode_line(P.encode(P.ack_hello(0, info))[:-1]))
    assert h.hello == info and h.hello.channels == 2
    nak = P.parse_reply(P.decode_line(P.encode(P.nak(9, P.SET, "RANGE", "3"))[:-1]))
    assert (nak.code, nak.detail, nak.code_number) == ("RANGE", "3", 3)


@pytest.mark.parametrize(
    "fields",
    [
        ("SET", "1", "ACTIVE", "NONE", "3", "1", "2"),  # count says 3, carries 2
        ("SET", "x", "ACTIVE", "NONE", "1", "1"),  # bad uptime
        ("SET", "1", "BOGUS", "NONE", "1", "1"),  # bad state
        ("SET", "1", "ACTIVE", "NONE", "1", "1.5"),  # non-integer pressure
        ("HELLO", "1", "fw", "0", "500", "2", "100"),  # one limit for two channels
        ("FOO", "1"),
        (),
    ],
)
def test_malformed_acks_are_protocol_errors(fields):
    with pytest.raises(P.ProtocolError):
        P.parse_reply(P.Frame(1, P.ACK, fields))


def test_every_nak_code_has_a_distinct_number():
    assert len(set(P.NAK_CODES.values())) == len(P.NAK_CODES)
    with pytest.raises(ValueError):
        P.nak(1, "SET", "NOPE")
