"""A simulated valve rig speaking protocol v2, with pneumatics, safety logic and fault injection.

:class:`SimRig` is the rig's firmware as a state machine driven by bytes in, link events and a
clock; it owns no socket and no thread, so tests can step it deterministically. It implements
``docs/rig-protocol.md``: the HELLO/CHALLENGE/AUTH handshake, MAC'd commands with the replay
window, one session bound to its link, vent on link loss, watchdog, session limits, over-pressure
vent, bounded input in every state. :class:`RigServer` puts one on a TCP socket (loopback by
default; several links, one controller); :func:`serve` is the ``iab rig serve`` workflow.

Pneumatics, per channel: a proportional regulator drives the pressure towards its setpoint
(clipped at the supply pressure) as a first-order lag with a slew limit (the lower of the flow
limit and the session's rate limit); when vented, an exhaust valve drains it to zero; a relief
valve holds it at or below ``relief_pa``. The sensor adds seeded Gaussian noise. The dynamics
are integrated in closed form between events, so results do not depend on the polling rate.
"""

from __future__ import annotations

import contextlib
import enum
import math
import os
import queue
import selectors
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from . import auth as A
from . import protocol as P
from .runlog import wall_iso

AUTH_TIMEOUT_S = 1.0
MAX_BAD_AUTH = 3
MAX_PREAUTH_LINKS = 16  # more unauthenticated links than this: the oldest is closed
OVERPRESSURE_MARGIN_PA = 5000.0
OVERPRESSURE_HOLD_S = 0.05
CONTROL_PERIOD_S = 0.005  # how often the firmware's safety checks run while pressurised
MAX_EVENTS = 4096  # events kept in memory (older ones were already logged by the server)
PREAUTH_LINES_PER_PASS = 4  # lines of a pre-auth link parsed per firmware pass (HELLO, AUTH)
ACCEPT_PAUSE_S = 0.05  # no descriptor for a new connection and nothing to evict: wait this long


class FaultKind(enum.StrEnum):
    """Injected faults and attack scenarios (see :class:`Fault`)."""

    DROP = "drop"
    CRC = "crc"
    STALL = "stall"
    STUCK = "stuck"
    SENSOR = "sensor"
    REBOOT = "reboot"
    SURGE = "surge"
    SQUAT = "squat"
    REPLAY = "replay"
    STRANGER = "stranger"


_ARG_KINDS = {
    FaultKind.CRC: "[:COUNT]",
    FaultKind.STALL: "[:SECONDS]",
    FaultKind.STUCK: "[:CHANNEL]",
    FaultKind.SENSOR: "[:CHANNEL]",
    FaultKind.SURGE: "[:CHANNEL]",
    FaultKind.SQUAT: "[:SECONDS]",
}
ATTACKS = frozenset({FaultKind.SQUAT, FaultKind.REPLAY, FaultKind.STRANGER})


@dataclass(frozen=True)
class Fault:
    """One injected fault, triggered by the ``after``-th valid frame the rig receives (1-based).

    kinds
        ``drop``     close the controller's link (the triggering frame is not processed);
        ``crc``      corrupt the check of the replies to ``count`` frames (``None``: all);
        ``stall``    the firmware hangs for ``seconds`` (input held, bounded; watchdog runs);
        ``stuck``    the regulator of ``channel`` freezes (its exhaust valve still vents);
        ``sensor``   the pressure sensor of ``channel`` fails (reads ``NAN``; the rig vents);
        ``reboot``   the rig resets: vents, ends the session, closes links, silent ``boot_s``;
        ``surge``    the regulator of ``channel`` fails open (the over-pressure vent must act);
        ``squat``    an attacker connects and sends nothing for ``seconds``;
        ``replay``   an attacker re-sends the controller's frames, on its link and on a new one;
        ``stranger`` an attacker without the key tries HELLO, guessed AUTHs and commands.
    """

    kind: FaultKind
    after: int
    channel: int = 0
    count: int | None = None
    seconds: float = 2.0

    def describe(self) -> str:
        extra = {
            FaultKind.CRC: f":{self.count}" if self.count is not None else "",
            FaultKind.STALL: f":{self.seconds:g}",
            FaultKind.SQUAT: f":{self.seconds:g}",
            FaultKind.STUCK: f":{self.channel}",
            FaultKind.SENSOR: f":{self.channel}",
            FaultKind.SURGE: f":{self.channel}",
        }.get(self.kind, "")
        return f"{self.kind}:{self.after}{extra}"


def parse_fault(text: str) -> Fault:
    """Parse ``KIND:N[:ARG]`` (see :class:`Fault`).

    Raises
    ------
    ValueError
        With a message saying what was expected.
    """
    parts = text.strip().split(":")
    try:
        kind = FaultKind(parts[0].lower())
    except ValueError:
        raise ValueError(
            f"unknown fault {parts[0]!r} (expected one of {', '.join(FaultKind)})"
        ) from None
    arg = _ARG_KINDS.get(kind)
    if len(parts) < 2 or len(parts) > (3 if arg else 2):
        raise ValueError(f"bad fault {text!r} (expected {kind}:N{arg or ''})")
    try:
        after = int(parts[1])
    except ValueError:
        raise ValueError(
            f"bad frame count in fault {text!r} (expected an integer N >= 1)"
        ) from None
    if after < 1:
        raise ValueError(f"bad frame count in fault {text!r} (expected N >= 1)")
    fault = Fault(kind, after)
    if len(parts) == 3:
        try:
            if kind in (FaultKind.STALL, FaultKind.SQUAT):
                seconds = float(parts[2])
                if not (math.isfinite(seconds) and seconds > 0):
                    raise ValueError
                fault = replace(fault, seconds=seconds)
            else:
                value = int(parts[2])
                if value < (1 if kind == FaultKind.CRC else 0):
                    raise ValueError
                fault = (
                    replace(fault, count=value)
                    if kind == FaultKind.CRC
                    else replace(fault, channel=value)
                )
        except ValueError:
            what = {
                FaultKind.STALL: "a positive number of seconds",
                FaultKind.SQUAT: "a positive number of seconds",
                FaultKind.CRC: "a count >= 1",
            }.get(kind, "a channel >= 0")
            raise ValueError(f"bad argument in fault {text!r} (expected {what})") from None
    return fault


