"""``iab rig serve --firmware`` (the reference firmware behind a pty) and ``iab rig probe URL``.

Thin shells: the work is :func:`iabfw_host.ptyrig.serve` (the firmware's own controller from
``firmware/``, on a simulated plant) and :func:`iabcli.rig.probe.probe_rig`.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from ..errors import InputError, RuntimeFault
from ._app import print_json
from ._options import positive_quantity as _q
from .rig import KEY_HELP, _stderr, config_errors, rig_app, rig_settings, until_signalled

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"


def firmware_host() -> Any:
    """The host side of ``firmware/`` (``iabfw_host.ptyrig``), importable from a source tree."""
    if not (FIRMWARE_DIR / "iabfw_host" / "ptyrig.py").is_file():
        raise RuntimeFault(
            f"the firmware sources are not at {FIRMWARE_DIR} (--firmware needs a source checkout)"
        )
    if str(FIRMWARE_DIR) not in sys.path:
        sys.path.append(str(FIRMWARE_DIR))  # appended: it never shadows an installed module
    from iabfw_host import ptyrig

    return ptyrig


def serve_firmware(
    host: str,
    port: int,
    channels: int,
    limit: str,
    watchdog: str,
    time_constant: str,
    noise: str,
    seed: int,
    key_file: Path | None,
    faults: list[str],
    json_out: bool,
) -> None:
    """``iab rig serve --firmware``: the device path on stdout, then events on stderr."""
    if host != "127.0.0.1" or port != 0:
        raise InputError("--firmware serves on a pty, not on TCP", key="--host/--port")
    ptyrig = firmware_host()
    settings = rig_settings(channels, limit, watchdog, time_constant, noise, seed)
    with config_errors("channels must"):
        cfg = ptyrig.PtyRigConfig(**settings, faults=tuple(ptyrig.parse_fault(f) for f in faults))

    def ready(info: Any) -> None:
        print_json(info.as_record()) if json_out else print(info.path, flush=True)
        sys.stdout.flush()
        _stderr(
            f"reference firmware on {info.path}: {cfg.channels} channels, limit "
            f"{cfg.limit_pa / 1000:g} kPa, watchdog {cfg.watchdog_ms} ms, machine.WDT "
            f"{info.wdt_ms} ms, key {'created' if info.key_created else 'loaded'} "
            f"({info.key_file}), faults: {', '.join(info.faults) or 'none'}"
        )

    with until_signalled() as done:
        try:
            ptyrig.serve(
                cfg,
                key_file,
                on_ready=ready,
                on_event=lambda e: _stderr(ptyrig.format_event(e)),
                stop=done,
            )
        except InputError as exc:
            raise exc.located(key="--key-file") from None
    _stderr("stopped")


_O = typer.Option
UrlA = Annotated[str, typer.Argument(help="pyserial URL: /dev/ttyACM1, /dev/pts/N, socket://...")]
ChannelsO = Annotated[
    int, _O("--channels", min=1, max=32, help="channels to authenticate for (the rig never says)")
]
KeyO = Annotated[Path | None, _O("--key-file", help=KEY_HELP)]
ReadsO = Annotated[int, _O("--reads", min=1, help="READs before the vent (round-trip times)")]
VentO = Annotated[str, _O("--vent-threshold", help="a reading at or below this counts as vented")]
VentTimeO = Annotated[str, _O("--vent-timeout", help="how long to wait for the vent to confirm")]
BaudO = Annotated[int, _O("--baudrate", help="for serial devices")]
JsonO = Annotated[bool, _O("--json", help="the result as JSON")]


def _pa(values: tuple[float, ...]) -> str:
    return " ".join("NAN" if math.isnan(v) else str(round(v)) for v in values)


@rig_app.command("probe")
def probe(
    url: UrlA,
    channels: ChannelsO = 8,
    key_file: KeyO = None,
    reads: ReadsO = 5,
    vent_threshold: VentO = "1 kPa",
    vent_timeout: VentTimeO = "2 s",
    baudrate: BaudO = 115200,
    json_out: JsonO = False,
) -> None:
    """Connect to a rig, authenticate, print its identity, channels, limits and measured
    pressures, then vent it and confirm (for a lab's first bring-up; never sends a SET)."""
    from ..errors import RigError
    from ..rig.keyfile import load_key
    from ..rig.probe import probe_rig

    threshold = _q(vent_threshold, "pressure", "--vent-threshold", allow_zero=True)
    timeout_s = _q(vent_timeout, "time", "--vent-timeout")
    try:
        key = load_key(key_file)
    except InputError as exc:
        raise exc.located(key="--key-file") from None
    try:
        res = probe_rig(
            url,
            key,
            channels,
            reads=reads,
            vent_threshold_pa=threshold,
            vent_timeout_s=timeout_s,
            baudrate=baudrate,
        )
    except RigError as exc:
        raise RuntimeFault(f"probe of {url} failed: {exc}") from None
    if json_out:
        print_json(res.as_record())
        return
    rtt = sorted(res.rtt_ms)[len(res.rtt_ms) // 2]
    print(f"rig: {res.firmware}, boot {res.boot_id}, at {url}")
    print(
        f"channels: {res.channels}; watchdog {res.watchdog_ms} ms; rate limit {res.rate_pa_s} Pa/s"
    )
    print(f"limits (Pa): {_pa(tuple(float(x) for x in res.limits_pa))}")
    print(f"measured (Pa): {_pa(res.measured_pa)}; state {res.state} {res.reason}")
    print(f"round trip: median {rtt:.2f} ms over {len(res.rtt_ms)} READs")
    verdict = "vent confirmed" if res.vent_confirmed else "VENT acknowledged, vent NOT confirmed"
    print(f"vented: {res.vent_state} {res.vent_reason}; {_pa(res.vented_pa)} Pa; {verdict}")
