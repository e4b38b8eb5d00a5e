"""Rig protocol v2: framing, CRC-16, MACs, the replay window and typed frames (pure, no I/O).

The normative specification is ``docs/rig-protocol.md``; this module is its reference
implementation and the constants below are the ones it names. A frame is one line::

    $<seq> <VERB>[ <field>]...*<CHECK>\\n

``<CHECK>`` is a CRC-16/CCITT-FALSE (4 upper-case hex digits) for the pre-authentication frames
HELLO, CHALLENGE and AUTH, and for every other frame the MAC: the first 16 bytes of
HMAC-SHA256(K_s, D || body) as 32 hex digits, D being ``H`` (host to rig) or ``R`` (rig to host).
Which check a frame carries is fixed by its verb. A receiver splits the stream at LF (every LF
is a resynchronisation point) and accepts a line only if it matches the grammar exactly and its
check verifies; anything else is discarded.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import RigError

PROTOCOL_VERSION = 2
MAX_LINE_BYTES = 512  # including '$', '*', the check and the terminating LF
MAX_CHANNELS = 32
MAX_FIELDS = 40
MAX_FIELD_BYTES = 64
SEQ_MAX = 4_294_967_295
MAX_PRESSURE_PA = 999_999  # the widest value a pressure field may carry (6 digits)
MAX_RATE_PA_S = 99_999_999
MAC_BYTES = 16
NONCE_BYTES = 16
MAX_BUFFER_BYTES = 4096  # per-link receive buffer bound of a rig

START = 0x24  # '$'
CHECK_MARK = 0x2A  # '*'


class Verb(enum.StrEnum):
    """Frame verbs (commands host -> rig, replies rig -> host)."""

    HELLO = "HELLO"
    CHALLENGE = "CHALLENGE"
    AUTH = "AUTH"
    SET = "SET"
    READ = "READ"
    HEARTBEAT = "HEARTBEAT"
    VENT = "VENT"
    ACK = "ACK"
    NAK = "NAK"


CRC_VERBS = frozenset({Verb.HELLO, Verb.CHALLENGE, Verb.AUTH})
STATUS_VERBS = frozenset({Verb.SET, Verb.READ, Verb.HEARTBEAT, Verb.VENT})


class State(enum.StrEnum):
    """Session state carried in every status block."""

    IDLE = "IDLE"
    ACTIVE = "ACTIVE"
    VENTED = "VENTED"


class VentReason(enum.StrEnum):
    """Why the rig vented (``NONE``: it has not)."""

    NONE = "NONE"
    HOST = "HOST"
    WATCHDOG = "WATCHDOG"
    LINK = "LINK"
    OVERPRESSURE = "OVERPRESSURE"
    SENSOR = "SENSOR"
    BOOT = "BOOT"
    NEWSESSION = "NEWSESSION"


class NakCode(enum.StrEnum):
    """NAK codes on the wire; :attr:`number` is for firmware enums and logs."""

    VERB = "VERB"
    ARGS = "ARGS"
    RANGE = "RANGE"
    VENTED = "VENTED"
    INTERNAL = "INTERNAL"
    BUSY = "BUSY"  # a verified AUTH while another link holds the session (spec section 7.2)

    @property
    def number(self) -> int:
        numbers = {"VERB": 1, "ARGS": 2, "RANGE": 3, "VENTED": 6, "INTERNAL": 8, "BUSY": 9}
        return numbers[self.value]


class Sender(enum.StrEnum):
    """The direction byte D of the MAC: who sent the frame."""

    HOST = "H"
    RIG = "R"


_SEQ_RE = re.compile(rb"0|[1-9][0-9]{0,9}")
_VERB_RE = re.compile(rb"[A-Z]{1,12}")
_FIELD_RE = re.compile(rb"[!-#%-)+-~]{1,64}")  # printable, no space, no '$' (0x24), no '*' (0x2A)
_CHECK_RE = re.compile(rb"[0-9A-F]{4}|[0-9A-F]{32}")
_INT_RE = re.compile(r"-?(0|[1-9][0-9]{0,5})")
_UINT_RE = re.compile(r"0|[1-9][0-9]{0,9}")
_HEX32_RE = re.compile(r"[0-9A-F]{32}")


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (``crc16(b"123456789") == 0x29B1``)."""
    crc = 0xFFFF
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


