"""A protocol-v1 session with a rig: handshake, stop-and-wait exchanges, ACK/NAK, safe retries.

One command is outstanding at a time. A command that gets no valid reply within
``reply_timeout_s`` is retransmitted byte for byte, with the *same* sequence number, after a bare
LF that terminates any partial line at the rig. The rig recognises a repeated sequence number
with an identical body and answers from its reply cache without executing the command again
(``docs/rig-protocol.md``, "Sequence numbers and retries"), so a retry can never apply a command
twice. Every transmission, first or retry, is written to the run log and fsync'd before its bytes
are written to the link.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from . import protocol as P
from .runlog import RunLog
from .transport import LinkError

_GARBLED = object()  # an invalid frame arrived where the reply was expected


class RigError(Exception):
    """A failed exchange with the rig. ``kind`` names it in logs and summaries."""

    kind = "rig"


class NakError(RigError):
    kind = "nak"

    def __init__(self, nak: P.Nak):
        self.nak = nak
        detail = f" {nak.detail}" if nak.detail else ""
        super().__init__(f"rig refused {nak.verb} (seq {nak.seq}): NAK {nak.code}{detail}")


class LinkLost(RigError):
    kind = "link"


class FrameErrorsExceeded(RigError):
    kind = "crc"


class ProtocolViolation(RigError):
    kind = "protocol"


@dataclass
class SessionStats:
    """Counters of one session (transmissions include retries)."""

    transmissions: int = 0
    commands: int = 0
    retries: int = 0
    timeouts: int = 0
    frame_errors: int = 0
    naks: int = 0
    stale_replies: int = 0
    log_errors: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class Pending:
    """A command with its sequence number, already logged, not yet sent."""

    frame: P.Frame
    data: bytes
    logged: bool = False
    extra: dict = field(default_factory=dict)


class RigSession:
    """Talk protocol v1 over a transport.

    Parameters
    ----------
    transport
        Anything with ``write(bytes)``, ``read(timeout_s) -> bytes`` and ``close()``.
    log
        Run log; every transmission is recorded (fsync) before it is sent.
    reply_timeout_s
        Time to wait for the reply to one transmission.
    retries
        Retransmissions of a command after a timeout (so ``retries + 1`` attempts in all).
    max_frame_errors
        Invalid frames (CRC or syntax) tolerated in the session; one more raises
        :class:`FrameErrorsExceeded`.
    """

    def __init__(
        self,
        transport,
        *,
        log: RunLog | None = None,
        reply_timeout_s: float = 0.1,
        retries: int = 3,
        max_frame_errors: int = 3,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.transport = transport
        self.log = log if log is not None else RunLog(None)
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries
        self.max_frame_errors = max_frame_errors
        self.clock = clock
        self.stats = SessionStats()
        self.seq = 0
        self.info: P.HelloInfo | None = None
        self.last_tx_t = -float("inf")
        self.last_sent_t = -float("inf")  # first transmission of the last completed command
        self._decoder = P.Decoder()
        self._inbox: list[P.Frame] = []
        self.link_dead = False

    # -- exchanges ---------------------------------------------------------------------------

    def prepare(self, frame: P.Frame, *, log_now: bool = True, **extra) -> Pending:
        """Give ``frame`` its place in the session and (by default) log it, fsync'd, now."""
        pending = Pending(frame, P.encode(frame), extra=extra)
        if log_now:
            self._log_command(pending, attempt=1)
        return pending

    def _log_command(self, pending: Pending, attempt: int) -> None:
        try:
            self.log.write(
                "command",
                sync=True,
                seq=pending.frame.seq,
                verb=pending.frame.verb,
                attempt=attempt,
                frame=pending.data.decode("ascii").rstrip("\n"),
                **pending.extra,
            )
        except OSError:
            # A command that cannot be logged is not sent -- except VENT: venting beats the log.
            if pending.frame.verb != P.VENT:
                raise
            self.stats.log_errors += 1
        pending.logged = True

    def _note(self, event: str, **fields) -> None:
        """Log what happened on the link; a failing log must not break the exchange."""
        try:
            self.log.write(event, **fields)
        except OSError:
            self.stats.log_errors += 1

    def _next(self) -> int:
        self.seq = P.next_seq(self.seq)
        return self.seq

    def complete(self, pending: Pending, *, enforce_error_limit: bool = True) -> P.Ack:
        """Send a prepared command and return its ACK (retrying on timeouts).

        Raises
        ------
        NakError, LinkLost, FrameErrorsExceeded, ProtocolViolation
        """
        frame, data = pending.frame, pending.data
        self.stats.commands += 1
        first_sent = None
        for attempt in range(1, self.retries + 2):
            if attempt > 1 or not pending.logged:
                self._log_command(pending, attempt)
            wire = data if attempt == 1 else b"\n" + data
            if attempt > 1:
                self.stats.retries += 1
            if self.link_dead:
                raise LinkLost("link to the rig is down")
            t = self.clock()
            try:
                self.transport.write(wire)
            except LinkError as exc:
                self.link_dead = True
                self._note("link_error", sync=True, seq=frame.seq, error=str(exc))
                raise LinkLost(str(exc)) from None
            self.stats.transmissions += 1
            self.last_tx_t = t
            if first_sent is None:
                first_sent = t
            reply = self._await_reply(frame, t + self.reply_timeout_s, enforce_error_limit)
            if reply is _GARBLED:
                continue  # the answer was damaged in transit: ask again at once
            if reply is None:
                self.stats.timeouts += 1
                self._note(
                    "timeout",
                    seq=frame.seq,
                    verb=frame.verb,
                    attempt=attempt,
                    waited_s=round(self.clock() - t, 6),
                )
                continue
            rtt = self.clock() - t
            self.last_sent_t = first_sent
            if isinstance(reply, P.Nak):
                self.stats.naks += 1
                self._note(
                    "nak",
                    sync=True,
                    seq=reply.seq,
                    verb=reply.verb,
                    code=reply.code,
                    code_number=reply.code_number,
                    detail=reply.detail,
                    attempt=attempt,
                    rtt_s=round(rtt, 6),
                )
                raise NakError(reply)
            rec = {
                "seq": reply.seq,
                "verb": reply.verb,
                "attempt": attempt,
                "rtt_s": round(rtt, 6),
                "sent_mono": round(first_sent, 6),
            }
            if reply.status is not None:
                s = reply.status
                rec.update(
                    uptime_ms=s.uptime_ms,
                    state=s.state,
                    reason=s.reason,
                    measured_pa=list(s.measured_pa),
                )
            if reply.hello is not None:
                h = reply.hello
                rec.update(
                    version=h.version,
                    firmware=h.firmware,
                    boot_id=h.boot_id,
                    watchdog_ms=h.watchdog_ms,
                    limits_pa=list(h.limits_pa),
                )
            self._note("ack", **rec)
            return reply
        raise LinkLost(
            f"no reply to {frame.verb} (seq {frame.seq}) after {self.retries + 1} attempts "
            f"of {self.reply_timeout_s:g} s"
        )

    def _await_reply(self, frame: P.Frame, deadline: float, enforce: bool) -> P.Ack | P.Nak | None:
        while True:
            while self._inbox:
                f = self._inbox.pop(0)
                if f.seq != frame.seq:
                    # a late answer to an earlier transmission: never mistaken for this one
                    self.stats.stale_replies += 1
                    self._note("stale_reply", seq=f.seq, verb=f.verb, expected_seq=frame.seq)
                    continue
                try:
                    reply = P.parse_reply(f)
                except P.ProtocolError as exc:
                    self._note("frame_error", sync=True, reason="protocol", detail=str(exc))
                    raise ProtocolViolation(
                        f"malformed reply to {frame.verb} (seq {frame.seq}): {exc}"
                    ) from None
                if reply.verb != frame.verb:
                    self._note(
                        "frame_error",
                        sync=True,
                        reason="protocol",
                        detail=f"reply for {reply.verb}, expected {frame.verb}",
                    )
                    raise ProtocolViolation(
                        f"reply to seq {frame.seq} acknowledges {reply.verb}, expected {frame.verb}"
                    )
                return reply
            remaining = deadline - self.clock()
            if remaining <= 0:
                return None
            try:
                data = self.transport.read(remaining)
            except LinkError as exc:
                self.link_dead = True
                self._note("link_error", sync=True, seq=frame.seq, error=str(exc))
                raise LinkLost(str(exc)) from None
            if not data:
                continue
            for item in self._decoder.feed(data):
                if isinstance(item, P.FrameError):
                    self.stats.frame_errors += 1
                    self._note(
                        "frame_error",
                        reason=item.reason,
                        detail=item.detail,
                        raw=item.raw[:80].decode("ascii", "backslashreplace"),
                    )
                    if enforce and self.stats.frame_errors > self.max_frame_errors:
                        raise FrameErrorsExceeded(
                            f"{self.stats.frame_errors} invalid frames from the rig "
                            f"(more than the {self.max_frame_errors} allowed)"
                        )
                    if not self._inbox:
                        return _GARBLED
                else:
                    self._inbox.append(item)

    def command(self, frame: P.Frame, **extra) -> P.Ack:
        return self.complete(self.prepare(frame, **extra))

    # -- commands ----------------------------------------------------------------------------

    def hello(self) -> P.HelloInfo:
        """Open a session (the rig vents). Returns what the rig reports about itself."""
        nonce = os.urandom(4).hex().upper()
        self.seq = 0
        try:
            self.transport.write(b"\n")  # end any partial line the rig holds
        except LinkError as exc:
            self.link_dead = True
            raise LinkLost(str(exc)) from None
        ack = self.command(P.hello(self.seq, nonce))
        info = ack.hello
        if info is None or info.version != P.PROTOCOL_VERSION:
            raise ProtocolViolation(
                f"rig speaks protocol version {getattr(info, 'version', '?')}, "
                f"expected {P.PROTOCOL_VERSION}"
            )
        self.info = info
        return info

    def set(self, pressures_pa, **extra) -> P.Ack:
        return self.command(P.set_pressures(self._next(), [int(p) for p in pressures_pa]), **extra)

    def prepare_set(self, pressures_pa, **extra) -> Pending:
        return self.prepare(P.set_pressures(self._next(), [int(p) for p in pressures_pa]), **extra)

    def read(self) -> P.Ack:
        return self.command(P.read(self._next()))

    def heartbeat(self) -> P.Ack:
        return self.command(P.heartbeat(self._next()))

    def vent(self) -> P.Ack:
        """VENT (never refused by a conforming rig; frame-error limit not enforced)."""
        if self.link_dead:
            self._note(
                "link_error", sync=True, verb=P.VENT, error="link to the rig is down; VENT not sent"
            )
            raise LinkLost("link to the rig is down")
        pending = self.prepare(P.vent(self._next()))
        return self.complete(pending, enforce_error_limit=False)

    def close(self) -> None:
        self.transport.close()