@dataclass(frozen=True)
class SimRigConfig:
    """Parameters of the simulated rig (SI units; pressures gauge)."""

    channels: int = 8
    limit_pa: int = 50_000
    rate_limit_pa_s: int = 400_000
    watchdog_ms: int = 500
    time_constant_s: float = 0.05
    vent_time_constant_s: float = 0.03
    max_slew_pa_s: float = 400_000.0
    supply_pa: float | None = None  # default 1.2 x limit
    relief_pa: float | None = None  # default: the limit
    noise_pa: float = 20.0
    seed: int = 0
    boot_s: float = 0.2
    firmware: str = "iab-sim-2.0"
    auth_timeout_s: float = AUTH_TIMEOUT_S
    overpressure_margin_pa: float = OVERPRESSURE_MARGIN_PA
    faults: tuple[Fault, ...] = ()

    def __post_init__(self) -> None:
        if not (1 <= self.channels <= P.MAX_CHANNELS):
            raise ValueError(f"channels must be 1..{P.MAX_CHANNELS} (got {self.channels})")
        if not (0 < self.limit_pa <= P.MAX_PRESSURE_PA):
            raise ValueError(f"limit must be in (0, {P.MAX_PRESSURE_PA}] Pa (got {self.limit_pa})")
        if not (0 < self.rate_limit_pa_s <= P.MAX_RATE_PA_S):
            raise ValueError(f"rate limit must be in (0, {P.MAX_RATE_PA_S}] Pa/s")
        if self.watchdog_ms <= 0:
            raise ValueError("watchdog must be positive")
        for f in self.faults:
            if f.kind in (FaultKind.STUCK, FaultKind.SENSOR, FaultKind.SURGE) and (
                f.channel >= self.channels
            ):
                raise ValueError(
                    f"fault {f.describe()}: channel {f.channel} outside 0..{self.channels - 1}"
                )


@dataclass
class RigEvent:
    """Something the rig did (``t``: its monotonic clock, ``wall``: UTC time)."""

    t: float
    kind: str  # vent | session | reboot | fault | link | discard | attack
    reason: str = ""
    detail: str = ""
    wall: float = field(default_factory=time.time)

    def line(self) -> str:
        return " ".join(x for x in (self.kind, self.reason, self.detail) if x)


@dataclass
class _Link:
    id: int
    opened_t: float
    closeable: bool
    peer: str
    lines: P.LineSplitter = field(default_factory=P.LineSplitter)
    out: list[bytes] = field(default_factory=list)
    close: str | None = None  # why the rig wants it closed
    challenge: tuple[str, str, bytes] | None = None  # (rn, hn, HELLO body)
    challenge_t: float = -math.inf
    bad_auth: int = 0
    discarded: int = 0
    busy: tuple[bytes, bytes] | None = None  # (AUTH body, its NAK AUTH BUSY), for retransmits


@dataclass
class _Session:
    link: int
    key: bytes
    window: P.ReplayWindow
    limits: P.SessionLimits  # effective (the tighter of the rig's and the host's)
    auth_body: bytes
    auth_reply: bytes


FloatArray = npt.NDArray[np.float64]