def frame_mac(session_key: bytes, sender: Sender, body: bytes) -> bytes:
    """The 32 upper-case hex digits of a frame's MAC: HMAC-SHA256(K_s, D || body)[:16]."""
    digest = hmac.new(session_key, sender.value.encode() + body, hashlib.sha256).digest()
    return digest[:MAC_BYTES].hex().upper().encode("ascii")


class FrameError(RigError, ValueError):
    """A line that is not a valid frame.

    ``reason`` is a short code: ``syntax``, ``length``, ``crc`` (bad CRC), ``mac`` (bad MAC or a
    MAC'd frame without a session key) or ``check`` (the wrong kind of check for the verb).
    """

    def __init__(self, reason: str, detail: str, raw: bytes = b""):
        self.reason = reason
        self.detail = detail
        self.raw = raw
        super().__init__(f"{reason}: {detail}")


class ProtocolError(RigError, ValueError):
    """A verified frame whose content breaks the protocol (wrong fields for its verb, bad value)."""


@dataclass(frozen=True)
class Frame:
    """One frame: sequence number, verb and fields (ASCII tokens)."""

    seq: int
    verb: str
    fields: tuple[str, ...] = ()

    def body(self) -> bytes:
        return " ".join([str(self.seq), self.verb, *self.fields]).encode("ascii")

    @property
    def authenticated(self) -> bool:
        """True if this frame carries a MAC (every verb but HELLO, CHALLENGE and AUTH)."""
        return self.verb not in CRC_VERBS


def encode(frame: Frame, session_key: bytes | None = None, sender: Sender = Sender.HOST) -> bytes:
    """The bytes of ``frame`` on the wire, LF-terminated.

    HELLO, CHALLENGE and AUTH get a CRC; every other frame a MAC under ``session_key`` with the
    direction byte of ``sender``.

    Raises
    ------
    ValueError
        If the frame cannot be represented (bad seq, verb or field, too long) or a MAC'd frame
        has no session key.
    """
    if not (0 <= frame.seq <= SEQ_MAX):
        raise ValueError(f"sequence number {frame.seq} outside 0..{SEQ_MAX}")
    if not _VERB_RE.fullmatch(frame.verb.encode("ascii", "replace")):
        raise ValueError(f"bad verb {frame.verb!r} (expected 1-12 upper-case letters)")
    if len(frame.fields) > MAX_FIELDS:
        raise ValueError(f"too many fields ({len(frame.fields)} > {MAX_FIELDS})")
    for f in frame.fields:
        if not _FIELD_RE.fullmatch(f.encode("ascii", "replace")):
            raise ValueError(
                f"bad field {f!r} (expected 1-64 printable ASCII characters, no space, '$' or '*')"
            )
    body = frame.body()
    if frame.authenticated:
        if session_key is None:
            raise ValueError(f"a {frame.verb} frame needs a session key (it carries a MAC)")
        check = frame_mac(session_key, sender, body)
    else:
        check = b"%04X" % crc16(body)
    line = b"$" + body + b"*" + check + b"\n"
    if len(line) > MAX_LINE_BYTES:
        raise ValueError(f"frame of {len(line)} bytes exceeds {MAX_LINE_BYTES}")
    return line


