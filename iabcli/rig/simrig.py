"""A simulated valve rig that speaks protocol v1, with pneumatics, a watchdog and fault injection.

:class:`SimRig` is the rig's firmware as a state machine driven by bytes in and a clock; it owns
no socket and no thread, so tests can step it deterministically. :class:`RigServer` puts one on a
TCP socket (loopback by default) for ``socket://`` URLs: ``iab rig serve``, the in-process rig of
``iab run-schedule`` without ``--rig``, and the end-to-end tests.

Pneumatics, per channel: a proportional regulator that drives the pressure towards its setpoint
(clipped at the supply pressure) as a first-order lag of time constant ``time_constant_s`` with
a flow (slew) limit; when vented, an exhaust valve with its own time constant drains it to zero;
a relief valve holds it at or below ``relief_pa``. The sensor adds seeded Gaussian noise.
The dynamics are integrated in closed form between events, so the result does not depend on
how often the server polls.
"""

from __future__ import annotations

import contextlib
import math
import selectors
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace

import numpy as np

from . import protocol as P

FAULT_KINDS = ("drop", "crc", "stall", "stuck", "sensor", "reboot")


@dataclass(frozen=True)
class Fault:
    """One injected fault, triggered by the ``after``-th valid frame the rig receives (1-based).

    kinds
        ``drop``   close the connection (the triggering frame is not processed);
        ``crc``    corrupt the CRC of the replies to ``count`` frames (``None``: all from then on);
        ``stall``  the firmware hangs for ``seconds`` (input is held, the watchdog still runs);
        ``stuck``  the regulator of ``channel`` freezes (its exhaust valve still vents);
        ``sensor`` the pressure sensor of ``channel`` fails (reads ``NAN``);
        ``reboot`` the rig resets: vents, forgets the session, is silent for ``boot_s``.
    """

    kind: str
    after: int
    channel: int = 0
    count: int | None = None
    seconds: float = 2.0

    def describe(self) -> str:
        extra = {
            "crc": f":{self.count}" if self.count is not None else "",
            "stall": f":{self.seconds:g}",
            "stuck": f":{self.channel}",
            "sensor": f":{self.channel}",
        }.get(self.kind, "")
        return f"{self.kind}:{self.after}{extra}"


def parse_fault(text: str) -> Fault:
    """Parse ``KIND:N[:ARG]`` (see :class:`Fault`).

    ``drop:N``, ``crc:N[:COUNT]``, ``stall:N[:SECONDS]``, ``stuck:N[:CHANNEL]``,
    ``sensor:N[:CHANNEL]``, ``reboot:N``.

    Raises
    ------
    ValueError
        With a message saying what was expected.
    """
    parts = text.strip().split(":")
    kind = parts[0].lower()
    if kind not in FAULT_KINDS:
        raise ValueError(f"unknown fault {parts[0]!r} (expected one of {', '.join(FAULT_KINDS)})")
    takes_arg = kind in ("crc", "stall", "stuck", "sensor")
    if len(parts) < 2 or len(parts) > (3 if takes_arg else 2):
        form = f"{kind}:N" + (
            {"crc": "[:COUNT]", "stall": "[:SECONDS]"}.get(kind, "[:CHANNEL]") if takes_arg else ""
        )
        raise ValueError(f"bad fault {text!r} (expected {form})")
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
            if kind == "stall":
                seconds = float(parts[2])
                if not (math.isfinite(seconds) and seconds > 0):
                    raise ValueError
                fault = replace(fault, seconds=seconds)
            else:
                value = int(parts[2])
                if value < (1 if kind == "crc" else 0):
                    raise ValueError
                fault = (
                    replace(fault, count=value) if kind == "crc" else replace(fault, channel=value)
                )
        except ValueError:
            what = {"stall": "a positive number of seconds", "crc": "a count >= 1"}.get(
                kind, "a channel >= 0"
            )
            raise ValueError(f"bad argument in fault {text!r} (expected {what})") from None
    return fault