class SimRig:
    """The firmware of a simulated rig: links and bytes in, bytes out, an explicit clock.

    Thread-safety: every public method takes :attr:`lock`.
    """

    def __init__(
        self,
        config: SimRigConfig,
        key: bytes,
        clock: Callable[[], float] = time.monotonic,
        random_bytes: Callable[[int], bytes] = os.urandom,
    ):
        if len(key) != A.KEY_BYTES:
            raise ValueError(f"the rig key must be {A.KEY_BYTES} bytes")
        self.config = config
        self._key = key
        self.clock = clock
        self._random = random_bytes
        self.lock = threading.RLock()
        n = config.channels
        self.limits_pa = (int(config.limit_pa),) * n
        self.supply_pa = float(
            config.supply_pa if config.supply_pa is not None else 1.2 * config.limit_pa
        )
        self.relief_pa = float(
            config.relief_pa if config.relief_pa is not None else config.limit_pa
        )
        self._rng = np.random.default_rng(config.seed)
        self.pressure_pa: FloatArray = np.zeros(n)
        self.setpoint_pa: FloatArray = np.zeros(n)
        self.stuck = np.zeros(n, dtype=bool)
        self.surging = np.zeros(n, dtype=bool)
        self.sensor_failed = np.zeros(n, dtype=bool)
        self._over_since: list[float | None] = [None] * n
        # bounded: a connection storm must not grow the rig's memory; event_count numbers them
        self.events: deque[RigEvent] = deque(maxlen=MAX_EVENTS)
        self.event_count = 0
        self.received: deque[tuple[float, bytes]] = deque(maxlen=100_000)  # controller frames
        self.valid_frames = 0
        self.invalid_frames = 0
        self.discarded = 0  # verified-syntax frames refused (no session, stale, wrong link)
        self.executed = 0
        self._links: dict[int, _Link] = {}
        self._next_link = 1
        self.session: _Session | None = None
        self.state: P.State | None = None  # None: no session (vented)
        self.reason = P.VentReason.NONE
        self._resume: tuple[int, P.Frame] | None = None
        self._boots = 0
        self._crc_left: int | None = 0
        self._stalled_until = -math.inf
        self._booting_until = -math.inf
        self.attacks: list[Fault] = []  # attack scenarios triggered, for the server to run
        self._t = clock()
        self._boot(self._t, initial=True)

    # -- state -------------------------------------------------------------------------------

    def _boot(self, now: float, initial: bool = False) -> None:
        self._boots = 0 if initial else self._boots + 1
        self.boot_id = f"{(self.config.seed * 0x10000 + self._boots * 0x9E37) & 0xFFFFFFFF:08X}"
        self._boot_t = now
        self.session = None
        self.state = None
        self.reason = P.VentReason.NONE
        self.setpoint_pa[:] = 0.0
        self.watchdog_deadline = math.inf
        self.last_executed_t = -math.inf

    def _event(self, now: float, kind: str, reason: str = "", detail: str = "") -> None:
        self.events.append(RigEvent(now, kind, reason, detail, time.time() - (self.clock() - now)))
        self.event_count += 1

    def events_since(self, count: int) -> list[RigEvent]:
        """The events after the first ``count`` (those still held: at most ``MAX_EVENTS``)."""
        with self.lock:
            new = self.event_count - count
            return list(self.events)[-new:] if new > 0 else []

    def _vent(self, now: float, reason: P.VentReason, end_session: bool, detail: str = "") -> None:
        """Open every exhaust valve now; latch VENTED (first cause kept) or end the session."""
        self.advance(now)
        was_pressurised = self.state == P.State.ACTIVE
        was_vented = self.state == P.State.VENTED
        self.setpoint_pa[:] = 0.0
        if self.state != P.State.VENTED:
            self.reason = reason
        self.state = P.State.VENTED
        peak = float(np.max(self.pressure_pa)) if self.pressure_pa.size else 0.0
        if not was_vented or end_session:  # a VENT repeated to confirm is not a new vent
            self._event(
                now,
                "vent",
                reason,
                f"{detail + '; ' if detail else ''}"
                f"{'was ACTIVE' if was_pressurised else 'was not pressurising'}, "
                f"peak {peak / 1000:.1f} kPa",
            )
        if end_session:
            self.watchdog_deadline = math.inf
        if end_session and self.session is not None:
            self._event(now, "session", "end", f"link {self.session.link}")
            self.session = None
            self.state = None
            self.reason = P.VentReason.NONE

    @property
    def vented(self) -> bool:
        """True when every exhaust valve is open (no regulator is driving pressure)."""
        return self.state != P.State.ACTIVE

    def uptime_ms(self, now: float) -> int:
        return int((now - self._boot_t) * 1000) % (1 << 32)

    # -- pneumatics --------------------------------------------------------------------------

    def advance(self, now: float) -> None:
        """Integrate the pneumatics up to ``now`` (closed form; piecewise-constant inputs)."""
        dt = now - self._t
        if dt <= 0:
            return
        self._t = now
        p = self.pressure_pa
        cfg = self.config
        if self.vented:
            target = np.zeros_like(p)
            tau = np.full_like(p, cfg.vent_time_constant_s)
            frozen = np.zeros_like(self.stuck)
            slew: FloatArray = np.full_like(p, cfg.max_slew_pa_s)
        else:
            target = np.where(
                self.surging, self.supply_pa, np.minimum(self.setpoint_pa, self.supply_pa)
            )
            tau = np.full_like(p, cfg.time_constant_s)
            frozen = self.stuck
            rate = (
                self.session.limits.rate_pa_s if self.session is not None else cfg.rate_limit_pa_s
            )
            # a failed-open regulator is not rate limited: that is what makes it a fault
            slew = np.where(self.surging, cfg.max_slew_pa_s, min(cfg.max_slew_pa_s, float(rate)))
        # dp/dt = clip((target - p) / tau, -slew, +slew): linear at the slew limit until the
        # error is slew * tau, exponential after.
        err = target - p
        mag = np.abs(err)
        t_lin = np.maximum(0.0, (mag - slew * tau) / slew)
        lin_part = np.minimum(dt, t_lin)
        mag_after = mag - slew * lin_part
        mag_final = np.where(dt > t_lin, mag_after * np.exp(-(dt - t_lin) / tau), mag_after)
        new = target - np.sign(err) * mag_final
        new = np.where(frozen, p, new)
        np.minimum(new, self.relief_pa, out=new)
        self.pressure_pa = new

    def measured(self) -> tuple[float, ...]:
        noise = (
            self._rng.normal(0.0, self.config.noise_pa, self.pressure_pa.shape)
            if self.config.noise_pa > 0
            else 0.0
        )
        m = np.round(self.pressure_pa + noise)
        m = np.where(self.sensor_failed, np.nan, m)
        return tuple(float(x) for x in m)

    def status(self, now: float) -> P.Status:
        """The status block: the session's N channels (all channels outside a session)."""
        state = self.state if self.state is not None else P.State.IDLE
        n = self.session.limits.channels if self.session is not None else self.config.channels
        return P.Status(self.uptime_ms(now), state, self.reason, self.measured()[:n])

    def _guard_limits(self) -> FloatArray:
        lim = np.asarray(self.limits_pa, dtype=float)
        if self.session is not None:
            n = self.session.limits.channels
            lim[:n] = np.minimum(lim[:n], self.session.limits.limits_pa)
        return lim + self.config.overpressure_margin_pa

    def _safety(self, now: float) -> None:
        """The firmware's control-cycle checks: watchdog, sensor, over-pressure."""
        if self.session is not None and now >= self.watchdog_deadline:
            # also when latched VENTED: a silent host must not hold the rig's only session
            fire = self.watchdog_deadline
            link = self._links.get(self.session.link)
            self._vent(
                fire, P.VentReason.WATCHDOG, True, f"detected {1000 * (now - fire):.1f} ms late"
            )
            if link is not None and link.closeable:
                link.close = "watchdog: session ended"
        self.advance(now)
        if self.state == P.State.ACTIVE and self.sensor_failed.any():
            ch = int(np.nonzero(self.sensor_failed)[0][0])
            self._vent(now, P.VentReason.SENSOR, False, f"sensor of channel {ch} failed")
        over = self.pressure_pa > self._guard_limits()
        for ch in range(self.config.channels):
            if not over[ch]:
                self._over_since[ch] = None
                continue
            since = self._over_since[ch]
            if since is None:
                self._over_since[ch] = now
            elif now - since > OVERPRESSURE_HOLD_S and self.state != P.State.VENTED:
                self._vent(
                    now,
                    P.VentReason.OVERPRESSURE,
                    False,
                    f"channel {ch} at {self.pressure_pa[ch] / 1000:.1f} kPa for "
                    f"{1000 * (now - since):.0f} ms",
                )
                if self.session is None:
                    self.state = None  # outside a session there is nothing to latch
                self._over_since = [None] * self.config.channels
                break
        for link in list(self._links.values()):
            if (
                (self.session is None or self.session.link != link.id)
                and link.closeable
                and link.close is None
                and now - link.opened_t > self.config.auth_timeout_s
            ):
                link.close = f"no AUTH within {1000 * self.config.auth_timeout_s:.0f} ms"
            if link.challenge is not None and now - link.challenge_t > self.config.auth_timeout_s:
                link.challenge = None

    # -- links -------------------------------------------------------------------------------

    def open_link(self, peer: str = "", closeable: bool = True, now: float | None = None) -> int:
        """A new link (a TCP connection, or the serial line with ``closeable=False``)."""
        with self.lock:
            now = self.clock() if now is None else now
            link = _Link(self._next_link, now, closeable, peer)
            self._next_link += 1
            waiting = [
                lk
                for lk in self._links.values()
                if lk.close is None and (self.session is None or self.session.link != lk.id)
            ]
            if len(waiting) >= MAX_PREAUTH_LINKS:
                # evict the oldest, never refuse the newest: a flood of squatters cannot keep
                # the real host out, it can only race it through its few-ms handshake
                oldest = min(waiting, key=lambda lk: lk.opened_t)
                oldest.close = f"evicted: more than {MAX_PREAUTH_LINKS} unauthenticated links"
            self._links[link.id] = link
            self._event(now, "link", "open", f"link {link.id} {peer}".strip())
            return link.id

    def oldest_preauth_link(self) -> int | None:
        """The unauthenticated link open longest (the one to evict), or ``None``."""
        with self.lock:
            own = self.session.link if self.session is not None else None
            waiting = [lk for lk in self._links.values() if lk.id != own and lk.closeable]
            return min(waiting, key=lambda lk: lk.opened_t).id if waiting else None

    def close_link(self, link_id: int, why: str = "closed", now: float | None = None) -> None:
        """The link is gone (closed, errored, half-closed): vent at once if it held the session."""
        with self.lock:
            now = self.clock() if now is None else now
            link = self._links.pop(link_id, None)
            if link is None:
                return
            self._event(now, "link", "close", f"link {link_id}: {why}")
            if self.session is not None and self.session.link == link_id:
                self._vent(now, P.VentReason.LINK, True, f"link {link_id} {why}")

    def receive(self, link_id: int, data: bytes, now: float | None = None) -> None:
        """Bytes arrive on a link (buffered, bounded, processed unless the firmware is busy)."""
        with self.lock:
            now = self.clock() if now is None else now
            link = self._links.get(link_id)
            if link is None or now < self._booting_until:
                return  # a booting rig hears nothing
            link.lines.feed(data)
            self.service(now)

    def service(self, now: float | None = None) -> None:
        """Run the firmware up to ``now``: safety checks, stall/boot ends, buffered input."""
        with self.lock:
            now = self.clock() if now is None else now
            self._safety(now)
            if self._busy(now):
                return
            if self._resume is not None:
                (lid, frame), self._resume = self._resume, None
                if lid in self._links:
                    self._process(self._links[lid], frame, now)
            # the controller's link first and without a budget; a pre-auth link needs only a
            # HELLO and an AUTH, so it gets a few lines per pass (the rest stays buffered,
            # bounded): a flood of garbage from strangers cannot starve the session
            own = self.session.link if self.session is not None else None
            links = sorted(self._links.values(), key=lambda lk: lk.id != own)
            for link in links:
                budget = math.inf if link.id == own else PREAUTH_LINES_PER_PASS
                while (
                    budget > 0
                    and not self._busy(now)
                    and link.close is None
                    and link.id in self._links
                ):
                    line = link.lines.next_line()
                    if line is None:
                        break
                    budget -= 1
                    self._on_line(link, line, now)

    def _busy(self, now: float) -> bool:
        return now < self._stalled_until or now < self._booting_until

    def take_output(self) -> dict[int, tuple[bytes, str | None]]:
        """Per link: bytes to send, and why the link must be closed (``None``: keep it)."""
        with self.lock:
            out: dict[int, tuple[bytes, str | None]] = {}
            for link in self._links.values():
                if link.out or link.close is not None:
                    out[link.id] = (b"".join(link.out), link.close)
                    link.out.clear()
            return out

    def next_wakeup(self, now: float) -> float:
        with self.lock:
            t = min(
                self.watchdog_deadline,
                self._stalled_until if self._stalled_until > now else math.inf,
                self._booting_until if self._booting_until > now else math.inf,
                min(
                    (
                        lk.opened_t + self.config.auth_timeout_s
                        for lk in self._links.values()
                        if lk.closeable
                        and lk.close is None
                        and (self.session is None or self.session.link != lk.id)
                        and lk.opened_t + self.config.auth_timeout_s > now
                    ),
                    default=math.inf,
                ),
            )
            if self.state == P.State.ACTIVE or any(s is not None for s in self._over_since):
                t = min(t, now + CONTROL_PERIOD_S)
            if not self._busy(now) and any(lk.lines.ready for lk in self._links.values()):
                t = now  # lines left over by a pass's per-link budget
            return t

    def buffered_bytes(self) -> int:
        """Input held across all links (bounded by ``MAX_BUFFER_BYTES`` per link)."""
        with self.lock:
            return sum(lk.lines.pending for lk in self._links.values())

    # -- frames ------------------------------------------------------------------------------

    def _send(self, link: _Link, data: bytes) -> None:
        if self._crc_left is None or self._crc_left > 0:
            last = data[-2:-1]
            data = data[:-2] + (b"0" if last != b"0" else b"1") + b"\n"  # still hex, wrong
            if self._crc_left is not None:
                self._crc_left -= 1
        link.out.append(data)

    def _discard(self, link: _Link, why: str) -> None:
        self.discarded += 1
        link.discarded += 1
        if link.discarded <= 3 or link.discarded % 100 == 0:
            self._event(self._t, "discard", "", f"link {link.id}: {why} (#{link.discarded})")

    def _on_line(self, link: _Link, line: bytes, now: float) -> None:
        own = self.session is not None and self.session.link == link.id
        try:
            frame = P.decode_line(
                line, self.session.key if own and self.session else None, P.Sender.HOST
            )
        except P.FrameError as exc:
            self.invalid_frames += 1
            self._discard(link, f"invalid frame ({exc.reason})")
            return
        self.valid_frames += 1
        if own:
            self.received.append((now, line + b"\n"))
        if self._trigger_faults(link, now):
            if now < self._stalled_until:
                self._resume = (link.id, frame)
            return
        self._process(link, frame, now)

    def _trigger_faults(self, link: _Link, now: float) -> bool:
        """Faults triggered by this (the ``valid_frames``-th) frame; True: do not process it."""
        skip = False
        for f in self.config.faults:
            if f.after != self.valid_frames:
                continue
            self._event(now, "fault", f.kind, f.describe())
            if f.kind == FaultKind.DROP:
                link.close = "dropped by fault injection"  # the rig vents when it is closed
                skip = True
            elif f.kind == FaultKind.CRC:
                self._crc_left = f.count
            elif f.kind == FaultKind.STALL:
                self._stalled_until = now + f.seconds
                skip = True
            elif f.kind == FaultKind.STUCK:
                self.stuck[f.channel] = True
            elif f.kind == FaultKind.SENSOR:
                self.sensor_failed[f.channel] = True
            elif f.kind == FaultKind.SURGE:
                self.surging[f.channel] = True
            elif f.kind == FaultKind.REBOOT:
                self._vent(now, P.VentReason.BOOT, True, "reboot")
                self._boot(now)
                for lk in self._links.values():
                    lk.lines.clear()
                    lk.challenge = None
                    if lk.closeable:
                        lk.close = "rig rebooted"
                self._event(now, "reboot", "", f"boot id {self.boot_id}")
                self._booting_until = now + self.config.boot_s
                skip = True
            elif f.kind == FaultKind.REPLAY and self.session is not None:
                # an attacker on the wire re-sends what the controller sent: all must be stale
                for _, raw in list(self.received)[-9:-1]:
                    link.lines.feed(raw)
                self.attacks.append(f)
            else:
                self.attacks.append(f)
        return skip

    def _process(self, link: _Link, frame: P.Frame, now: float) -> None:
        if frame.verb == P.Verb.HELLO:
            self._on_hello(link, frame, now)
        elif frame.verb == P.Verb.AUTH:
            self._on_auth(link, frame, now)
        elif self.session is None or self.session.link != link.id:
            self._discard(link, f"{frame.verb} outside a session")  # cannot happen: no key
        else:
            self._on_command(link, frame, now)

    def _on_hello(self, link: _Link, frame: P.Frame, now: float) -> None:
        f = frame.fields
        if frame.seq != 0 or len(f) != 2 or f[0] != str(P.PROTOCOL_VERSION) or not P.is_nonce(f[1]):
            self._discard(link, "HELLO not v2")
            return
        # A HELLO while another link holds the session gets a decoy CHALLENGE, drawn and kept
        # exactly like a real one (spec section 7.1): a stranger's view must not tell whether
        # a session runs. One controller at a time is enforced at AUTH (_on_auth).
        if self.session is not None and self.session.link == link.id:
            self._vent(now, P.VentReason.NEWSESSION, True, f"HELLO on link {link.id}")
            link.opened_t = now  # a pre-authentication link again: its auth timeout restarts
        link.busy = None
        body = frame.body()
        if link.challenge is not None and link.challenge[2] == body:
            rn = link.challenge[0]  # a retransmitted HELLO: the same challenge
        else:
            rn = self._random(P.NONCE_BYTES).hex().upper()
            link.challenge = (rn, f[1], body)
            link.challenge_t = now
        self._send(link, P.encode(P.challenge(rn)))

    def _on_auth(self, link: _Link, frame: P.Frame, now: float) -> None:
        s = self.session
        if (
            s is not None
            and s.link == link.id
            and s.window.last_seq == 1
            and frame.body() == s.auth_body
        ):
            self._send(link, s.auth_reply)  # a retransmitted AUTH: the cached ACK AUTH
            return
        if link.busy is not None and link.busy[0] == frame.body():
            self._send(link, link.busy[1])  # a retransmitted AUTH: the cached NAK AUTH BUSY
            return
        pending, link.challenge = link.challenge, None  # consumed by this attempt, good or bad
        # the same check (one HMAC) whether or not another link holds a session (section 7.2)
        req = (
            A.verify_auth(frame, self._key, pending[0], pending[1], self.config.channels)
            if pending is not None and (s is None or s.link != link.id)
            else None
        )
        if req is None or pending is None:
            link.bad_auth += 1
            self._discard(link, f"bad AUTH ({link.bad_auth})")
            if link.bad_auth >= MAX_BAD_AUTH and link.closeable:
                link.close = f"{MAX_BAD_AUTH} bad AUTHs"
            return
        if s is not None:
            # a holder of the key while another link holds the session: refused, MAC'd under
            # the K_s of this AUTH (only a key holder can read it); the session is untouched
            ks_busy = A.session_key(self._key, pending[0], pending[1])
            busy = P.encode(P.nak(A.AUTH_SEQ, P.Verb.AUTH, P.NakCode.BUSY), ks_busy, P.Sender.RIG)
            link.busy = (frame.body(), busy)
            self._event(now, "auth", "busy", f"link {link.id}: link {s.link} holds the session")
            self._send(link, busy)
            return
        n = req.channels
        eff = P.SessionLimits(
            tuple(min(a, b) for a, b in zip(self.limits_pa[:n], req.limits_pa, strict=True)),
            min(self.config.rate_limit_pa_s, req.rate_pa_s),
        )
        ks = A.session_key(self._key, pending[0], pending[1])
        info = P.SessionInfo(
            self.config.firmware,
            self.boot_id,
            self.config.watchdog_ms,
            eff.limits_pa,
            eff.rate_pa_s,
        )
        reply = P.encode(P.ack_auth(info), ks, P.Sender.RIG)
        self.advance(now)
        self.setpoint_pa[:] = 0.0
        self.session = _Session(
            link.id, ks, P.ReplayWindow(1, frame.body(), reply), eff, frame.body(), reply
        )
        self.state, self.reason = P.State.IDLE, P.VentReason.NONE
        # other links keep their pending challenges: a key holder answering one gets NAK AUTH
        # BUSY, anyone else silence (spec section 7.3 step 3)
        link.bad_auth = 0
        self._event(
            now,
            "session",
            "start",
            f"link {link.id}, {n} channels, limits {' '.join(str(x) for x in eff.limits_pa)} Pa, "
            f"rate {eff.rate_pa_s} Pa/s",
        )
        self._feed_watchdog(now)
        self._send(link, reply)

    def _on_command(self, link: _Link, frame: P.Frame, now: float) -> None:
        s = self.session
        assert s is not None
        verdict = s.window.classify(frame)
        if verdict == P.Acceptance.STALE:
            self._discard(link, f"stale seq {frame.seq} (replay refused)")
            return
        if verdict == P.Acceptance.RETRANSMISSION:
            if s.window.last_reply is not None:
                self._send(link, s.window.last_reply)
            return
        reply = P.encode(self._execute(frame, now), s.key, P.Sender.RIG)
        s.window.accept(frame, reply)
        self._send(link, reply)

    def _feed_watchdog(self, now: float) -> None:
        self.executed += 1
        self.last_executed_t = now
        self.watchdog_deadline = now + self.config.watchdog_ms / 1000.0

    def _execute(self, frame: P.Frame, now: float) -> P.Frame:
        s = self.session
        assert s is not None
        verb, f, seq = frame.verb, frame.fields, frame.seq
        n = s.limits.channels
        if verb == P.Verb.VENT:
            self._vent(now, P.VentReason.HOST, False)
            self._feed_watchdog(now)
            return P.ack_status(seq, verb, self.status(now))
        if verb == P.Verb.SET:
            if len(f) != n:
                return P.nak(seq, verb, P.NakCode.ARGS, str(n))
            values = []
            for i, text in enumerate(f):
                try:
                    v = P.parse_int(text, "pressure")
                except P.ProtocolError:
                    return P.nak(seq, verb, P.NakCode.ARGS, str(i))
                if not (0 <= v <= s.limits.limits_pa[i]):
                    return P.nak(seq, verb, P.NakCode.RANGE, str(i))
                values.append(v)
            if self.state == P.State.VENTED:
                return P.nak(seq, verb, P.NakCode.VENTED, self.reason)
            self.advance(now)
            status = self.status(now)  # measured before the new setpoints act
            self.setpoint_pa[:] = 0.0
            self.setpoint_pa[:n] = values
            self.state = P.State.ACTIVE
            self._feed_watchdog(now)
            return P.ack_status(seq, verb, replace(status, state=self.state, reason=self.reason))
        if verb in (P.Verb.READ, P.Verb.HEARTBEAT):
            if f:
                return P.nak(seq, verb, P.NakCode.ARGS)
            self.advance(now)
            self._feed_watchdog(now)
            return P.ack_status(seq, verb, self.status(now))
        return P.nak(seq, verb, P.NakCode.VERB)

    # -- inspection --------------------------------------------------------------------------

    def snapshot(self) -> dict[str, Any]:
        with self.lock:
            self.service()
            return {
                "state": None if self.state is None else str(self.state),
                "reason": str(self.reason),
                "session": self.session is not None,
                "session_link": None if self.session is None else self.session.link,
                "links": sorted(self._links),
                "pressure_pa": self.pressure_pa.tolist(),
                "setpoint_pa": self.setpoint_pa.tolist(),
                "valid_frames": self.valid_frames,
                "invalid_frames": self.invalid_frames,
                "discarded": self.discarded,
                "buffered_bytes": self.buffered_bytes(),
                "boot_id": self.boot_id,
                "events": [(e.t, e.kind, e.reason, e.detail) for e in self.events],
            }

    def vents(self) -> list[RigEvent]:
        with self.lock:
            return [e for e in self.events if e.kind == "vent"]