def decode_line(
    line: bytes, session_key: bytes | None = None, sender: Sender = Sender.RIG
) -> Frame:
    """Parse and verify one line (without its LF; a trailing CR is ignored).

    ``sender`` is who is expected to have sent it (the MAC's direction byte); ``session_key``
    verifies MAC'd frames (``None``: every MAC'd frame is refused).

    Raises
    ------
    FrameError
        ``syntax``, ``length``, ``check``, ``crc`` or ``mac`` (see :class:`FrameError`).
    """
    raw = line
    if line.endswith(b"\r"):
        line = line[:-1]
    if len(line) + 1 > MAX_LINE_BYTES:
        raise FrameError("length", f"line of {len(line) + 1} bytes exceeds {MAX_LINE_BYTES}", raw)
    star = line.rfind(b"*")
    if len(line) < 8 or line[0] != START or star < 0:
        raise FrameError("syntax", "expected $<body>*<check>", raw)
    body, check = line[1:star], line[star + 1 :]
    if not _CHECK_RE.fullmatch(check):
        raise FrameError("syntax", "check is not 4 or 32 upper-case hex digits", raw)
    tokens = body.split(b" ")
    if len(tokens) < 2 or len(tokens) > MAX_FIELDS + 2:
        raise FrameError("syntax", "expected <seq> <VERB> [fields]", raw)
    if not _SEQ_RE.fullmatch(tokens[0]) or int(tokens[0]) > SEQ_MAX:
        raise FrameError("syntax", "bad sequence number", raw)
    if not _VERB_RE.fullmatch(tokens[1]):
        raise FrameError("syntax", "bad verb", raw)
    for tok in tokens[2:]:
        if not _FIELD_RE.fullmatch(tok):
            raise FrameError("syntax", "bad field", raw)
    verb = tokens[1].decode("ascii")
    if verb in CRC_VERBS:
        if len(check) != 4:
            raise FrameError("check", f"{verb} carries a CRC, not a MAC", raw)
        if crc16(body) != int(check, 16):
            raise FrameError("crc", "CRC mismatch", raw)
    else:
        if len(check) != 2 * MAC_BYTES:
            raise FrameError("check", f"{verb} carries a MAC, not a CRC", raw)
        if session_key is None:
            raise FrameError("mac", "MAC'd frame without a session", raw)
        if not hmac.compare_digest(frame_mac(session_key, sender, body), check):
            raise FrameError("mac", "MAC mismatch", raw)
    return Frame(int(tokens[0]), verb, tuple(t.decode("ascii") for t in tokens[2:]))


class LineSplitter:
    """Split a byte stream into lines at LF, bounded: a line over :data:`MAX_LINE_BYTES` is
    dropped up to its LF, and at most ``max_buffer`` bytes are ever held.

    ``overflow`` counts bytes dropped because the buffer was full, ``overlong`` dropped lines.
    """

    def __init__(self, max_buffer: int = MAX_BUFFER_BYTES):
        self._buf = bytearray()
        self._discarding = False
        self.max_buffer = max_buffer
        self.overflow = 0
        self.overlong = 0

    def feed(self, data: bytes) -> None:
        """Buffer ``data`` (what does not fit in ``max_buffer`` is dropped and counted)."""
        room = self.max_buffer - len(self._buf)
        if len(data) > room:
            self.overflow += len(data) - max(room, 0)
            data = data[: max(room, 0)]
        self._buf.extend(data)

    def next_line(self) -> bytes | None:
        """The next complete non-empty line (LF removed), or ``None`` if there is none yet."""
        while True:
            i = self._buf.find(b"\n")
            if i < 0:
                if len(self._buf) >= MAX_LINE_BYTES:
                    self._buf.clear()
                    if not self._discarding:
                        self.overlong += 1
                    self._discarding = True
                return None
            line = bytes(self._buf[:i])
            del self._buf[: i + 1]
            if self._discarding or len(line) + 1 > MAX_LINE_BYTES:
                if not self._discarding:
                    self.overlong += 1
                self._discarding = False
                continue
            if line in (b"", b"\r"):
                continue
            return line

    def clear(self) -> None:
        self._buf.clear()
        self._discarding = False

    @property
    def pending(self) -> int:
        """Bytes buffered."""
        return len(self._buf)

    @property
    def ready(self) -> bool:
        """True if :meth:`next_line` has something to do (a complete or an overlong line)."""
        return b"\n" in self._buf or len(self._buf) >= MAX_LINE_BYTES