@dataclass(frozen=True)
class SimRigConfig:
    """Parameters of the simulated rig (SI units; pressures gauge)."""

    channels: int = 8
    limit_pa: int = 50_000
    watchdog_ms: int = 500
    time_constant_s: float = 0.05
    vent_time_constant_s: float = 0.03
    max_slew_pa_s: float = 400_000.0
    supply_pa: float | None = None  # default 1.2 x limit
    relief_pa: float | None = None  # default: the limit
    noise_pa: float = 20.0
    seed: int = 0
    boot_s: float = 0.2
    firmware: str = "iab-sim-1.0"
    faults: tuple[Fault, ...] = ()

    def __post_init__(self):
        if not (1 <= self.channels <= P.MAX_CHANNELS):
            raise ValueError(f"channels must be 1..{P.MAX_CHANNELS} (got {self.channels})")
        if not (0 < self.limit_pa <= P.MAX_PRESSURE_PA):
            raise ValueError(f"limit must be in (0, {P.MAX_PRESSURE_PA}] Pa (got {self.limit_pa})")
        if self.watchdog_ms <= 0:
            raise ValueError("watchdog must be positive")
        for f in self.faults:
            if f.kind in ("stuck", "sensor") and f.channel >= self.channels:
                raise ValueError(
                    f"fault {f.describe()}: channel {f.channel} outside 0..{self.channels - 1}"
                )


@dataclass
class RigEvent:
    """Something the rig did, for inspection by tests and the ``rig serve`` console."""

    t: float
    kind: str  # vent | hello | reboot | fault | drop | session
    reason: str = ""
    detail: str = ""