class RigServer:
    """Serve one :class:`SimRig` on TCP: several links, one authenticated controller.

    Each accepted connection is a link; the rig closes a link that has not authenticated within
    its auth timeout. End of input (close or half-close) or a socket error ends the link, and
    the rig vents at once if the link held the session.
    """

    def __init__(
        self,
        rig: SimRig,
        host: str = "127.0.0.1",
        port: int = 0,
        on_event: Callable[[RigEvent], None] | None = None,
        poll_s: float = 0.05,
    ):
        self.rig = rig
        self._listener = socket.create_server((host, port), backlog=16)
        self._listener.setblocking(False)
        self.host, self.port = self._listener.getsockname()[:2]
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._socks: dict[int, socket.socket] = {}
        self._on_event = on_event or (lambda e: None)
        self._poll_s = poll_s
        self._seen = 0
        self.connections = 0
        self.attack_results: list[Any] = []
        self._attack_threads: list[threading.Thread] = []
        self._accept_paused_until: float | None = None
        self._events: queue.Queue[RigEvent | None] = queue.Queue(maxsize=MAX_EVENTS)
        self.events_dropped = 0
        self._logger = threading.Thread(target=self._emit, name="iab-sim-rig-log", daemon=True)
        self.error: BaseException | None = None  # why serve_forever ended, if not by stop()

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"socket://{host}:{self.port}"

    def start(self) -> RigServer:
        self._logger.start()
        self._thread = threading.Thread(target=self.serve_forever, name="iab-sim-rig", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for t in self._attack_threads:
            t.join(timeout=3.0)
        if self._logger.is_alive():
            # the last events (the final vents) are flushed unless the log itself is stuck
            with contextlib.suppress(queue.Full):
                self._events.put(None, timeout=1.0)
            self._logger.join(timeout=2.0)

    def __enter__(self) -> RigServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _close(self, sel: selectors.BaseSelector, lid: int, why: str) -> None:
        sock = self._socks.pop(lid, None)
        if sock is not None:
            with contextlib.suppress(KeyError, ValueError):
                sel.unregister(sock)
            with contextlib.suppress(OSError):
                sock.close()
        self.rig.close_link(lid, why)

    def _accept(self, sel: selectors.BaseSelector) -> None:
        try:
            conn, addr = self._listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            # EMFILE, ENFILE, ENOBUFS, ECONNABORTED...: never fatal. Free a descriptor by
            # evicting the oldest unauthenticated link (never the session's); with nothing to
            # evict, stop listening briefly rather than spin on a readable listener.
            lid = self.rig.oldest_preauth_link()
            if lid is not None:
                self._close(sel, lid, f"evicted: cannot accept ({exc.strerror or exc})")
            elif self._accept_paused_until is None:
                sel.unregister(self._listener)
                self._accept_paused_until = self.rig.clock() + ACCEPT_PAUSE_S
            return
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        lid = self.rig.open_link(f"from {addr[0]}:{addr[1]}")
        self._socks[lid] = conn
        self.connections += 1
        sel.register(conn, selectors.EVENT_READ, lid)

    def _run_attack(self, fault: Fault) -> None:
        from . import attack

        def go() -> None:
            with self.rig.lock:
                frames = [raw for _, raw in self.rig.received]
            res = attack.run_attack(fault.kind, self.url, fault.seconds, frames[-16:])
            self.attack_results.append(res)
            with self.rig.lock:
                self.rig._event(self.rig.clock(), "attack", fault.kind, res.summary())

        t = threading.Thread(target=go, name=f"iab-attack-{fault.kind}", daemon=True)
        self._attack_threads.append(t)
        t.start()

    def serve_forever(self) -> None:
        """Serve until :meth:`stop`; an unexpected error ends it (links closed, so the rig
        vents) and is kept in :attr:`error` for :func:`serve` to report."""
        try:
            self._serve()
        except Exception as exc:  # noqa: BLE001 - reported by serve(), not a thread traceback
            self.error = exc

    def _serve(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._listener, selectors.EVENT_READ, None)
        rig = self.rig
        try:
            while not self._stop.is_set():
                now = rig.clock()
                if self._accept_paused_until is not None and now >= self._accept_paused_until:
                    sel.register(self._listener, selectors.EVENT_READ, None)
                    self._accept_paused_until = None
                timeout = max(0.0, min(self._poll_s, rig.next_wakeup(now) - now))
                for key, _ in sel.select(timeout):
                    if key.data is None:
                        self._accept(sel)
                        continue
                    lid = int(key.data)
                    sock = self._socks.get(lid)
                    if sock is None:
                        continue
                    try:
                        data = sock.recv(65536)
                    except (BlockingIOError, InterruptedError):
                        continue
                    except OSError as exc:
                        self._close(sel, lid, f"error ({exc.strerror or exc})")
                        continue
                    if not data:
                        self._close(sel, lid, "closed by the peer (end of input)")
                        continue
                    rig.receive(lid, data)
                rig.service()
                for lid, (out, close) in rig.take_output().items():
                    sock = self._socks.get(lid)
                    if sock is None:
                        continue
                    if out:
                        try:
                            sock.sendall(out)
                        except OSError as exc:
                            self._close(sel, lid, f"send failed ({exc.strerror or exc})")
                            continue
                    if close is not None:
                        self._close(sel, lid, close)
                while rig.attacks:
                    self._run_attack(rig.attacks.pop(0))
                self._drain()
        finally:
            for lid in list(self._socks):
                self._close(sel, lid, "server stopped")
            self._drain()
            sel.close()
            self._listener.close()

    def _drain(self) -> None:
        """Hand new events to the logger thread: the rig's loop never waits for its log (a
        stalled stderr must not stall the watchdog); when the queue is full, events are
        dropped and counted."""
        with self.rig.lock:
            new = self.rig.events_since(self._seen)
            self._seen = self.rig.event_count
        for e in new:
            try:
                self._events.put_nowait(e)
            except queue.Full:
                self.events_dropped += 1

    def _emit(self) -> None:
        dropped = 0
        while True:
            e = self._events.get()
            if e is None:
                return
            if self.events_dropped != dropped:
                n, dropped = self.events_dropped - dropped, self.events_dropped
                self._call(RigEvent(e.t, "log", "dropped", f"{n} events (the log was too slow)"))
            self._call(e)

    def _call(self, e: RigEvent) -> None:
        with contextlib.suppress(Exception):  # a failing log must not stop the logger
            self._on_event(e)


def format_event(e: RigEvent) -> str:
    """``[2026-12-12T04:05:06.123456Z] vent LINK ...``: how ``iab rig serve`` logs an event."""
    return f"[{wall_iso(e.wall)}] {e.line()}"


@dataclass(frozen=True)
class ServeInfo:
    """What :func:`serve` reports before serving."""

    url: str
    channels: int
    limit_pa: int
    watchdog_ms: int
    faults: tuple[str, ...]
    key_file: str
    key_created: bool
    loopback: bool

    def as_record(self) -> dict[str, Any]:
        return {
            "url": self.url,
            "channels": self.channels,
            "limit_pa": self.limit_pa,
            "watchdog_ms": self.watchdog_ms,
            "faults": list(self.faults),
            "key_file": self.key_file,
            "key_created": self.key_created,
            "loopback": self.loopback,
        }


LOOPBACK_HOSTS = frozenset({"127.0.0.1", "::1", "localhost"})


@contextlib.contextmanager
def serving(
    config: SimRigConfig,
    key: bytes,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    on_event: Callable[[RigEvent], None] | None = None,
) -> Iterator[RigServer]:
    """A started :class:`RigServer` for the duration of the ``with`` block."""
    server = RigServer(SimRig(config, key), host, port, on_event=on_event)
    server.start()
    try:
        yield server
    finally:
        server.stop()


def serve(
    config: SimRigConfig,
    key_path: os.PathLike[str] | str | None,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    on_ready: Callable[[ServeInfo], None],
    on_event: Callable[[RigEvent], None],
    stop: threading.Event,
) -> None:
    """The ``iab rig serve`` workflow: key (created 0600 if missing), server, serve until ``stop``.

    Raises
    ------
    KeyFileError
        If the key file cannot be read or created.
    OSError
        If the address cannot be bound.
    """
    from pathlib import Path

    from .keyfile import create_key, default_key_path

    path = Path(key_path) if key_path is not None else default_key_path()
    key, created = create_key(path)
    with serving(config, key, host=host, port=port, on_event=on_event) as server:
        on_ready(
            ServeInfo(
                server.url,
                config.channels,
                config.limit_pa,
                config.watchdog_ms,
                tuple(f.describe() for f in config.faults),
                str(path),
                created,
                host in LOOPBACK_HOSTS,
            )
        )
        while not stop.wait(0.2):
            if server.error is not None:
                from ..errors import RuntimeFault

                exc = server.error
                raise RuntimeFault(f"rig server stopped: {type(exc).__name__}: {exc}")