class Decoder:
    """Incremental receiver: feed bytes, get verified frames and framing errors in order.

    ``session_key`` (settable) verifies MAC'd frames sent by ``sender``.
    """

    def __init__(self, session_key: bytes | None = None, sender: Sender = Sender.RIG):
        self.session_key = session_key
        self.sender = sender
        self._lines = LineSplitter(max_buffer=1 << 20)
        self.frames = 0
        self.errors = 0

    def feed(self, data: bytes) -> list[Frame | FrameError]:
        out: list[Frame | FrameError] = []
        overlong = self._lines.overlong
        self._lines.feed(data)
        while (line := self._lines.next_line()) is not None:
            try:
                out.append(decode_line(line, self.session_key, self.sender))
                self.frames += 1
            except FrameError as exc:
                out.append(exc)
                self.errors += 1
        for _ in range(self._lines.overlong - overlong):
            out.append(FrameError("length", f"line exceeds {MAX_LINE_BYTES} bytes"))
            self.errors += 1
        return out

    @property
    def pending(self) -> int:
        return self._lines.pending


class Acceptance(enum.StrEnum):
    """What the rig does with a verified command frame (:meth:`ReplayWindow.classify`)."""

    NEW = "new"  # execute it
    RETRANSMISSION = "retransmission"  # resend the cached reply, do not execute
    STALE = "stale"  # discard silently (a replay or an old frame)


class ReplayWindow:
    """The rig's sequence rule: a command is new if its seq exceeds the last accepted one; an
    exact repeat of the last accepted command (same seq, same body) is a retransmission; anything
    else is stale. Holds the cached reply to the last accepted command."""

    def __init__(self, last_seq: int, last_body: bytes, last_reply: bytes | None = None):
        self.last_seq = last_seq
        self.last_body = last_body
        self.last_reply = last_reply

    def classify(self, frame: Frame) -> Acceptance:
        if frame.seq > self.last_seq:
            return Acceptance.NEW
        if frame.seq == self.last_seq and frame.body() == self.last_body:
            return Acceptance.RETRANSMISSION
        return Acceptance.STALE

    def accept(self, frame: Frame, reply: bytes) -> None:
        """Record ``frame`` (classified NEW) as the last accepted command and its ``reply``."""
        self.last_seq = frame.seq
        self.last_body = frame.body()
        self.last_reply = reply


# --------------------------------------------------------------------------------------------
# Values


def format_pressure(pa: int) -> str:
    if not isinstance(pa, int) or isinstance(pa, bool):
        raise TypeError(f"pressures on the wire are integers in Pa (got {pa!r})")
    if abs(pa) > MAX_PRESSURE_PA:
        raise ValueError(f"pressure {pa} Pa outside +-{MAX_PRESSURE_PA}")
    return str(pa)


def parse_int(text: str, what: str) -> int:
    if not _INT_RE.fullmatch(text):
        raise ProtocolError(f"{what}: expected an integer, got {text!r}")
    return int(text)


def parse_uint(text: str, what: str, maximum: int = SEQ_MAX) -> int:
    if not _UINT_RE.fullmatch(text) or int(text) > maximum:
        raise ProtocolError(f"{what}: expected an integer in 0..{maximum}, got {text!r}")
    return int(text)


def parse_measured(text: str, what: str) -> float:
    """A measured pressure field: an integer in Pa, or ``NAN`` for a failed sensor."""
    if text == "NAN":
        return math.nan
    return float(parse_int(text, what))


def is_nonce(text: str) -> bool:
    """True for 32 upper-case hex digits (a 16-byte nonce)."""
    return _HEX32_RE.fullmatch(text) is not None


# --------------------------------------------------------------------------------------------
# Typed frames