class SimRig:
    """The firmware of a simulated rig: bytes in, bytes out, driven by an explicit clock.

    Thread-safety: callers serialise access (the server holds :attr:`lock`).
    """

    def __init__(
        self, config: SimRigConfig = SimRigConfig(), clock: Callable[[], float] = time.monotonic
    ):
        self.config = config
        self.clock = clock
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
        self.pressure_pa = np.zeros(n)
        self.setpoint_pa = np.zeros(n)
        self.stuck = np.zeros(n, dtype=bool)
        self.sensor_failed = np.zeros(n, dtype=bool)
        self.events: list[RigEvent] = []
        self.received: deque[tuple[float, bytes]] = deque(maxlen=200_000)  # valid frames, raw line
        self.valid_frames = 0
        self.invalid_frames = 0
        self.executed = 0
        self._held = bytearray()  # received, not yet processed (held while stalled)
        self._discarding = False
        self._resume_frame: P.Frame | None = None
        self._boots = 0
        self._out: list[bytes] = []
        self._drop = False
        self._crc_left: int | None = 0  # replies still to corrupt (None = all)
        self._stalled_until = -math.inf
        self._booting_until = -math.inf
        self._t = clock()
        self._boot(self._t, initial=True)

    # -- state -------------------------------------------------------------------------------

    def _boot(self, now: float, initial: bool = False) -> None:
        self._boots = 0 if initial else self._boots + 1
        self.boot_id = f"{(self.config.seed * 0x10000 + self._boots * 0x9E37) & 0xFFFFFFFF:08X}"
        self._boot_t = now
        self.session = False
        self.last_seq: int | None = None
        self._last_body: bytes | None = None
        self._last_reply: bytes | None = None
        self.state = P.IDLE
        self.reason = "NONE"
        self.setpoint_pa[:] = 0.0
        self.watchdog_deadline = math.inf
        self.last_executed_t = -math.inf

    def _vent(self, now: float, reason: str, state: str = P.VENTED) -> None:
        was = self.state
        self.setpoint_pa[:] = 0.0
        self.state = state
        if was != P.VENTED:  # a latched vent keeps its first cause
            self.reason = reason if state == P.VENTED else "NONE"
        self.watchdog_deadline = math.inf if state == P.VENTED else self.watchdog_deadline
        if state == P.VENTED and (was != P.VENTED or reason != "HOST"):
            self.events.append(RigEvent(now, "vent", reason))

    @property
    def vented(self) -> bool:
        """True when every exhaust valve is open (no regulator is driving pressure)."""
        return self.state != P.ACTIVE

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
        else:
            target = np.minimum(self.setpoint_pa, self.supply_pa)
            tau = np.full_like(p, cfg.time_constant_s)
            frozen = self.stuck
        # dp/dt = clip((target - p) / tau, -slew, +slew): linear at the slew limit until the
        # error is slew * tau, exponential after.
        slew = cfg.max_slew_pa_s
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
        return P.Status(self.uptime_ms(now), self.state, self.reason, self.measured())

    def hello_info(self) -> P.HelloInfo:
        return P.HelloInfo(
            P.PROTOCOL_VERSION,
            self.config.firmware,
            self.boot_id,
            self.config.watchdog_ms,
            self.limits_pa,
        )

    # -- I/O ---------------------------------------------------------------------------------

    def receive(self, data: bytes, now: float | None = None) -> None:
        """Bytes arrive from the host."""
        with self.lock:
            now = self.clock() if now is None else now
            if now < self._booting_until:
                return  # a booting rig hears nothing
            self._held.extend(data)
            self.service(now)

    def service(self, now: float | None = None) -> None:
        """Run the firmware up to ``now``: watchdog, stall/boot ends, held input."""
        with self.lock:
            now = self.clock() if now is None else now
            self._check_watchdog(now)
            self.advance(now)
            if self._busy(now):
                return
            if self._resume_frame is not None:
                frame, self._resume_frame = self._resume_frame, None
                self._process(frame, now)
            while not self._busy(now) and not self._drop:
                i = self._held.find(b"\n")
                if i < 0:
                    if len(self._held) >= P.MAX_LINE_BYTES:
                        self._discarding = True
                        self._held.clear()
                        self.invalid_frames += 1
                    break
                line = bytes(self._held[:i])
                del self._held[: i + 1]
                if self._discarding:
                    self._discarding = False
                    continue
                if line in (b"", b"\r"):
                    continue
                try:
                    frame = P.decode_line(line)
                except P.FrameError:
                    self.invalid_frames += 1
                    continue
                self._on_frame(frame, now)
            if now < self._booting_until or self._drop:
                self._held.clear()

    def _busy(self, now: float) -> bool:
        return now < self._stalled_until or now < self._booting_until

    def take_output(self) -> tuple[bytes, bool]:
        """Bytes to send to the host, and whether the link must be dropped."""
        with self.lock:
            out = b"".join(self._out)
            self._out.clear()
            drop, self._drop = self._drop, False
            return out, drop

    def next_wakeup(self, now: float) -> float:
        with self.lock:
            return min(
                self.watchdog_deadline,
                self._stalled_until if self._stalled_until > now else math.inf,
                self._booting_until if self._booting_until > now else math.inf,
            )

    def _check_watchdog(self, now: float) -> None:
        if self.session and self.state != P.VENTED and now >= self.watchdog_deadline:
            fire = self.watchdog_deadline
            self.advance(fire)
            self._vent(fire, "WDOG")
            self.events[-1].detail = f"detected {1000 * (now - fire):.1f} ms late"

    # -- frames ------------------------------------------------------------------------------

    def _reply(self, frame: P.Frame, cache: bool) -> None:
        data = P.encode(frame)
        if cache:
            self._last_reply = data
        self._send(data)

    def _send(self, data: bytes) -> None:
        if self._crc_left is None or self._crc_left > 0:
            # flip the last CRC digit: still hex, wrong value
            last = data[-2:-1]
            bad = b"0" if last != b"0" else b"1"
            data = data[:-2] + bad + b"\n"
            if self._crc_left is not None:
                self._crc_left -= 1
        self._out.append(data)

    def _trigger_faults(self, now: float) -> bool:
        """Faults triggered by this (the ``valid_frames``-th) frame. True if it must not be processed."""
        skip = False
        for f in self.config.faults:
            if f.after != self.valid_frames:
                continue
            self.events.append(RigEvent(now, "fault", f.kind, f.describe()))
            if f.kind == "drop":
                self._drop = True
                skip = True
            elif f.kind == "crc":
                self._crc_left = f.count
            elif f.kind == "stall":
                self._stalled_until = now + f.seconds
                skip = True
            elif f.kind == "stuck":
                self.stuck[f.channel] = True
            elif f.kind == "sensor":
                self.sensor_failed[f.channel] = True
            elif f.kind == "reboot":
                self.advance(now)
                self._vent(now, "FAULT")
                self._boot(now)
                self.events.append(RigEvent(now, "reboot", "", f"boot id {self.boot_id}"))
                self._booting_until = now + self.config.boot_s
                skip = True
        return skip

    def _on_frame(self, frame: P.Frame, now: float) -> None:
        raw = P.encode(frame)
        self.valid_frames += 1
        self.received.append((now, raw))
        if self._trigger_faults(now):
            if now < self._stalled_until:
                self._resume_frame = frame  # processed when the stall ends
            return
        self._process(frame, now)

    def _process(self, frame: P.Frame, now: float) -> None:
        body = frame.body()
        verb = frame.verb
        if verb == P.VENT:
            self._exec_vent(frame, now)
            return
        if verb == P.HELLO:
            self._exec_hello(frame, body, now)
            return
        if not self.session:
            self._reply(P.nak(frame.seq, verb, "NOSESSION"), cache=False)
            return
        if frame.seq == self.last_seq:
            if body == self._last_body and self._last_reply is not None:
                self._send(self._last_reply)  # a retry: same answer, not executed again
            else:
                self._reply(
                    P.nak(frame.seq, verb, "SEQ", str(P.next_seq(self.last_seq))), cache=False
                )
            return
        if frame.seq != P.next_seq(self.last_seq):
            self._reply(P.nak(frame.seq, verb, "SEQ", str(P.next_seq(self.last_seq))), cache=False)
            return
        # consumed: the reply (ACK or NAK) is cached for retries
        self.last_seq = frame.seq
        self._last_body = body
        reply = self._execute(frame, now)
        self._reply(reply, cache=True)

    def _feed_watchdog(self, now: float) -> None:
        self.executed += 1
        self.last_executed_t = now
        if self.state != P.VENTED:
            self.watchdog_deadline = now + self.config.watchdog_ms / 1000.0

    def _exec_vent(self, frame: P.Frame, now: float) -> None:
        # VENT is never refused; stray fields are ignored (a malformed VENT still vents)
        self.advance(now)
        self._vent(now, "HOST")
        if self.session and self.last_seq is not None and frame.seq == P.next_seq(self.last_seq):
            self.last_seq = frame.seq
            self._last_body = frame.body()
            self._reply(P.ack_status(frame.seq, P.VENT, self.status(now)), cache=True)
        else:
            self._reply(P.ack_status(frame.seq, P.VENT, self.status(now)), cache=False)
        self.executed += 1
        self.last_executed_t = now

    def _exec_hello(self, frame: P.Frame, body: bytes, now: float) -> None:
        if (
            self.session
            and frame.seq == self.last_seq
            and body == self._last_body
            and self._last_reply
        ):
            self._send(self._last_reply)
            return
        f = frame.fields
        if (
            len(f) != 2
            or not f[0].isdigit()
            or not all(c in "0123456789ABCDEF" for c in f[1])
            or len(f[1]) > 8
        ):
            self._reply(P.nak(frame.seq, P.HELLO, "ARGS"), cache=False)
            return
        if int(f[0]) != P.PROTOCOL_VERSION:
            self._reply(P.nak(frame.seq, P.HELLO, "VERSION", str(P.PROTOCOL_VERSION)), cache=False)
            return
        self.advance(now)
        if self.state == P.ACTIVE:
            self._vent(now, "HOST", state=P.IDLE)
            self.events.append(RigEvent(now, "vent", "HELLO"))
        self.state, self.reason = P.IDLE, "NONE"
        self.setpoint_pa[:] = 0.0
        self.session = True
        self.last_seq = frame.seq
        self._last_body = body
        self.events.append(RigEvent(now, "hello", "", f"nonce {f[1]}"))
        self._feed_watchdog(now)
        self._reply(P.ack_hello(frame.seq, self.hello_info()), cache=True)

    def _execute(self, frame: P.Frame, now: float) -> P.Frame:
        verb, f, seq = frame.verb, frame.fields, frame.seq
        if verb == P.SET:
            if len(f) != self.config.channels:
                return P.nak(seq, verb, "ARGS", str(self.config.channels))
            values = []
            for i, text in enumerate(f):
                try:
                    v = P.parse_int(text, "pressure")
                except P.ProtocolError:
                    return P.nak(seq, verb, "ARGS", str(i))
                if not (0 <= v <= self.limits_pa[i]):
                    return P.nak(seq, verb, "RANGE", str(i))
                values.append(v)
            if self.state == P.VENTED:
                return P.nak(seq, verb, "VENTED", self.reason)
            self.advance(now)
            status = self.status(now)  # measured before the new setpoints act
            self.setpoint_pa[:] = values
            self.state = P.ACTIVE
            self._feed_watchdog(now)
            return P.ack_status(seq, verb, replace(status, state=self.state, reason=self.reason))
        if verb in (P.READ, P.HEARTBEAT):
            if f:
                return P.nak(seq, verb, "ARGS")
            self.advance(now)
            self._feed_watchdog(now)
            return P.ack_status(seq, verb, self.status(now))
        return P.nak(seq, verb, "VERB")

    # -- inspection --------------------------------------------------------------------------

    def snapshot(self) -> dict:
        with self.lock:
            self.service()
            return {
                "state": self.state,
                "reason": self.reason,
                "session": self.session,
                "pressure_pa": self.pressure_pa.tolist(),
                "setpoint_pa": self.setpoint_pa.tolist(),
                "valid_frames": self.valid_frames,
                "invalid_frames": self.invalid_frames,
                "boot_id": self.boot_id,
                "events": [(e.t, e.kind, e.reason, e.detail) for e in self.events],
            }

    def received_frames(self) -> list[bytes]:
        with self.lock:
            return [raw for _, raw in self.received]


