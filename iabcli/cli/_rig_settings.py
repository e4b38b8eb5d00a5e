"""Settings and signals shared by ``iab rig serve`` and ``iab rig serve --firmware``: the rig's
options in SI units with their bounds, the option an error is about, and a stop event that
SIGINT, SIGTERM and SIGHUP set."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from ..errors import InputError
from ._options import positive_quantity as _q

#: the watchdog's bounds (ms)
WATCHDOG_MS = (20, 2000)


def rig_settings(
    channels: int, limit: str, watchdog: str, time_constant: str, noise: str, seed: int
) -> dict[str, Any]:
    """The settings shared by the simulated rig and the reference firmware, from their options
    (SI; the limit in integer Pa, the watchdog in integer ms)."""
    from ..rig.protocol import MAX_PRESSURE_PA

    limit_pa = round(_q(limit, "pressure", "--limit"))
    if limit_pa > MAX_PRESSURE_PA:
        raise InputError(
            f"at most {MAX_PRESSURE_PA} Pa, the largest pressure the protocol carries "
            f"(got {limit})",
            key="--limit",
        )
    watchdog_ms = round(1000 * _q(watchdog, "time", "--watchdog"))
    # the silence before the rig vents on its own: at least 20 ms (the host heartbeats every
    # quarter of it), at most 2 s (longer, a host gone silent would hold the head's pressures)
    if not WATCHDOG_MS[0] <= watchdog_ms <= WATCHDOG_MS[1]:
        raise InputError(
            f"expected {WATCHDOG_MS[0]} ms to {WATCHDOG_MS[1] / 1000:g} s (got {watchdog}): the "
            f"rig vents after this long without a command",
            key="--watchdog",
        )
    if seed < 0:
        raise InputError(f"expected a non-negative integer (got {seed})", key="--seed")
    return {
        "channels": channels,
        "limit_pa": limit_pa,
        "watchdog_ms": watchdog_ms,
        "time_constant_s": _q(time_constant, "time", "--time-constant"),
        "noise_pa": _q(noise, "pressure", "--noise", allow_zero=True),
        "seed": seed,
    }


def listen_error(exc: OSError, host: str, port: int) -> InputError:
    """The option an ``OSError`` of serving is about: a file (the key), the host name, or the
    address and port."""
    import socket

    if exc.filename is not None:  # a file was refused (the key path), not the socket
        return InputError(f"cannot use the key file ({exc.strerror})", key="--key-file")
    # a name that does not resolve: getaddrinfo's errors are negative (EAI_*), also when an
    # event loop re-raises them as a plain OSError
    if isinstance(exc, socket.gaierror) or (exc.errno is not None and exc.errno < 0):
        return InputError(f"cannot resolve the host {host!r} ({exc.strerror})", key="--host")
    return InputError(f"cannot listen on {host}:{port} ({exc.strerror})", key="--port")


@contextmanager
def config_errors(channel_words: str) -> Iterator[None]:
    """A rig configuration's ``ValueError`` as an input error at ``--channels`` (its message
    contains ``channel_words``) or else at ``--fault``."""
    try:
        yield
    except ValueError as exc:
        key = "--channels" if channel_words in str(exc) else "--fault"
        raise InputError(str(exc), key=key) from None


class SignalEvent(threading.Event):
    """An event a signal handler may set. ``Event.set`` takes the event's lock, which the main
    thread (where handlers run) may hold, interrupted inside ``wait``: a deadlock that left
    ``rig serve`` running after SIGHUP. Here ``set`` only flips a flag and ``wait`` polls."""

    def __init__(self) -> None:
        super().__init__()
        self._flag = False

    def set(self) -> None:
        self._flag = True

    def is_set(self) -> bool:
        return self._flag

    def wait(self, timeout: float | None = None) -> bool:
        end = None if timeout is None else time.monotonic() + timeout
        while not self._flag and (end is None or time.monotonic() < end):
            time.sleep(0.02 if end is None else max(0.0, min(0.02, end - time.monotonic())))
        return self._flag


@contextmanager
def until_signalled() -> Iterator[threading.Event]:
    """An event set by SIGINT, SIGTERM or SIGHUP (the terminal closing) while the block runs; the
    old handlers come back after."""
    done = SignalEvent()
    sigs = [getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)]
    old = {s: signal.signal(s, lambda *_: done.set()) for s in sigs}
    try:
        yield done
    finally:
        for s, h in old.items():
            signal.signal(s, h)
