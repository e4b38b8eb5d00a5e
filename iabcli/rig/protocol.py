"""Rig protocol v1: framing, CRC-16 and the typed commands and replies (pure, no I/O).

The normative specification is ``docs/rig-protocol.md``; this module is its reference
implementation and the constants below are the ones it names.

A frame is one line of printable ASCII::

    $<seq> <VERB>[ <field>]...*<CRC>\\n

``<CRC>`` is four upper-case hex digits of CRC-16/CCITT-FALSE (polynomial 0x1021, init 0xFFFF,
no reflection, xorout 0x0000) over the bytes strictly between ``$`` and ``*``. A receiver splits
the byte stream at LF and accepts a line only if it matches the grammar exactly and the CRC agrees;
every LF is a resynchronisation point, so garbage costs at most the frame it touches.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

PROTOCOL_VERSION = 1
MAX_LINE_BYTES = 512  # including '$', '*', CRC and the terminating LF
MAX_CHANNELS = 32
MAX_FIELDS = 40
MAX_FIELD_BYTES = 32
SEQ_MODULUS = 65536
MAX_PRESSURE_PA = 999_999  # the widest value a pressure field may carry (6 digits)

START = 0x24  # '$'
CRC_MARK = 0x2A  # '*'
LF = 0x0A
CR = 0x0D

# Commands (host -> rig)
HELLO = "HELLO"
SET = "SET"
READ = "READ"
VENT = "VENT"
HEARTBEAT = "HEARTBEAT"
COMMANDS = (HELLO, SET, READ, VENT, HEARTBEAT)

# Replies (rig -> host)
ACK = "ACK"
NAK = "NAK"

# Rig states and vent reasons (carried in every status block)
IDLE = "IDLE"
ACTIVE = "ACTIVE"
VENTED = "VENTED"
STATES = (IDLE, ACTIVE, VENTED)
REASONS = ("NONE", "HOST", "WDOG", "FAULT")

# NAK error codes: wire name -> numeric code (the number is for firmware enums and logs)
NAK_CODES: dict[str, int] = {
    "VERB": 1,  # unknown command verb
    "ARGS": 2,  # wrong number or format of fields
    "RANGE": 3,  # a value outside its allowed range (detail: 0-based channel index)
    "SEQ": 4,  # sequence number out of order (detail: the sequence number expected)
    "NOSESSION": 5,  # no HELLO since boot
    "VENTED": 6,  # SET refused: the rig is latched vented (detail: the vent reason)
    "VERSION": 7,  # unsupported protocol version (detail: highest version supported)
    "INTERNAL": 8,  # rig-internal failure; the rig has vented
}

_SEQ_RE = re.compile(rb"0|[1-9][0-9]{0,4}")
_VERB_RE = re.compile(rb"[A-Z]{1,12}")
_FIELD_RE = re.compile(rb"[!-#%-)+-~]{1,32}")  # printable, no space, no '$' (0x24), no '*' (0x2A)
_HEX4_RE = re.compile(rb"[0-9A-F]{4}")
_INT_RE = re.compile(r"-?(0|[1-9][0-9]{0,5})")
_UPTIME_RE = re.compile(r"0|[1-9][0-9]{0,9}")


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
    """CRC-16/CCITT-FALSE of ``data``.

    Polynomial 0x1021, initial value 0xFFFF, input and output not reflected, final xor 0x0000.
    ``crc16(b"123456789") == 0x29B1`` (the catalogue check value).
    """
    crc = 0xFFFF
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


class FrameError(ValueError):
    """A line that is not a valid frame. ``reason`` is a short code: ``crc``, ``syntax``, ``length``."""

    def __init__(self, reason: str, detail: str, raw: bytes = b""):
        self.reason = reason
        self.detail = detail
        self.raw = raw
        super().__init__(f"{reason}: {detail}")


class ProtocolError(ValueError):
    """A CRC-valid frame whose content breaks the protocol (wrong fields for its verb, bad value)."""


@dataclass(frozen=True)
class Frame:
    """One frame: sequence number, verb and fields (ASCII tokens)."""

    seq: int
    verb: str
    fields: tuple[str, ...] = ()

    def body(self) -> bytes:
        parts = [str(self.seq), self.verb, *self.fields]
        return " ".join(parts).encode("ascii")


def encode(frame: Frame) -> bytes:
    """The bytes of ``frame`` on the wire, LF-terminated.

    Raises
    ------
    ValueError
        If the frame cannot be represented (bad sequence number, verb or field, too long).
    """
    if not (0 <= frame.seq < SEQ_MODULUS):
        raise ValueError(f"sequence number {frame.seq} outside 0..{SEQ_MODULUS - 1}")
    if not _VERB_RE.fullmatch(frame.verb.encode("ascii", "replace")):
        raise ValueError(f"bad verb {frame.verb!r} (expected 1-12 upper-case letters)")
    if len(frame.fields) > MAX_FIELDS:
        raise ValueError(f"too many fields ({len(frame.fields)} > {MAX_FIELDS})")
    for f in frame.fields:
        if not _FIELD_RE.fullmatch(f.encode("ascii", "replace")):
            raise ValueError(
                f"bad field {f!r} (expected 1-32 printable ASCII characters, no space, '$' or '*')"
            )
    body = frame.body()
    line = b"$" + body + b"*" + b"%04X" % crc16(body) + b"\n"
    if len(line) > MAX_LINE_BYTES:
        raise ValueError(f"frame of {len(line)} bytes exceeds {MAX_LINE_BYTES}")
    return line


def decode_line(line: bytes) -> Frame:
    """Parse one line (without its LF; a trailing CR is ignored) into a :class:`Frame`.

    Raises
    ------
    FrameError
        ``syntax`` if the line does not match the grammar, ``crc`` if the CRC disagrees,
        ``length`` if it is longer than the protocol allows.
    """
    raw = line
    if line.endswith(b"\r"):
        line = line[:-1]
    if len(line) + 1 > MAX_LINE_BYTES:
        raise FrameError("length", f"line of {len(line) + 1} bytes exceeds {MAX_LINE_BYTES}", raw)
    if len(line) < 8 or line[0] != START or line[-5] != CRC_MARK:
        raise FrameError("syntax", "expected $<body>*<CRC>", raw)
    body, crc_text = line[1:-5], line[-4:]
    if not _HEX4_RE.fullmatch(crc_text):
        raise FrameError("syntax", "CRC is not four upper-case hex digits", raw)
    tokens = body.split(b" ")
    if len(tokens) < 2 or len(tokens) > MAX_FIELDS + 2:
        raise FrameError("syntax", "expected <seq> <VERB> [fields]", raw)
    if not _SEQ_RE.fullmatch(tokens[0]) or int(tokens[0]) >= SEQ_MODULUS:
        raise FrameError("syntax", "bad sequence number", raw)
    if not _VERB_RE.fullmatch(tokens[1]):
        raise FrameError("syntax", "bad verb", raw)
    for tok in tokens[2:]:
        if not _FIELD_RE.fullmatch(tok):
            raise FrameError("syntax", "bad field", raw)
    if crc16(body) != int(crc_text, 16):
        raise FrameError(
            "crc",
            f"CRC mismatch (frame says {crc_text.decode()}, body gives {crc16(body):04X})",
            raw,
        )
    return Frame(
        int(tokens[0]), tokens[1].decode("ascii"), tuple(t.decode("ascii") for t in tokens[2:])
    )


class Decoder:
    """Incremental receiver: feed bytes, get frames and framing errors in arrival order.

    Empty lines (a bare LF, which a sender may emit to flush a partial line) are ignored. A line
    longer than :data:`MAX_LINE_BYTES` is discarded up to its LF and reported once as ``length``.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overlong = False
        self.frames = 0
        self.errors = 0

    def feed(self, data: bytes) -> list[Frame | FrameError]:
        out: list[Frame | FrameError] = []
        self._buf.extend(data)
        while True:
            i = self._buf.find(b"\n")
            if i < 0:
                if len(self._buf) >= MAX_LINE_BYTES:
                    if not self._overlong:
                        out.append(
                            FrameError(
                                "length",
                                f"line exceeds {MAX_LINE_BYTES} bytes",
                                bytes(self._buf[:64]),
                            )
                        )
                        self.errors += 1
                    self._overlong = True
                    self._buf.clear()
                break
            line = bytes(self._buf[:i])
            del self._buf[: i + 1]
            if self._overlong:
                self._overlong = False
                continue
            if line in (b"", b"\r"):
                continue
            try:
                out.append(decode_line(line))
                self.frames += 1
            except FrameError as exc:
                out.append(exc)
                self.errors += 1
        return out

    @property
    def pending(self) -> int:
        """Bytes buffered of an unfinished line."""
        return len(self._buf)