def hello(host_nonce: str) -> Frame:
    """``$0 HELLO 2 <hn>``."""
    if not is_nonce(host_nonce):
        raise ValueError(f"nonce must be 32 upper-case hex digits (got {host_nonce!r})")
    return Frame(0, Verb.HELLO, (str(PROTOCOL_VERSION), host_nonce))


def challenge(rig_nonce: str) -> Frame:
    """``$0 CHALLENGE 2 <rn>``."""
    if not is_nonce(rig_nonce):
        raise ValueError(f"nonce must be 32 upper-case hex digits (got {rig_nonce!r})")
    return Frame(0, Verb.CHALLENGE, (str(PROTOCOL_VERSION), rig_nonce))


def set_pressures(seq: int, pressures_pa: Sequence[int]) -> Frame:
    """``SET <p_0> ... <p_{N-1}>``: absolute setpoints for every channel, integer Pa gauge."""
    if not (1 <= len(pressures_pa) <= MAX_CHANNELS):
        raise ValueError(f"SET needs 1..{MAX_CHANNELS} channels (got {len(pressures_pa)})")
    return Frame(seq, Verb.SET, tuple(format_pressure(p) for p in pressures_pa))


def read(seq: int) -> Frame:
    return Frame(seq, Verb.READ)


def vent(seq: int) -> Frame:
    return Frame(seq, Verb.VENT)


def heartbeat(seq: int) -> Frame:
    return Frame(seq, Verb.HEARTBEAT)


@dataclass(frozen=True)
class SessionLimits:
    """Per-channel setpoint limits (Pa) and the |dP/dt| limit (Pa/s) of a session.

    Raises
    ------
    ValueError
        If a value is outside what the protocol carries.
    """

    limits_pa: tuple[int, ...]
    rate_pa_s: int

    def __post_init__(self) -> None:
        n = len(self.limits_pa)
        if not (1 <= n <= MAX_CHANNELS):
            raise ValueError(f"a session needs 1..{MAX_CHANNELS} channel limits (got {n})")
        for lim in self.limits_pa:
            if not (1 <= lim <= MAX_PRESSURE_PA):
                raise ValueError(f"limit {lim} Pa outside 1..{MAX_PRESSURE_PA}")
        if not (1 <= self.rate_pa_s <= MAX_RATE_PA_S):
            raise ValueError(f"rate {self.rate_pa_s} Pa/s outside 1..{MAX_RATE_PA_S}")

    @property
    def channels(self) -> int:
        return len(self.limits_pa)


@dataclass(frozen=True)
class SessionInfo:
    """What a rig reports in its ACK AUTH: itself and the session's effective limits."""

    firmware: str
    boot_id: str
    watchdog_ms: int
    limits_pa: tuple[int, ...]
    rate_pa_s: int

    @property
    def channels(self) -> int:
        return len(self.limits_pa)

    def fields(self) -> tuple[str, ...]:
        return (
            Verb.AUTH,
            self.firmware,
            self.boot_id,
            str(self.watchdog_ms),
            str(self.channels),
            *(str(x) for x in self.limits_pa),
            str(self.rate_pa_s),
        )


@dataclass(frozen=True)
class Status:
    """The status block: rig clock, state, vent reason, measured pressures (``nan``: failed)."""

    uptime_ms: int
    state: State
    reason: VentReason
    measured_pa: tuple[float, ...]

    def fields(self, verb: str) -> tuple[str, ...]:
        meas = tuple("NAN" if math.isnan(m) else str(round(m)) for m in self.measured_pa)
        return (verb, str(self.uptime_ms), self.state, self.reason, str(len(meas)), *meas)


@dataclass(frozen=True)
class Ack:
    seq: int
    verb: str
    session: SessionInfo | None = None
    status: Status | None = None


@dataclass(frozen=True)
class Nak:
    seq: int
    verb: str
    code: NakCode
    detail: str | None = None


def ack_auth(info: SessionInfo) -> Frame:
    return Frame(1, Verb.ACK, info.fields())


