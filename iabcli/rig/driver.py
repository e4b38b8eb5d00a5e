"""A protocol-v2 session with a rig: handshake, MAC'd stop-and-wait exchanges, safe retries.

:func:`open_session` performs HELLO / CHALLENGE / AUTH and verifies the rig's ACK AUTH (mutual
authentication); the resulting :class:`RigSession` MACs every command and verifies the MAC of
every reply. One command is outstanding at a time. A command without a valid reply within
``reply_timeout_s`` is retransmitted byte for byte, with the same seq, after a bare LF; the rig
answers an exact retransmission from its cache without executing it again
(``docs/rig-protocol.md`` §8.1), so a retry can never apply a command twice.

Every transmission is written to the run log and fsync'd before its bytes go to the link. If the
log fails, commands are no longer sent -- except VENT, which beats the log: such frames are kept
in :attr:`RigSession.unlogged` so the caller can report them (nothing sent goes unrecorded).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from ..errors import RigError
from . import auth as A
from . import protocol as P
from .runlog import RunLog
from .transport import LinkError, Transport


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


class HandshakeFailed(RigError):
    """The rig did not authenticate (no CHALLENGE, no valid ACK AUTH, or a bad one)."""

    kind = "auth"


class RigBusy(HandshakeFailed):
    """A verified ``NAK AUTH BUSY``: the key is right, but another host holds the rig's session."""

    kind = "busy"


class LogFailed(RigError):
    """The run log could not record a command, so it was not sent."""

    kind = "log"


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

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass
class Pending:
    """A command with its sequence number and wire bytes, logged or not yet."""

    frame: P.Frame
    data: bytes
    logged: bool = False
    extra: dict[str, Any] = field(default_factory=dict)


_GARBLED = object()  # an invalid frame arrived where the reply was expected

# Seqs kept back for VENT: ordinary commands stop this far below SEQ_MAX, so that a session that
# runs out of seqs can still vent and confirm (a confirmation repeats VENT every 20 ms).
VENT_SEQ_RESERVE = 16