# --------------------------------------------------------------------------------------------
# Typed payloads


def next_seq(seq: int) -> int:
    return (seq + 1) % SEQ_MODULUS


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


def parse_measured(text: str, what: str) -> float:
    """A measured pressure field: an integer in Pa, or ``NAN`` for a failed sensor."""
    if text == "NAN":
        return math.nan
    return float(parse_int(text, what))


def hello(seq: int, nonce: str, version: int = PROTOCOL_VERSION) -> Frame:
    """``HELLO <version> <nonce>``: open a session (vents the rig). ``nonce``: 1-8 hex digits."""
    if not re.fullmatch(r"[0-9A-F]{1,8}", nonce):
        raise ValueError(f"nonce must be 1-8 upper-case hex digits (got {nonce!r})")
    return Frame(seq, HELLO, (str(version), nonce))


def set_pressures(seq: int, pressures_pa: Sequence[int]) -> Frame:
    """``SET <p_0> ... <p_{N-1}>``: absolute setpoints for every channel, integer Pa gauge."""
    if not (1 <= len(pressures_pa) <= MAX_CHANNELS):
        raise ValueError(f"SET needs 1..{MAX_CHANNELS} channels (got {len(pressures_pa)})")
    return Frame(seq, SET, tuple(format_pressure(p) for p in pressures_pa))


