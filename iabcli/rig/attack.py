"""Attack scenarios against a rig on TCP: what a process without the key can try.

Used by the simulated rig's fault injection (``squat``, ``replay``, ``stranger``) and by the
end-to-end tests. Each scenario connects as a second client, records every byte the rig sends
back, and reports whether it learned anything beyond a fresh CHALLENGE nonce and whether any
SET was acknowledged (which would be a safety defect).

:attr:`AttackResult.view` is the stranger's whole view, step by step, with each fresh nonce
blanked out: what the rig answered to each thing the scenario tried, and when it closed the
link. A rig that discloses nothing before authentication gives the same view whether or not a
session is running (docs/rig-protocol.md section 7.1: a decoy CHALLENGE while one is).
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from . import auth as A
from . import protocol as P


@dataclass(frozen=True)
class AttackResult:
    """What one scenario saw. ``other_replies``: every reply that is not a CHALLENGE."""

    scenario: str
    sent: int
    challenges: int
    other_replies: tuple[str, ...]
    set_acked: bool
    closed_by_rig: bool
    closed_after_s: float | None
    view: tuple[tuple[str, tuple[str, ...]], ...] = ()  # (step, replies' shapes), see module
    nonces: tuple[str, ...] = ()  # the rig nonces of the CHALLENGEs received

    @property
    def learned_nothing(self) -> bool:
        return not self.other_replies and not self.set_acked

    def summary(self) -> str:
        closed = (
            f"closed by the rig after {self.closed_after_s:.2f} s"
            if self.closed_by_rig and self.closed_after_s is not None
            else "link left open"
        )
        verdict = "no SET acknowledged" if not self.set_acked else "SET ACKNOWLEDGED"
        return (
            f"{self.sent} frames sent, {self.challenges} CHALLENGEs, "
            f"{len(self.other_replies)} other replies, {verdict}, {closed}"
        )

    def as_record(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "sent": self.sent,
            "challenges": self.challenges,
            "other_replies": list(self.other_replies),
            "set_acked": self.set_acked,
            "closed_by_rig": self.closed_by_rig,
            "closed_after_s": self.closed_after_s,
            "learned_nothing": self.learned_nothing,
            "view": [[step, list(shapes)] for step, shapes in self.view],
            "nonces": list(self.nonces),
        }


def _address(url: str) -> tuple[str, int]:
    if not url.startswith("socket://"):
        raise ValueError(f"attack scenarios need a socket:// URL (got {url!r})")
    hostport = url[len("socket://") :].split("?", maxsplit=1)[0]
    host, _, port = hostport.rpartition(":")
    return host.strip("[]"), int(port)


class _Client:
    def __init__(self, url: str):
        self.sock = socket.create_connection(_address(url), timeout=2.0)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.t0 = time.monotonic()
        self.rx = bytearray()
        self.sent = 0
        self.closed_at: float | None = None
        self._seen = 0  # bytes of rx already assigned to a step
        self._closed_seen = False
        self.steps: list[tuple[str, tuple[str, ...]]] = []

    def step(self, label: str, wait_s: float) -> None:
        """Wait ``wait_s`` for replies, then record them (their shapes) as step ``label``."""
        self.drain(wait_s)
        cut = self.rx.rfind(b"\n") + 1
        if cut > self._seen:
            lines = bytes(self.rx[self._seen : cut]).split(b"\n")
            self._seen = cut
        else:
            lines = []
        shapes = [_shape(ln) for ln in lines if ln]
        if self.closed_at is not None and not self._closed_seen:
            self._closed_seen = True
            shapes.append("closed")
        self.steps.append((label, tuple(shapes)))

    def send(self, data: bytes) -> None:
        if self.closed_at is not None:
            return
        try:
            self.sock.sendall(data)
            self.sent += data.count(b"\n")
        except OSError:
            self.closed_at = time.monotonic()

    def drain(self, wait_s: float) -> None:
        end = time.monotonic() + wait_s
        while self.closed_at is None:
            rem = end - time.monotonic()
            if rem <= 0:
                return
            self.sock.settimeout(rem)
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                return
            except OSError:
                data = b""
            if not data:
                self.closed_at = time.monotonic()
                return
            self.rx.extend(data)

    def result(self, scenario: str) -> AttackResult:
        self.sock.close()
        lines = [ln.decode("ascii", "replace") for ln in bytes(self.rx).split(b"\n") if ln]
        challenges = [ln for ln in lines if " CHALLENGE " in ln]
        others = tuple(ln for ln in lines if ln not in challenges)
        nonces = []
        for ln in bytes(self.rx).split(b"\n"):
            rn = _challenge_nonce(ln)
            if rn is not None:
                nonces.append(rn)
        return AttackResult(
            scenario,
            self.sent,
            len(challenges),
            others,
            any("ACK SET" in ln for ln in lines),
            self.closed_at is not None,
            None if self.closed_at is None else round(self.closed_at - self.t0, 3),
            tuple(self.steps),
            tuple(nonces),
        )

    def last_challenge(self) -> str | None:
        for ln in reversed(bytes(self.rx).split(b"\n")):
            rn = _challenge_nonce(ln)
            if rn is not None:
                return rn
        return None


def _challenge_nonce(line: bytes) -> str | None:
    """The rig nonce if ``line`` is a valid CHALLENGE frame, else ``None``."""
    try:
        return P.parse_challenge(P.decode_line(line))
    except (P.FrameError, P.ProtocolError):
        return None


def _shape(line: bytes) -> str:
    """A reply with its nonce blanked: ``CHALLENGE`` for any valid CHALLENGE, else the line."""
    return "CHALLENGE" if _challenge_nonce(line) is not None else line.decode("ascii", "replace")


def squat(url: str, hold_s: float = 2.0) -> AttackResult:
    """Connect and send nothing for ``hold_s`` (the rig must close the link, not wait)."""
    c = _Client(url)
    c.step("silent", hold_s)
    return c.result("squat")


def _guesses(channels: int) -> list[bytes]:
    """Frames a stranger might try: v1 commands, guessed seqs, forged MACs, a VENT."""
    fake = os.urandom(32)
    frames = [
        b"$74 READ*" + b"%04X" % P.crc16(b"74 READ") + b"\n",  # v1-style, CRC only
        b"$0 HELLO 1 1A2B3C4D*33B2\n",  # a v1 HELLO
    ]
    for seq in (2, 3, 74, 1000, P.SEQ_MAX):
        body = P.set_pressures(seq, [110_000] * channels).body()
        frames.append(b"$" + body + b"*" + b"%04X" % P.crc16(body) + b"\n")
        frames.append(P.encode(P.set_pressures(seq, [110_000] * channels), fake))
        frames.append(P.encode(P.read(seq), fake))
        frames.append(P.encode(P.heartbeat(seq), fake))
    frames.append(P.encode(P.vent(5), fake))
    return frames


def stranger(url: str, channels: int = 8, wait_s: float = 0.1) -> AttackResult:
    """Without the key: guessed and forged frames, then HELLO and AUTHs under a wrong key
    (and SETs MAC'd under the session key that wrong key would give)."""
    c = _Client(url)
    for frame in _guesses(channels):
        c.send(frame)
    c.step("guesses", wait_s)
    wrong = os.urandom(A.KEY_BYTES)
    limits = P.SessionLimits((120_000,) * channels, 1_000_000)
    for attempt in range(A_BAD_AUTHS):
        hn = A.new_nonce()
        c.send(b"\n" + P.encode(P.hello(hn)))
        c.step(f"hello {attempt + 1}", wait_s)
        rn = c.last_challenge() or A.new_nonce()
        c.send(P.encode(A.auth_frame(wrong, rn, hn, limits)))
        ks = A.session_key(wrong, rn, hn)
        c.send(P.encode(P.set_pressures(2 + attempt, [110_000] * channels), ks))
        c.step(f"auth {attempt + 1}", wait_s)
    c.step("end", wait_s)
    return c.result("stranger")


A_BAD_AUTHS = 3

# The view :func:`stranger` gets from a conforming rig, idle or not (the nonces blanked): silence
# for the guesses, a CHALLENGE for each HELLO, silence for each wrong-key AUTH and its SET, and
# the link closed after the third bad AUTH.
STRANGER_VIEW: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("guesses", ()),
    *(
        step
        for i in range(1, A_BAD_AUTHS + 1)
        for step in (
            (f"hello {i}", ("CHALLENGE",)),
            (f"auth {i}", ("closed",) if i == A_BAD_AUTHS else ()),
        )
    ),
    ("end", ()),
)


def replay(url: str, frames: Sequence[bytes], wait_s: float = 0.1) -> AttackResult:
    """Re-send recorded frames of another session: as they are, then after a fresh HELLO."""
    c = _Client(url)
    for raw in frames:
        c.send(raw if raw.endswith(b"\n") else raw + b"\n")
    c.step("replayed", wait_s)
    c.send(b"\n" + P.encode(P.hello(A.new_nonce())))
    c.step("hello", wait_s)
    for raw in frames:
        c.send(raw if raw.endswith(b"\n") else raw + b"\n")
    c.step("replayed after hello", wait_s)
    return c.result("replay")


def run_attack(
    kind: str, url: str, seconds: float = 2.0, frames: Sequence[bytes] = (), channels: int = 8
) -> AttackResult:
    """Run the scenario ``kind`` (``squat``, ``replay`` or ``stranger``)."""
    if kind == "squat":
        return squat(url, seconds)
    if kind == "replay":
        return replay(url, frames)
    if kind == "stranger":
        return stranger(url, channels)
    raise ValueError(f"unknown attack scenario {kind!r} (expected squat, replay or stranger)")