def ack_status(seq: int, verb: str, status: Status) -> Frame:
    return Frame(seq, Verb.ACK, status.fields(verb))


def nak(seq: int, verb: str, code: NakCode, detail: str | None = None) -> Frame:
    fields = (verb, code.value) if detail is None else (verb, code.value, detail)
    return Frame(seq, Verb.NAK, fields)


def parse_challenge(frame: Frame) -> str:
    """The rig nonce of a CHALLENGE frame.

    Raises
    ------
    ProtocolError
        If ``frame`` is not ``$0 CHALLENGE 2 <rn>``.
    """
    f = frame.fields
    if (
        frame.verb != Verb.CHALLENGE
        or frame.seq != 0
        or len(f) != 2
        or f[0] != str(PROTOCOL_VERSION)
        or not is_nonce(f[1])
    ):
        raise ProtocolError(f"malformed CHALLENGE {frame!r}")
    return f[1]


def _parse_session(f: tuple[str, ...]) -> SessionInfo:
    if len(f) < 7:
        raise ProtocolError(f"short ACK AUTH {f!r}")
    firmware, boot_id = f[1], f[2]
    watchdog_ms = parse_uint(f[3], "watchdog_ms")
    n = parse_uint(f[4], "channels")
    if not (1 <= n <= MAX_CHANNELS) or len(f) != 6 + n:
        raise ProtocolError(f"ACK AUTH reports {n} channels but carries {len(f) - 6} limits")
    limits = tuple(parse_uint(x, "limit", MAX_PRESSURE_PA) for x in f[5 : 5 + n])
    rate = parse_uint(f[5 + n], "rate", MAX_RATE_PA_S)
    if watchdog_ms <= 0 or rate <= 0 or any(x <= 0 for x in limits):
        raise ProtocolError("ACK AUTH with a non-positive watchdog, limit or rate")
    return SessionInfo(firmware, boot_id, watchdog_ms, limits, rate)


def _parse_status(verb: str, f: tuple[str, ...]) -> Status:
    if len(f) < 5:
        raise ProtocolError(f"short {verb} ACK {f!r}")
    uptime = parse_uint(f[1], "uptime")
    try:
        state, reason = State(f[2]), VentReason(f[3])
    except ValueError:
        raise ProtocolError(f"bad state/reason {f[2]!r}/{f[3]!r}") from None
    n = parse_uint(f[4], "channels")
    if not (1 <= n <= MAX_CHANNELS) or len(f) != 5 + n:
        raise ProtocolError(f"{verb} ACK reports {n} channels but carries {len(f) - 5} pressures")
    meas = tuple(parse_measured(x, "pressure") for x in f[5:])
    return Status(uptime, state, reason, meas)


def parse_reply(frame: Frame) -> Ack | Nak:
    """Interpret a verified rig -> host frame.

    Raises
    ------
    ProtocolError
        If the frame is not a well-formed ACK or NAK.
    """
    f = frame.fields
    if frame.verb == Verb.NAK:
        if len(f) not in (2, 3) or not _VERB_RE.fullmatch(f[0].encode("ascii", "replace")):
            raise ProtocolError(f"malformed NAK {f!r}")
        try:
            code = NakCode(f[1])
        except ValueError:
            raise ProtocolError(f"unknown NAK code {f[1]!r}") from None
        return Nak(frame.seq, f[0], code, f[2] if len(f) == 3 else None)
    if frame.verb != Verb.ACK:
        raise ProtocolError(f"expected ACK or NAK, got {frame.verb!r}")
    if not f:
        raise ProtocolError("ACK without the verb it acknowledges")
    if f[0] == Verb.AUTH:
        return Ack(frame.seq, f[0], session=_parse_session(f))
    if f[0] in STATUS_VERBS:
        return Ack(frame.seq, f[0], status=_parse_status(f[0], f))
    raise ProtocolError(f"ACK of unknown verb {f[0]!r}")