def read(seq: int) -> Frame:
    return Frame(seq, READ)


def vent(seq: int) -> Frame:
    return Frame(seq, VENT)


def heartbeat(seq: int) -> Frame:
    return Frame(seq, HEARTBEAT)


@dataclass(frozen=True)
class HelloInfo:
    """What a rig reports in its HELLO acknowledgement."""

    version: int
    firmware: str
    boot_id: str
    watchdog_ms: int
    limits_pa: tuple[int, ...]

    @property
    def channels(self) -> int:
        return len(self.limits_pa)

    def fields(self) -> tuple[str, ...]:
        return (
            HELLO,
            str(self.version),
            self.firmware,
            self.boot_id,
            str(self.watchdog_ms),
            str(self.channels),
            *(str(x) for x in self.limits_pa),
        )


@dataclass(frozen=True)
class Status:
    """The status block of every ACK but HELLO's: rig clock, state, vent reason, measured pressures.

    ``measured_pa`` holds floats so that a failed sensor (``NAN`` on the wire) is ``math.nan``.
    """

    uptime_ms: int
    state: str
    reason: str
    measured_pa: tuple[float, ...]

    def fields(self, verb: str) -> tuple[str, ...]:
        meas = tuple("NAN" if math.isnan(m) else str(round(m)) for m in self.measured_pa)
        return (verb, str(self.uptime_ms), self.state, self.reason, str(len(meas)), *meas)


@dataclass(frozen=True)
class Ack:
    seq: int
    verb: str
    hello: HelloInfo | None = None
    status: Status | None = None


@dataclass(frozen=True)
class Nak:
    seq: int
    verb: str
    code: str
    detail: str | None = None

    @property
    def code_number(self) -> int:
        return NAK_CODES.get(self.code, 0)


def ack_hello(seq: int, info: HelloInfo) -> Frame:
    return Frame(seq, ACK, info.fields())


def ack_status(seq: int, verb: str, status: Status) -> Frame:
    return Frame(seq, ACK, status.fields(verb))


def nak(seq: int, verb: str, code: str, detail: str | None = None) -> Frame:
    if code not in NAK_CODES:
        raise ValueError(f"unknown NAK code {code!r}")
    fields = (verb, code) if detail is None else (verb, code, detail)
    return Frame(seq, NAK, fields)


def parse_reply(frame: Frame) -> Ack | Nak:
    """Interpret a rig -> host frame.

    Raises
    ------
    ProtocolError
        If the frame is not a well-formed ACK or NAK.
    """
    f = frame.fields
    if frame.verb == NAK:
        if len(f) not in (2, 3) or not _VERB_RE.fullmatch(f[0].encode("ascii", "replace")):
            raise ProtocolError(f"malformed NAK {f!r}")
        if f[1] not in NAK_CODES:
            raise ProtocolError(f"unknown NAK code {f[1]!r}")
        return Nak(frame.seq, f[0], f[1], f[2] if len(f) == 3 else None)
    if frame.verb != ACK:
        raise ProtocolError(f"expected ACK or NAK, got {frame.verb!r}")
    if not f:
        raise ProtocolError("ACK without the verb it acknowledges")
    verb = f[0]
    if verb == HELLO:
        if len(f) < 7:
            raise ProtocolError(f"short HELLO ACK {f!r}")
        version = parse_int(f[1], "version")
        firmware, boot_id = f[2], f[3]
        watchdog_ms = parse_int(f[4], "watchdog_ms")
        n = parse_int(f[5], "channels")
        if not (1 <= n <= MAX_CHANNELS) or len(f) != 6 + n:
            raise ProtocolError(f"HELLO ACK reports {n} channels but carries {len(f) - 6} limits")
        limits = tuple(parse_int(x, "limit") for x in f[6:])
        if watchdog_ms <= 0 or any(x <= 0 for x in limits):
            raise ProtocolError("HELLO ACK with a non-positive watchdog or pressure limit")
        return Ack(
            frame.seq, verb, hello=HelloInfo(version, firmware, boot_id, watchdog_ms, limits)
        )
    if verb in (SET, READ, VENT, HEARTBEAT):
        if len(f) < 5:
            raise ProtocolError(f"short {verb} ACK {f!r}")
        if not _UPTIME_RE.fullmatch(f[1]):
            raise ProtocolError(f"bad uptime {f[1]!r}")
        uptime = int(f[1])
        state, reason = f[2], f[3]
        if state not in STATES or reason not in REASONS:
            raise ProtocolError(f"bad state/reason {state!r}/{reason!r}")
        n = parse_int(f[4], "channels")
        if not (1 <= n <= MAX_CHANNELS) or len(f) != 5 + n:
            raise ProtocolError(
                f"{verb} ACK reports {n} channels but carries {len(f) - 5} pressures"
            )
        meas = tuple(parse_measured(x, "pressure") for x in f[5:])
        return Ack(frame.seq, verb, status=Status(uptime, state, reason, meas))
    raise ProtocolError(f"ACK of unknown verb {verb!r}")