class RigServer:
    """Serve one :class:`SimRig` on a TCP socket, one connection at a time.

    A connection that arrives while another is open is refused (closed at once): a valve rig
    has one controlling host, as a serial line has one end.
    """

    def __init__(
        self,
        rig: SimRig,
        host: str = "127.0.0.1",
        port: int = 0,
        on_event: Callable[[str], None] | None = None,
        poll_s: float = 0.05,
    ):
        self.rig = rig
        self._listener = socket.create_server((host, port), backlog=4)
        self._listener.setblocking(False)
        self.host, self.port = self._listener.getsockname()[:2]
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._client: socket.socket | None = None
        self._on_event = on_event or (lambda msg: None)
        self._poll_s = poll_s
        self.connections = 0

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"socket://{host}:{self.port}"

    def start(self) -> RigServer:
        self._thread = threading.Thread(target=self.serve_forever, name="iab-sim-rig", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def __enter__(self) -> RigServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _close_client(self, sel: selectors.BaseSelector, why: str) -> None:
        if self._client is not None:
            with contextlib.suppress(KeyError, ValueError):
                sel.unregister(self._client)
            with contextlib.suppress(OSError):
                self._client.close()
            self._client = None
            self._on_event(f"connection closed ({why})")

    def serve_forever(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._listener, selectors.EVENT_READ, "listen")
        rig = self.rig
        try:
            while not self._stop.is_set():
                now = rig.clock()
                timeout = max(0.0, min(self._poll_s, rig.next_wakeup(now) - now))
                for key, _ in sel.select(timeout):
                    if key.data == "listen":
                        try:
                            conn, addr = self._listener.accept()
                        except BlockingIOError:
                            continue
                        if self._client is not None:
                            conn.close()
                            self._on_event(f"refused a second connection from {addr[0]}:{addr[1]}")
                            continue
                        conn.setblocking(False)
                        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                        self._client = conn
                        self.connections += 1
                        sel.register(conn, selectors.EVENT_READ, "client")
                        self._on_event(f"connection from {addr[0]}:{addr[1]}")
                    else:
                        try:
                            data = self._client.recv(65536)
                        except (BlockingIOError, InterruptedError):
                            continue
                        except OSError:
                            data = b""
                        if not data:
                            self._close_client(sel, "host closed the link")
                            continue
                        rig.receive(data)
                rig.service()
                out, drop = rig.take_output()
                if out and self._client is not None:
                    try:
                        self._client.sendall(out)
                    except OSError:
                        self._close_client(sel, "send failed")
                if drop:
                    self._close_client(sel, "fault injection: link dropped")
                    with rig.lock:
                        rig.events.append(RigEvent(rig.clock(), "drop"))
                for ev in _drain_events(rig):
                    self._on_event(ev)
        finally:
            self._close_client(sel, "server stopped")
            sel.close()
            self._listener.close()


def _drain_events(rig: SimRig, _seen: dict = {}) -> Iterable[str]:
    key = id(rig)
    with rig.lock:
        start = _seen.get(key, 0)
        new = rig.events[start:]
        _seen[key] = len(rig.events)
    for e in new:
        yield " ".join(x for x in (e.kind, e.reason, e.detail) if x)
