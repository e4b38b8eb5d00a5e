"""``iab rig serve``: a simulated valve rig on TCP (``iab run-schedule`` is in ``run_schedule``).

A thin shell: options are parsed here and named in errors; the work is
:func:`iabcli.rig.simrig.serve`.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

from ..errors import InputError
from ._app import app, print_json
from ._options import positive_quantity as _q

rig_app = typer.Typer(
    help="The valve rig: a simulated rig speaking protocol v2 (docs/rig-protocol.md).",
    no_args_is_help=True,
)
app.add_typer(rig_app, name="rig")

KEY_HELP = "shared rig key (default $XDG_CONFIG_HOME/iab/rig.key, else ~/.config/iab/rig.key)"


def _faults(texts: list[str], option: str) -> tuple[Any, ...]:
    from ..rig.simrig import parse_fault

    try:
        return tuple(parse_fault(t) for t in texts)
    except ValueError as exc:
        raise InputError(str(exc), key=option) from None


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


_O = typer.Option
FAULT_HELP = (
    "inject a fault: drop:N, crc:N[:COUNT], stall:N[:SECONDS], stuck:N[:CHANNEL], "
    "sensor:N[:CHANNEL], reboot:N, surge:N[:CHANNEL]; or an attack: squat:N[:SECONDS], "
    "replay:N, stranger:N (N: the N-th valid frame)"
)
HostO = Annotated[str, _O("--host", help="address to bind (loopback unless told otherwise)")]
PortO = Annotated[int, _O("--port", help="TCP port (0: any free port)")]
ChannelsO = Annotated[int, _O("--channels", help="number of valve channels")]
LimitO = Annotated[str, _O("--limit", help="the rig's own per-channel pressure limit")]
WatchdogO = Annotated[
    str, _O("--watchdog", help="vent and end the session after this long without a command")
]
TauO = Annotated[str, _O("--time-constant", help="first-order regulator lag")]
NoiseO = Annotated[str, _O("--noise", help="sensor noise (standard deviation)")]
SeedO = Annotated[int, _O("--seed", help="seed of the sensor noise")]
KeyO = Annotated[Path | None, _O("--key-file", help=KEY_HELP + "; created 0600 if missing")]
FaultO = Annotated[list[str], _O("--fault", help=FAULT_HELP)]
JsonO = Annotated[bool, _O("--json", help="print the URL as JSON")]
FirmwareO = Annotated[
    bool, _O("--firmware", help="serve the reference firmware (firmware/) on a pty instead")
]


def rig_settings(
    channels: int, limit: str, watchdog: str, time_constant: str, noise: str, seed: int
) -> dict[str, Any]:
    """The settings shared by the simulated rig and the reference firmware, from their options
    (SI; the limit in integer Pa, the watchdog in integer ms)."""
    return {
        "channels": channels,
        "limit_pa": round(_q(limit, "pressure", "--limit")),
        "watchdog_ms": round(1000 * _q(watchdog, "time", "--watchdog")),
        "time_constant_s": _q(time_constant, "time", "--time-constant"),
        "noise_pa": _q(noise, "pressure", "--noise", allow_zero=True),
        "seed": seed,
    }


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


def _announce(info: Any, cfg: Any, json_out: bool) -> None:
    """The URL on stdout (or JSON), then what is served on stderr."""
    print_json(info.as_record()) if json_out else print(info.url, flush=True)
    sys.stdout.flush()
    if not info.loopback:
        _stderr(
            f"WARNING: listening on {info.url}, not loopback: anyone who can reach it can attempt to authenticate"
        )
    faults = ", ".join(info.faults) or "none"
    _stderr(
        f"simulated rig: {cfg.channels} channels, limit {cfg.limit_pa / 1000:g} kPa, watchdog "
        f"{cfg.watchdog_ms} ms, key {'created' if info.key_created else 'loaded'} "
        f"({info.key_file}), faults: {faults}"
    )


@rig_app.command("serve")
def serve(
    host: HostO = "127.0.0.1",
    port: PortO = 0,
    channels: ChannelsO = 8,
    limit: LimitO = "120 kPa",
    watchdog: WatchdogO = "500 ms",
    time_constant: TauO = "50 ms",
    noise: NoiseO = "20 Pa",
    seed: SeedO = 0,
    key_file: KeyO = None,
    fault: FaultO = [],  # noqa: B006 - typer's option default, never mutated
    json_out: JsonO = False,
    firmware: FirmwareO = False,
) -> None:
    """Serve a simulated valve rig on TCP. Prints its URL (socket://HOST:PORT) on stdout, then
    logs links, sessions, vents (cause, UTC time) and faults on stderr until Ctrl-C, SIGTERM or
    SIGHUP.
    With --firmware: the reference firmware's own code on a pty; prints /dev/pts/N."""
    if firmware:
        from .rig_firmware import serve_firmware

        args = (channels, limit, watchdog, time_constant, noise, seed, key_file, fault, json_out)
        return serve_firmware(host, port, *args)
    from ..rig.simrig import SimRigConfig, format_event
    from ..rig.simrig import serve as serve_rig

    if not (0 <= port <= 65535):
        raise InputError(f"expected a port in 0..65535 (got {port})", key="--port")
    faults = _faults(fault, "--fault")
    settings = rig_settings(channels, limit, watchdog, time_constant, noise, seed)
    with config_errors("channel"):
        cfg = SimRigConfig(**settings, faults=faults)
    with until_signalled() as done:
        try:
            serve_rig(
                cfg,
                key_file,
                host=host,
                port=port,
                on_ready=lambda info: _announce(info, cfg, json_out),
                on_event=lambda e: _stderr(format_event(e)),
                stop=done,
            )
        except InputError as exc:
            raise exc.located(key="--key-file") from None
        except OSError as exc:
            msg = f"cannot listen on {host}:{port} ({exc.strerror})"
            raise InputError(msg, key="--port") from None
    _stderr("stopped")