class RigSession:
    """Talk protocol v2 over a transport (use :func:`open_session` to authenticate).

    Parameters
    ----------
    transport
        ``write(bytes)``, ``read(timeout_s) -> bytes``, ``close()``.
    log
        Run log; every transmission is recorded (fsync) before it is sent.
    reply_timeout_s, retries
        Wait per transmission; retransmissions after a timeout (``retries + 1`` attempts).
    max_frame_errors
        Invalid frames (bad CRC, bad MAC, syntax) tolerated; one more raises
        :class:`FrameErrorsExceeded`.
    """

    def __init__(
        self,
        transport: Transport,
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
        self.seq = 1
        self.info: P.SessionInfo | None = None
        self.session_key: bytes | None = None
        self.last_tx_t = -float("inf")
        self.last_sent_t = -float("inf")  # first transmission of the last completed command
        self._decoder = P.Decoder(None, P.Sender.RIG)
        self._inbox: list[P.Frame] = []
        self.link_dead = False
        self.log_failed: str | None = None  # the first log failure
        self.unlogged: list[str] = []  # frames sent after the log failed (VENT only)

    # -- logging -----------------------------------------------------------------------------

    def _log_command(self, pending: Pending, attempt: int) -> None:
        text = pending.data.decode("ascii").rstrip("\n")
        if self.log_failed is None:
            try:
                self.log.write(
                    "command",
                    sync=True,
                    seq=pending.frame.seq,
                    verb=pending.frame.verb,
                    attempt=attempt,
                    frame=text,
                    **pending.extra,
                )
                pending.logged = True
                return
            except OSError as exc:
                self.log_failed = f"{exc.strerror or exc}"
                self.stats.log_errors += 1
        if pending.frame.verb != P.Verb.VENT:
            raise LogFailed(
                f"run log write failed ({self.log_failed}); {pending.frame.verb} not sent"
            )
        self.unlogged.append(text)  # venting beats the log; the caller reports these frames
        pending.logged = True

    def _note(self, event: str, **fields: Any) -> None:
        """Log what happened on the link; a failing log must not break the exchange."""
        if self.log_failed is not None:
            return
        try:
            self.log.write(event, **fields)
        except OSError as exc:
            self.log_failed = f"{exc.strerror or exc}"
            self.stats.log_errors += 1

    # -- exchanges ---------------------------------------------------------------------------

    def prepare(self, frame: P.Frame, *, log_now: bool = True, **extra: Any) -> Pending:
        """Encode ``frame`` (MAC'd unless it is HELLO/AUTH) and, by default, log it now."""
        pending = Pending(frame, P.encode(frame, self.session_key, P.Sender.HOST), extra=extra)
        if log_now:
            self._log_command(pending, attempt=1)
        return pending

    def _write(self, wire: bytes, seq: int) -> None:
        try:
            self.transport.write(wire)
        except LinkError as exc:
            self.link_dead = True
            self._note("link_error", sync=True, seq=seq, error=str(exc))
            raise LinkLost(str(exc)) from None

    def _exchange(self, pending: Pending, enforce: bool) -> tuple[P.Frame, int, float]:
        """Send (retrying) until a verified frame with the command's seq arrives."""
        frame = pending.frame
        self.stats.commands += 1
        first_sent: float | None = None
        for attempt in range(1, self.retries + 2):
            if attempt > 1 or not pending.logged:
                self._log_command(pending, attempt)
            if self.link_dead:
                raise LinkLost("link to the rig is down")
            if attempt > 1:
                self.stats.retries += 1
            t = self.clock()
            self._write(pending.data if attempt == 1 else b"\n" + pending.data, frame.seq)
            self.stats.transmissions += 1
            self.last_tx_t = t
            first_sent = t if first_sent is None else first_sent
            reply = self._await(frame, t + self.reply_timeout_s, enforce)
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
            assert isinstance(reply, P.Frame)
            self.last_sent_t = first_sent
            return reply, attempt, self.clock() - t
        raise LinkLost(
            f"no valid reply to {frame.verb} (seq {frame.seq}) after {self.retries + 1} attempts "
            f"of {self.reply_timeout_s:g} s"
        )

    def complete(self, pending: Pending, *, enforce_error_limit: bool = True) -> P.Ack:
        """Send a prepared command and return its ACK (retrying on timeouts).

        Raises
        ------
        NakError, LinkLost, FrameErrorsExceeded, ProtocolViolation, LogFailed
        """
        frame = pending.frame
        raw, attempt, rtt = self._exchange(pending, enforce_error_limit)
        try:
            reply = P.parse_reply(raw)
        except P.ProtocolError as exc:
            self._note("frame_error", sync=True, reason="protocol", detail=str(exc))
            raise ProtocolViolation(
                f"malformed reply to {frame.verb} (seq {frame.seq}): {exc}"
            ) from None
        if reply.verb != frame.verb:
            self._note(
                "frame_error", sync=True, reason="protocol", detail=f"reply for {reply.verb}"
            )
            raise ProtocolViolation(
                f"reply to seq {frame.seq} acknowledges {reply.verb}, expected {frame.verb}"
            )
        if isinstance(reply, P.Nak):
            self.stats.naks += 1
            self._note(
                "nak",
                sync=True,
                seq=reply.seq,
                verb=reply.verb,
                code=reply.code,
                code_number=reply.code.number,
                detail=reply.detail,
                attempt=attempt,
                rtt_s=round(rtt, 6),
            )
            raise NakError(reply)
        rec: dict[str, Any] = {
            "seq": reply.seq,
            "verb": reply.verb,
            "attempt": attempt,
            "rtt_s": round(rtt, 6),
            "sent_mono": round(self.last_sent_t, 6),
        }
        if reply.status is not None:
            st = reply.status
            rec.update(
                uptime_ms=st.uptime_ms,
                state=st.state,
                reason=st.reason,
                measured_pa=list(st.measured_pa),
            )
        self._note("ack", **rec)
        return reply

    def _await(self, frame: P.Frame, deadline: float, enforce: bool) -> P.Frame | object | None:
        while True:
            while self._inbox:
                f = self._inbox.pop(0)
                if f.seq != frame.seq or (f.verb == P.Verb.CHALLENGE) != (
                    frame.verb == P.Verb.HELLO
                ):
                    # a late answer to an earlier transmission: never taken for this one
                    self.stats.stale_replies += 1
                    self._note("stale_reply", seq=f.seq, verb=f.verb, expected_seq=frame.seq)
                    continue
                return f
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
                if isinstance(item, P.Frame) and not _is_reply_to(item, frame):
                    # a CRC-only frame (HELLO/CHALLENGE/AUTH: anyone can make one, a reflected
                    # host frame is one) where only a CHALLENGE or a MAC'd reply can answer:
                    # invalid, as a reply whose MAC fails (spec section 10)
                    item = P.FrameError("check", f"{item.verb} cannot answer {frame.verb}")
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

    def command(self, frame: P.Frame, **extra: Any) -> P.Ack:
        return self.complete(self.prepare(frame, **extra))

    # -- handshake ---------------------------------------------------------------------------

    def authenticate(self, key: bytes, limits: P.SessionLimits) -> P.SessionInfo:
        """HELLO / CHALLENGE / AUTH, then verify the MAC'd ACK AUTH (mutual authentication).

        Raises
        ------
        HandshakeFailed
            No CHALLENGE, no valid ACK AUTH (wrong key, too many channels, not a v2 rig), or an
            ACK AUTH that widens the limits the host asked for.
        RigBusy
            The rig answered ``NAK AUTH BUSY``: another host holds its session.
        LinkLost, LogFailed
        """
        self._write(b"\n", 0)  # end any partial line the rig holds
        hn = A.new_nonce()
        try:
            raw, _, _ = self._exchange(self.prepare(P.hello(hn)), enforce=True)
        except LinkLost as exc:
            raise HandshakeFailed(
                f"no CHALLENGE from the rig ({exc}): not a protocol v2 rig, or not answering"
            ) from None
        try:
            rn = P.parse_challenge(raw)
        except P.ProtocolError as exc:
            raise HandshakeFailed(str(exc)) from None
        self._note("challenge", rig_nonce=rn, host_nonce=hn)
        ks = A.session_key(key, rn, hn)
        self._decoder.session_key = ks  # the ACK AUTH is the first MAC'd frame
        try:
            raw, _, _ = self._exchange(
                self.prepare(A.auth_frame(key, rn, hn, limits)), enforce=True
            )
        except (LinkLost, FrameErrorsExceeded) as exc:
            raise HandshakeFailed(
                f"the rig did not accept AUTH ({exc}): wrong key, or fewer than "
                f"{limits.channels} channels"
            ) from None
        try:
            ack = P.parse_reply(raw)
        except P.ProtocolError as exc:
            raise HandshakeFailed(f"malformed ACK AUTH: {exc}") from None
        if isinstance(ack, P.Nak) and ack.code == P.NakCode.BUSY:
            # MAC'd under this handshake's K_s, so it comes from a rig that holds the key
            self._note("nak", seq=ack.seq, verb=ack.verb, code=ack.code)
            raise RigBusy(
                "the rig is busy: another controller holds its session (NAK AUTH BUSY); "
                "wait for that run to end"
            )
        info = ack.session if isinstance(ack, P.Ack) else None
        if info is None:
            raise HandshakeFailed(f"expected ACK AUTH, got {raw.verb} {' '.join(raw.fields)}")
        if (
            info.channels != limits.channels
            or info.rate_pa_s > limits.rate_pa_s
            or any(e > h for e, h in zip(info.limits_pa, limits.limits_pa, strict=True))
        ):
            raise HandshakeFailed(
                "ACK AUTH reports limits wider than the session's (rig not conforming)"
            )
        self.session_key = ks
        self.info = info
        self.seq = 1
        self._note(
            "ack",
            seq=1,
            verb="AUTH",
            firmware=info.firmware,
            boot_id=info.boot_id,
            watchdog_ms=info.watchdog_ms,
            limits_pa=list(info.limits_pa),
            rate_pa_s=info.rate_pa_s,
        )
        return info

    # -- commands ----------------------------------------------------------------------------

    def _next(self, *, vent: bool = False) -> int:
        if self.seq >= P.SEQ_MAX - (0 if vent else VENT_SEQ_RESERVE):
            raise ProtocolViolation("sequence numbers exhausted: start a new session")
        self.seq += 1
        return self.seq

    def set(self, pressures_pa: Sequence[int], **extra: Any) -> P.Ack:
        return self.command(P.set_pressures(self._next(), [int(p) for p in pressures_pa]), **extra)

    def prepare_set(self, pressures_pa: Sequence[int], **extra: Any) -> Pending:
        return self.prepare(P.set_pressures(self._next(), [int(p) for p in pressures_pa]), **extra)

    def read(self) -> P.Ack:
        return self.command(P.read(self._next()))

    def heartbeat(self) -> P.Ack:
        return self.command(P.heartbeat(self._next()))

    def vent(self) -> P.Ack:
        """VENT (frame-error limit not enforced; sent even if the log has failed)."""
        if self.link_dead:
            self._note("link_error", sync=True, verb="VENT", error="link down; VENT not sent")
            raise LinkLost("link to the rig is down")
        if self.session_key is None:
            raise LinkLost("no session with the rig (nothing to vent: no SET was sent)")
        return self.complete(self.prepare(P.vent(self._next(vent=True))), enforce_error_limit=False)

    def close(self) -> None:
        self.transport.close()


def _is_reply_to(reply: P.Frame, command: P.Frame) -> bool:
    """Whether ``reply``'s kind can answer ``command``: a CHALLENGE answers a HELLO, and only a
    MAC'd frame (verified by the decoder) answers anything else."""
    if command.verb == P.Verb.HELLO:
        return reply.verb == P.Verb.CHALLENGE
    return reply.authenticated


def open_session(
    transport: Transport,
    key: bytes,
    limits: P.SessionLimits,
    *,
    log: RunLog | None = None,
    reply_timeout_s: float = 0.1,
    retries: int = 3,
    max_frame_errors: int = 3,
    clock: Callable[[], float] = time.monotonic,
) -> RigSession:
    """Authenticate to the rig behind ``transport`` with ``key`` and the session's ``limits``.

    Returns the session (its :attr:`RigSession.info` holds the effective limits the rig
    enforces). The rig is vented and IDLE when this returns.

    Raises
    ------
    HandshakeFailed, LinkLost, LogFailed
    """
    session = RigSession(
        transport,
        log=log,
        reply_timeout_s=reply_timeout_s,
        retries=retries,
        max_frame_errors=max_frame_errors,
        clock=clock,
    )
    session.authenticate(key, limits)
    return session
