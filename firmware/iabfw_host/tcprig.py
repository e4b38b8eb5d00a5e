"""The firmware's controller on TCP (host only): several links at once, as a networked build
(e.g. an ESP32 on Wi-Fi) would serve them, so the multi-link rules of the protocol run on the
firmware's own code: one controller at a time, a link that has not authenticated within
``auth_timeout_ms`` is closed, 3 bad AUTHs close a link, a closed or half-closed link vents its
session at once, a WATCHDOG vent closes the link. The plant is :mod:`iabfw_host.plant`, as for
the pty rig.
"""

from __future__ import annotations

import contextlib
import selectors
import socket
import threading
import time
from collections.abc import Callable

from iabfw import FIRMWARE_ID
from iabfw.compat import ticks_ms
from iabfw.controller import Controller, Link

from .plant import Plant, make_hal
from .ptyrig import PtyRigConfig, RigEvent

MAX_LINKS = 8  # a bounded number of sockets, as on a microcontroller


class TcpRig:
    """Serve the firmware's controller on ``host:port``; :attr:`url` is ``socket://...``."""

    def __init__(
        self,
        key: bytes,
        config: PtyRigConfig | None = None,
        host: str = "127.0.0.1",
        port: int = 0,
        on_event: Callable[[RigEvent], None] | None = None,
    ):
        self.config = cfg = config or PtyRigConfig()
        self.plant = Plant(
            cfg.channels, time_constant_s=cfg.time_constant_s, noise_pa=cfg.noise_pa, seed=cfg.seed
        )
        self.events: list[RigEvent] = []
        self._on_event = on_event
        self.lock = threading.RLock()
        self.ctl = Controller(
            make_hal(self.plant, cfg.kind),
            key,
            [cfg.limit_pa] * cfg.channels,
            cfg.rate_pa_s,
            cfg.watchdog_ms,
            now=ticks_ms(),
            firmware=FIRMWARE_ID + "-tcp",
            log=lambda _now, kind, reason, detail: self._event(kind, reason, detail),
        )
        self._listener = socket.create_server((host, port), backlog=8)
        self._listener.setblocking(False)
        self.host, self.port = self._listener.getsockname()[:2]
        self._socks: dict[socket.socket, Link] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"socket://{self.host}:{self.port}"

    def _event(self, kind: str, reason: str = "", detail: str = "") -> None:
        ev = RigEvent(time.monotonic(), kind, reason, detail)
        with self.lock:
            self.events.append(ev)
        if self._on_event is not None:
            self._on_event(ev)

    def vented(self) -> bool:
        with self.lock:
            return all(self.plant.exhaust_open) and not any(self.plant.supply_open)

    def start(self) -> TcpRig:
        self._thread = threading.Thread(target=self._serve, name="iab-fw-tcp", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def __enter__(self) -> TcpRig:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _close(self, sel: selectors.BaseSelector, sock: socket.socket, why: str) -> None:
        link = self._socks.pop(sock)
        self.ctl.link_closed(link, ticks_ms())  # vents at once if the session lived here
        self.ctl.links.remove(link)
        with contextlib.suppress(KeyError, ValueError):
            sel.unregister(sock)
        with contextlib.suppress(OSError):
            sock.close()
        self._event("link", "CLOSED", f"{link.name}: {why}")

    def _serve(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._listener, selectors.EVENT_READ, None)
        period = self.config.period_ms
        try:
            while not self._stop.is_set():
                with self.lock:
                    wait = self.ctl.next_deadline(ticks_ms(), period) / 1000.0
                for key, _ in sel.select(wait):
                    with self.lock:
                        self._ready(sel, key.fileobj)
                with self.lock:
                    self.plant.advance(time.monotonic())
                    self.ctl.step(ticks_ms())
                    for sock, link in list(self._socks.items()):
                        out = self.ctl.take_output(link)
                        if out:
                            try:
                                sock.sendall(out)
                            except OSError:
                                self._close(sel, sock, "send failed")
                                continue
                        if link.close_requested:
                            self._close(sel, sock, "closed by the rig")
        finally:
            for sock in list(self._socks):
                self._close(sel, sock, "rig stopped")
            sel.close()
            self._listener.close()

    def _ready(self, sel: selectors.BaseSelector, obj: object) -> None:
        if obj is self._listener:
            try:
                conn, addr = self._listener.accept()
            except BlockingIOError:
                return
            if len(self._socks) >= MAX_LINKS:
                conn.close()  # bounded: a flood of connections cannot exhaust the rig
                return
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            link = self.ctl.add_link(f"{addr[0]}:{addr[1]}", closable=True, now=ticks_ms())
            self._socks[conn] = link
            sel.register(conn, selectors.EVENT_READ, None)
            return
        sock = obj
        assert isinstance(sock, socket.socket)
        try:
            data = sock.recv(4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:  # closed, reset or half-closed (FIN): the session on it vents now
            self._close(sel, sock, "peer closed")
            return
        self.plant.advance(time.monotonic())
        self.ctl.receive(self._socks[sock], data, ticks_ms())
