"""``iab rig serve``: a simulated valve rig on TCP (``iab run-schedule`` is in ``run_schedule``).

A thin shell: options are parsed here and named in errors; the work is
:func:`iabcli.rig.simrig.serve`.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from ..errors import InputError
from ._app import app, print_json
from ._rig_settings import (  # noqa: F401 - re-exported for rig_firmware and the tests
    SignalEvent,
    config_errors,
    listen_error,
    rig_settings,
    until_signalled,
)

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
            raise listen_error(exc, host, port) from None
    _stderr("stopped")
