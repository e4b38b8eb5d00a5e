"""Firmware codec (firmware/iabfw/codec.py) against the spec's test vectors and independent
references: ``hmac``/``hashlib`` for the MACs, a bitwise CRC for the CRC, random mutation."""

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

SPEC = (REPO / "docs" / "rig-protocol.md").read_text()
VECTORS = SPEC.split("<!-- vectors:begin", 1)[1].split("<!-- vectors:end -->", 1)[0]
KEY = bytes.fromhex(re.search(r"```\n([0-9A-F]{64})\n```", VECTORS).group(1))


def _item(name):
    return re.search(r"\| " + re.escape(name) + r" \| `([^`]*)` \|", VECTORS).group(1)


HN, RN = _item("host nonce hn"), _item("rig nonce rn")
KS = bytes.fromhex(_item("K_s (hex)"))
FRAMES = re.findall(r"^([HR])  (\$[^*\n]*\*[0-9A-F]+)", VECTORS, re.M)


def bitwise_crc(data):
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_vectors_were_found_in_the_spec():
    assert len(KEY) == 32 and len(FRAMES) >= 20
    assert FRAMES[0][1].startswith("$0 HELLO 2 ") and FRAMES[3][1].startswith("$1 ACK AUTH ")


def test_crc_check_value():
    assert C.crc16(b"123456789") == 0x29B1
    assert C.crc_text(b"123456789") == b"29B1"


def test_auth_tag_and_session_key_reproduce_the_spec():
    auth = next(f for d, f in FRAMES if " AUTH " in f and d == "H")
    body = auth[1 : auth.index("*")].encode()
    tag = body.rsplit(b" ", 1)[1]
    prefix = body[: -len(tag) - 1]
    k = C.Hmac(KEY)
    assert C.auth_tag(k, RN.encode(), HN.encode(), prefix) == tag == _item("AUTH tag").encode()
    assert C.session_key(k, RN.encode(), HN.encode()) == KS


@pytest.mark.parametrize("direction,frame", FRAMES)
def test_every_vector_frame_encodes_byte_for_byte(direction, frame):
    body = frame[1 : frame.index("*")].encode()
    d = C.DIR_HOST if direction == "H" else C.DIR_RIG
    assert C.encode(body, C.Hmac(KS), d) == frame.encode() + b"\n"
    line = frame.encode()
    body2, tokens, check = C.split_line(line)
    assert body2 == body and C.verify(body, tokens[1], check, C.Hmac(KS), d)
    other = C.DIR_RIG if d == C.DIR_HOST else C.DIR_HOST
    if tokens[1] not in C.CRC_VERBS:  # direction separation: a reflected frame is refused
        assert not C.verify(body, tokens[1], check, C.Hmac(KS), other)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.binary(max_size=200), st.binary(max_size=300))
def test_hmac_matches_the_standard_library(key, msg):
    assert C.hmac_sha256(key, msg) == hmac.new(key, msg, hashlib.sha256).digest()


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.binary(max_size=64))
def test_crc_matches_a_bitwise_reference(data):
    assert C.crc16(data) == bitwise_crc(data)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.binary(min_size=1, max_size=24), st.binary(min_size=1, max_size=24))
def test_constant_time_compare_is_equality(a, b):
    assert C.equal_ct(a, b) == (a == b)
    assert C.equal_ct(a, a)


_token = st.text(alphabet="ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.", min_size=1, max_size=12)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from(["SET", "READ", "VENT", "HEARTBEAT", "ACK", "NAK"]),
    st.lists(_token, max_size=8),
    st.integers(0, 10_000),
    st.integers(0, 255),
)
def test_any_changed_byte_is_refused(seq, verb, fields, pos, value):
    mac = C.Hmac(KS)
    body = " ".join([str(seq), verb, *fields]).encode()
    frame = C.encode(body, mac, C.DIR_HOST)[:-1]
    i = pos % len(frame)
    if frame[i] == value:
        return
    bad = frame[:i] + bytes([value]) + frame[i + 1 :]
    parts = C.split_line(bad)
    if value == 13 and i == len(frame) - 1:
        return  # a trailing CR is tolerated but then the MAC lost a digit: split refuses it
    assert parts is None or not C.verify(parts[0], parts[1][1], parts[2], mac, C.DIR_HOST)
    # a wrong key never verifies either
    ok = C.split_line(frame)
    assert not C.verify(ok[0], ok[1][1], ok[2], C.Hmac(bytes(32)), C.DIR_HOST)


def test_grammar_edges():
    mac = C.Hmac(KS)
    good = C.encode(b"4294967295 READ", mac, C.DIR_HOST)[:-1]
    assert C.split_line(good)[1][0] == 2**32 - 1
    assert C.split_line(good + b"\r") is not None  # one CR before LF is tolerated
    for body in (b"4294967296 READ", b"01 READ", b"1 read", b"1  READ", b"1 READ ", b"-1 READ"):
        line = b"$" + body + b"*" + C.mac_text(mac, C.DIR_HOST, body)
        assert C.split_line(line) is None, body
    assert C.split_line(b"$1 SET " + b"9" * 65 + b"*" + b"0" * 32) is None  # field > 64
    assert C.split_line(b"$1 READ*ABC") is None and C.split_line(b"$1 READ*abcd") is None
    many = b"1 SET " + b" ".join([b"1"] * 41)
    assert C.split_line(b"$" + many + b"*" + C.mac_text(mac, C.DIR_HOST, many)) is None
    # the check kind is fixed by the verb
    hello = b"0 HELLO 2 " + HN.encode()
    assert not C.verify(hello, b"HELLO", C.mac_text(mac, C.DIR_HOST, hello), mac, C.DIR_HOST)
    read = b"3 READ"
    assert not C.verify(read, b"READ", C.crc_text(read), mac, C.DIR_HOST)
    assert not C.verify(read, b"READ", C.mac_text(mac, C.DIR_HOST, read), None, C.DIR_HOST)


def test_integer_fields():
    assert C.parse_integer(b"0") == 0 and C.parse_integer(b"-0") == 0
    assert C.parse_integer(b"-120000") == -120000 and C.parse_integer(b"9" * 20) == 10**20 - 1
    for bad in (b"", b"-", b"01", b"1.0", b"+1", b"1e3", b"NAN", b"--1"):
        assert C.parse_integer(bad) is None, bad
    assert C.parse_int(b"1000000", 1, 999999) is None and C.parse_int(b"5", 1, 9) == 5


def test_line_buffer_resynchronises_and_stays_bounded():
    lb = C.LineBuffer()
    assert lb.feed(b"junk\n$1 READ*00\r\n\n\r\n") == [b"junk", b"$1 READ*00\r"]
    assert lb.feed(b"$2 RE") == [] and lb.pending == 5
    assert lb.feed(b"AD*1\n") == [b"$2 READ*1"]
    # 1 MB without LF: at most one line's worth is ever held, then the next LF resynchronises
    for _ in range(256):
        lb.feed(b"x" * 4096)
        assert lb.pending < C.MAX_LINE
    assert lb.errors == 1
    assert lb.feed(b"tail\n$3 READ*2\n") == [b"$3 READ*2"]
    # exactly 512 bytes from '$' to LF is allowed, 513 is not
    ok = b"$" + b"a" * 510
    assert lb.feed(ok + b"\n") == [ok]
    assert lb.feed(ok + b"b\n") == [] and lb.errors == 2
