"""The firmware's controller behind a pseudo-terminal, with a simulated plant (host only).

:class:`PtyRig` opens a pty pair (``os.openpty``, raw mode via ``tty.setraw``), keeps the master
end and publishes the slave's path (``/dev/pts/N``): a host opens that path with pyserial exactly
as it opens a board's ``/dev/ttyACM0``. The loop is the board's ``main.py`` loop: read what
arrived, feed :class:`iabfw.controller.Controller`, run one control cycle, write the replies; the
firmware code is the same, only the devices under the HAL are simulated (``plant``).

Link loss: a pty's master sees a hang-up (POLLHUP, then EIO) when the last process holding the
slave closes it, the way a board's USB CDC sees DTR drop when the host closes the port or dies.
The rig reports it to the controller, which vents at once (reason LINK). A pty never closes from
the rig's side, so, as on a UART, 3 bad AUTHs only forget the challenge.

Faults (``KIND:N[:ARG]``, triggered by the N-th frame that passes the firmware's checks):
``drop`` the cable is cut (nothing passes either way until the host closes the port);
``crc:N[:COUNT]`` corrupt the check of COUNT replies (all if omitted); ``stall:N[:SECONDS]`` the
interpreter hangs: outputs stay as they were until the simulated ``machine.WDT`` resets the board
(``wdt_ms``), which vents; ``reboot`` reset now; ``stuck:N[:CH]`` a regulator freezes;
``sensor:N[:CH]`` a sensor fails; ``surge:N[:CH]`` a regulator fails open and drives full supply
pressure whatever it is told (the rig-side over-pressure vent must catch it); ``stranger`` a
second process opens the same line and sends, without the key, guessed MACs, CRC-only and v1
commands and an AUTH without a challenge; ``replay`` it re-sends the host's earlier frames. (A
stranger's HELLO on a serial line is indistinguishable from the host restarting: it vents,
reason NEWSESSION; ``tests/test_firmware_pty.py`` covers that case.)
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import threading
import time
import tty
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime

from iabfw import FIRMWARE_ID
from iabfw.compat import ticks_ms
from iabfw.controller import Controller

from .plant import Plant, make_hal

FAULT_KINDS = ("drop", "crc", "stall", "reboot", "stuck", "sensor", "surge", "stranger", "replay")
_ARG = {"crc": "COUNT", "stall": "SECONDS", "stuck": "CHANNEL", "sensor": "CHANNEL"}
_ARG["surge"] = "CHANNEL"


@dataclass(frozen=True)
class Fault:
    kind: str
    after: int
    channel: int = 0
    count: int | None = None
    seconds: float = 2.0

    def describe(self) -> str:
        arg = {
            "crc": "" if self.count is None else f":{self.count}",
            "stall": f":{self.seconds:g}",
        }.get(self.kind, f":{self.channel}" if self.kind in _ARG else "")
        return f"{self.kind}:{self.after}{arg}"


def parse_fault(text: str) -> Fault:
    """``KIND:N[:ARG]`` (see the module docstring). Raises ValueError saying what was expected."""
    parts = text.strip().split(":")
    kind = parts[0].lower()
    if kind not in FAULT_KINDS:
        raise ValueError(f"unknown fault {parts[0]!r} (expected one of {', '.join(FAULT_KINDS)})")
    if len(parts) < 2 or len(parts) > (3 if kind in _ARG else 2):
        form = f"{kind}:N" + (f"[:{_ARG[kind]}]" if kind in _ARG else "")
        raise ValueError(f"bad fault {text!r} (expected {form})")
    try:
        after = int(parts[1])
        if after < 1:
            raise ValueError
    except ValueError:
        raise ValueError(
            f"bad frame count in fault {text!r} (expected an integer N >= 1)"
        ) from None
    fault = Fault(kind, after)
    if len(parts) == 3:
        try:
            if kind == "stall":
                s = float(parts[2])
                if not s > 0:
                    raise ValueError
                fault = Fault(kind, after, seconds=s)
            else:
                v = int(parts[2])
                if v < (1 if kind == "crc" else 0):
                    raise ValueError
                fault = (
                    Fault(kind, after, count=v) if kind == "crc" else Fault(kind, after, channel=v)
                )
        except ValueError:
            what = {"stall": "seconds > 0", "crc": "a count >= 1"}.get(kind, "a channel >= 0")
            raise ValueError(f"bad argument in fault {text!r} (expected {what})") from None
    return fault


@dataclass
class RigEvent:
    t: float  # time.monotonic()
    kind: str  # vent | session | auth | fault | link | boot | stopped
    reason: str = ""
    detail: str = ""
    wall: float = field(default_factory=time.time)

    def text(self) -> str:
        return " ".join(x for x in (self.kind, self.reason, self.detail) if x)


def format_event(e: RigEvent) -> str:
    """``[2026-12-12T04:05:06.123456Z] vent LINK ...``, as ``iab rig serve`` logs its events."""
    stamp = datetime.fromtimestamp(e.wall, UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    return f"[{stamp}] {e.text()}"


@dataclass
class PtyRigConfig:
    channels: int = 8
    limit_pa: int = 120_000
    rate_pa_s: int = 1_000_000
    watchdog_ms: int = 500
    wdt_ms: int | None = None  # the hardware watchdog's timeout; default watchdog_ms
    kind: str = "proportional"
    noise_pa: float = 20.0
    seed: int = 0
    time_constant_s: float = 0.05
    period_ms: int = 2
    boot_s: float = 0.2
    faults: tuple[Fault, ...] = ()
    plant_options: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not 1 <= self.channels <= 32:
            raise ValueError(f"channels must be 1..32 (got {self.channels})")
        for f in self.faults:
            if f.kind in ("stuck", "sensor", "surge") and f.channel >= self.channels:
                raise ValueError(
                    f"fault {f.describe()}: channel {f.channel} outside 0..{self.channels - 1}"
                )


class PtyRig:
    """Serve the firmware's controller on a fresh pty; :attr:`path` is the host's device."""

    def __init__(
        self,
        key: bytes,
        config: PtyRigConfig | None = None,
        on_event: Callable[[RigEvent], None] | None = None,
    ):
        self.config = cfg = config or PtyRigConfig()
        self._key = key
        self._on_event = on_event
        self.events: list[RigEvent] = []
        self.received: deque[bytes] = deque(maxlen=200_000)  # every verified frame, raw
        self.lock = threading.RLock()
        self.plant = Plant(
            cfg.channels,
            time_constant_s=cfg.time_constant_s,
            noise_pa=cfg.noise_pa,
            seed=cfg.seed,
            **cfg.plant_options,
        )
        self.hal = make_hal(self.plant, cfg.kind)
        self._master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline: bytes pass as on a UART
        self.path = os.ttyname(slave)
        os.close(slave)  # the host's open is the only one: its close is a hang-up we can see
        os.set_blocking(self._master, False)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.boots = 0
        self._frames_total = 0  # frames counted across boots, for fault triggers
        self._fired: set[int] = set()
        self._cut = False
        self._crc_left: int | None = 0
        self._hung_until = -1.0
        self._booting_until = -1.0
        self.link_up = False
        self.ctl: Controller
        self._boot()

    # -- firmware lifecycle ------------------------------------------------------------------

    def _boot(self) -> None:
        self.boots += 1
        self.plant.advance(time.monotonic())
        self.ctl = Controller(
            self.hal,
            self._key,
            [self.config.limit_pa] * self.config.channels,
            self.config.rate_pa_s,
            self.config.watchdog_ms,
            now=ticks_ms(),
            firmware=FIRMWARE_ID + "-pty",
            log=self._log,
        )
        self.ctl.on_frame = self._on_frame
        self.link = self.ctl.add_link(self.path)
        self._base_frames = self._frames_total

    def _on_frame(self, line: bytes) -> None:
        # a fault takes effect before the frame that triggers it acts, as in iab rig serve
        self.received.append(line)
        self._trigger(time.monotonic())

    def _log(self, _now_ms: int, kind: str, reason: str = "", detail: str = "") -> None:
        self._event(RigEvent(time.monotonic(), kind, reason, detail))

    def _event(self, ev: RigEvent) -> None:
        with self.lock:
            self.events.append(ev)
        if self._on_event is not None:
            self._on_event(ev)

    def _reset(self, why: str) -> None:
        """A hardware reset: every coil de-energised (vented), then silent while booting."""
        self._event(RigEvent(time.monotonic(), "boot", "RESET", why))
        self.plant.advance(time.monotonic())
        self.plant.reset()
        self._booting_until = time.monotonic() + self.config.boot_s

    # -- control -----------------------------------------------------------------------------

    def start(self) -> PtyRig:
        self._thread = threading.Thread(target=self.serve_forever, name="iab-fw-pty", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with contextlib.suppress(OSError):
            os.close(self._master)

    def __enter__(self) -> PtyRig:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def snapshot(self) -> dict:
        with self.lock:
            state, reason = self.ctl.state()
            return {
                "state": state,
                "reason": reason,
                "session": self.ctl.session is not None,
                "pressure_pa": list(self.plant.p),
                "vents_open": list(self.plant.exhaust_open),
                "boot_id": self.ctl.boot_id,
                "discarded": self.ctl.discarded,
                "events": [(e.t, e.kind, e.reason, e.detail) for e in self.events],
            }

    def vented(self) -> bool:
        """True when every exhaust valve is open and every supply valve closed."""
        with self.lock:
            return all(self.plant.exhaust_open) and not any(self.plant.supply_open)

    # -- the loop ----------------------------------------------------------------------------

    def _hup(self) -> bool:
        p = select.poll()
        p.register(self._master, select.POLLIN)
        ev = p.poll(0)
        return bool(ev and ev[0][1] & select.POLLHUP)

    def _read(self) -> bytes | None:
        """Available bytes (possibly b''), or None if the link hung up."""
        try:
            return os.read(self._master, 4096)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:
                return None
            raise

    def _write(self, data: bytes) -> None:
        if self._crc_left is None or self._crc_left > 0:
            lines = []
            for ln in data.split(b"\n"):
                if ln and (self._crc_left is None or self._crc_left > 0):
                    ln = ln[:-1] + (b"0" if ln[-1:] != b"0" else b"1")  # still hex, wrong
                    if self._crc_left is not None:
                        self._crc_left -= 1
                lines.append(ln)
            data = b"\n".join(lines)
        with contextlib.suppress(OSError):  # nobody listening: the bytes are lost, as on a wire
            os.write(self._master, data)

    def _trigger(self, now: float) -> None:
        n = self._base_frames + self.ctl.frames_ok
        self._frames_total = n
        for idx, f in enumerate(self.config.faults):
            if idx in self._fired or n < f.after:
                continue
            self._fired.add(idx)
            self._event(RigEvent(now, "fault", f.kind, f.describe()))
            if f.kind == "drop":
                self._cut = True
            elif f.kind == "crc":
                self._crc_left = f.count
            elif f.kind == "stall":
                self._hung_until = now + f.seconds
            elif f.kind == "reboot":
                self._reset("fault injection")
            elif f.kind == "stuck":
                self.plant.stuck[f.channel] = True
            elif f.kind == "sensor":
                self.plant.sensor_failed[f.channel] = True
            elif f.kind == "surge":
                self.plant.u[f.channel] = self.plant.supply
                self.plant.stuck[f.channel] = True
            elif f.kind in ("stranger", "replay"):
                self._attack(f.kind)

    def _attack(self, kind: str) -> None:
        """Another process on the same line, without the key: nothing it sends may execute."""
        if kind == "replay":
            old = list(self.received)[:-1]  # MAC'd commands only (a HELLO would vent, see above)
            frames = [ln for ln in old if b" AUTH " not in ln and b" HELLO " not in ln][:8]
            junk = b"".join(b"\n" + ln + b"\n" for ln in frames)
        else:
            n = self.config.channels
            sets = " ".join(["99999"] * n)
            junk = b"".join(
                [
                    b"\n$999 SET " + sets.encode() + b"*" + b"0" * 32 + b"\n",
                    b"\n$1000 VENT*" + b"F" * 32 + b"\n",
                    b"\n$5 READ*FADB\n",
                    b"\n$0 HELLO 1 1A2B3C4D*33B2\n",
                    b"\n$1 AUTH 1 1000 1000 " + b"0" * 64 + b"*0000\n",
                ]
            )
        fd = os.open(self.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            os.write(fd, junk)
        finally:
            os.close(fd)  # the host still holds the line open: no hang-up

    def serve_forever(self) -> None:
        cfg = self.config
        wdt_s = (cfg.wdt_ms or cfg.watchdog_ms) / 1000.0
        poller = select.poll()
        poller.register(self._master, select.POLLIN)
        try:
            while not self._stop.is_set():
                if time.monotonic() < self._booting_until:
                    self._booting(poller)
                    continue
                with self.lock:
                    wait_ms = self.ctl.next_deadline(ticks_ms(), cfg.period_ms)
                if self.link_up:
                    hup = any(ev & select.POLLHUP for _, ev in poller.poll(wait_ms))
                else:
                    time.sleep(wait_ms / 1000.0)
                    if not self._hup():
                        self.link_up = True
                        self._cut = False
                        self._event(RigEvent(time.monotonic(), "link", "UP", self.path))
                    hup = False
                out = b""
                with self.lock:
                    data = self._read() if self.link_up else b""
                    tick = ticks_ms()
                    self.plant.advance(time.monotonic())
                    if data and not self._cut:
                        self.ctl.receive(self.link, data, tick)
                    if self.link_up and (hup or data is None):
                        self.link_up = False
                        self._event(RigEvent(time.monotonic(), "link", "DOWN", "host closed"))
                        self.ctl.link_closed(self.link, tick)
                    if time.monotonic() < self._booting_until:
                        continue
                    if self._hung_until < 0:
                        self.ctl.step(tick)
                    out = self.ctl.take_output(self.link)
                if self._hung_until >= 0 and not self._hang(wdt_s):
                    continue  # reset by the watchdog: the reply never left
                if out and self.link_up and not self._cut:
                    self._write(out)
        finally:
            self._event(RigEvent(time.monotonic(), "stopped"))

    def _booting(self, poller: select.poll) -> None:
        time.sleep(min(0.005, max(0.0, self._booting_until - time.monotonic())))
        with contextlib.suppress(OSError):
            os.read(self._master, 65536)  # a booting board hears nothing
        if time.monotonic() >= self._booting_until:
            with self.lock:
                self._boot()

    def _hang(self, wdt_s: float) -> bool:
        """The interpreter hangs until ``_hung_until``: outputs stay as they are. The loop feeds
        ``machine.WDT``; if the hang outlasts its timeout the board resets (vented). True if the
        loop survives the hang."""
        length = self._hung_until - time.monotonic()
        self._hung_until = -1.0
        if length > wdt_s:
            time.sleep(wdt_s)
            with self.lock:
                self.plant.advance(time.monotonic())
                self._reset(f"machine.WDT: main loop hung for {wdt_s * 1000:.0f} ms")
            return False
        time.sleep(max(0.0, length))
        return True


@dataclass(frozen=True)
class ServeInfo:
    """What :func:`serve` reports before serving: the device path first."""

    path: str
    channels: int
    limit_pa: int
    watchdog_ms: int
    wdt_ms: int
    faults: tuple[str, ...]
    key_file: str
    key_created: bool

    def as_record(self) -> dict:
        return {
            "device": self.path,
            "channels": self.channels,
            "limit_pa": self.limit_pa,
            "watchdog_ms": self.watchdog_ms,
            "wdt_ms": self.wdt_ms,
            "faults": list(self.faults),
            "key_file": self.key_file,
            "key_created": self.key_created,
        }


def serve(
    config: PtyRigConfig,
    key_path: os.PathLike[str] | str | None,
    *,
    on_ready: Callable[[ServeInfo], None],
    on_event: Callable[[RigEvent], None],
    stop: threading.Event,
) -> None:
    """The ``iab rig serve --firmware`` workflow: the key (created 0600 if missing, shared with
    ``iab run-schedule``), the firmware on a fresh pty, serve until ``stop``.

    Raises
    ------
    iabcli.rig.keyfile.KeyFileError
        If the key file cannot be read or created.
    """
    from pathlib import Path

    from iabcli.rig.keyfile import create_key, default_key_path

    path = Path(key_path) if key_path is not None else default_key_path()
    key, created = create_key(path)
    rig = PtyRig(key, config, on_event=on_event)
    on_ready(
        ServeInfo(
            rig.path,
            config.channels,
            config.limit_pa,
            config.watchdog_ms,
            config.wdt_ms or config.watchdog_ms,
            tuple(f.describe() for f in config.faults),
            str(path),
            created,
        )
    )
    rig.start()
    try:
        while not stop.wait(0.2):
            pass
    finally:
        rig.stop()
