"""``iab rig probe``: authenticate to a rig, report what it is and what it reads, then vent it.

For a lab's first bring-up of a controller (``docs/firmware.md``): it proves the link, the key and
mutual authentication, shows the rig's identity, its own per-channel limits and rate limit (the
probe asks for the widest session limits the protocol carries, so the effective limits the rig
answers are its own), a few readings with their round-trip times, and ends with a confirmed vent.
It never sends a SET.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass
from typing import Any

from . import protocol as P
from .driver import ProtocolViolation, open_session
from .transport import open_transport

PROBE_LIMIT_PA = P.MAX_PRESSURE_PA  # the widest a session can ask: the rig's own limits answer
PROBE_RATE_PA_S = P.MAX_RATE_PA_S


@dataclass(frozen=True)
class ProbeResult:
    """What a probe found. Pressures in Pa (``nan``: failed sensor), times in ms."""

    url: str
    firmware: str
    boot_id: str
    watchdog_ms: int
    limits_pa: tuple[int, ...]
    rate_pa_s: int
    state: str
    reason: str
    measured_pa: tuple[float, ...]
    rtt_ms: tuple[float, ...]
    vent_state: str
    vent_reason: str
    vented_pa: tuple[float, ...]
    vent_confirmed: bool

    @property
    def channels(self) -> int:
        return len(self.limits_pa)

    def as_record(self) -> dict[str, Any]:
        def nan_none(xs: tuple[float, ...]) -> list[float | None]:
            return [None if math.isnan(x) else x for x in xs]

        return {
            "url": self.url,
            "firmware": self.firmware,
            "boot_id": self.boot_id,
            "watchdog_ms": self.watchdog_ms,
            "channels": self.channels,
            "limits_pa": list(self.limits_pa),
            "rate_pa_s": self.rate_pa_s,
            "state": self.state,
            "reason": self.reason,
            "measured_pa": nan_none(self.measured_pa),
            "rtt_ms": list(self.rtt_ms),
            "rtt_median_ms": statistics.median(self.rtt_ms) if self.rtt_ms else None,
            "vent_state": self.vent_state,
            "vent_reason": self.vent_reason,
            "vented_pa": nan_none(self.vented_pa),
            "vent_confirmed": self.vent_confirmed,
        }


def probe_rig(
    url: str,
    key: bytes,
    channels: int,
    *,
    reads: int = 5,
    vent_threshold_pa: float = 1000.0,
    vent_timeout_s: float = 2.0,
    baudrate: int = 115200,
    reply_timeout_s: float = 0.1,
) -> ProbeResult:
    """Probe the rig at ``url`` with ``channels`` channels (see the module docstring).

    Raises
    ------
    iabcli.errors.RigError
        The link cannot be opened (``LinkError``), the rig does not authenticate
        (``HandshakeFailed``: wrong key, fewer channels, not a v2 rig; ``RigBusy``: another host) or a
        reply is missing or malformed.
    """
    limits = P.SessionLimits((PROBE_LIMIT_PA,) * channels, PROBE_RATE_PA_S)
    transport = open_transport(url, baudrate=baudrate)
    try:
        session = open_session(transport, key, limits, reply_timeout_s=reply_timeout_s)
        info = session.info
        assert info is not None  # set by a successful handshake
        rtts = []
        status = _status(session.read())
        for _ in range(max(1, reads)):
            t = time.perf_counter()
            status = _status(session.read())
            rtts.append(round(1000 * (time.perf_counter() - t), 3))
        after = _status(session.vent())
        end = time.monotonic() + vent_timeout_s
        while not _vented(after.measured_pa, vent_threshold_pa) and time.monotonic() < end:
            time.sleep(0.02)
            after = _status(session.vent())
        return ProbeResult(
            url=url,
            firmware=info.firmware,
            boot_id=info.boot_id,
            watchdog_ms=info.watchdog_ms,
            limits_pa=tuple(info.limits_pa),
            rate_pa_s=info.rate_pa_s,
            state=str(status.state),
            reason=str(status.reason),
            measured_pa=tuple(status.measured_pa),
            rtt_ms=tuple(rtts),
            vent_state=str(after.state),
            vent_reason=str(after.reason),
            vented_pa=tuple(after.measured_pa),
            vent_confirmed=_vented(after.measured_pa, vent_threshold_pa),
        )
    finally:
        transport.close()  # a pty, TCP or USB CDC rig vents on the close (LINK); a UART by watchdog


def _status(ack: P.Ack) -> P.Status:
    if ack.status is None:
        raise ProtocolViolation(f"{ack.verb} acknowledged without a status block")
    return ack.status


def _vented(measured: tuple[float, ...], threshold: float) -> bool:
    return all(not math.isnan(m) and m <= threshold for m in measured)
