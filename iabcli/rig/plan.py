"""The frames a run will send: a validated schedule turned into integer-Pa SETs per rig channel,
checked against the layout (and the rig's effective limits once known), with a ramp-in from the
vented state; and the session limits the host asks the rig to enforce. Pure (no I/O)."""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from . import protocol as P

if TYPE_CHECKING:
    from ..layout.loader import LoadedLayout
    from ..layout.schedule import Schedule

MIN_ROW_INTERVAL_S = 0.001


class Phase(enum.StrEnum):
    """Where a planned frame belongs."""

    RAMP_IN = "ramp-in"
    SCHEDULE = "schedule"


@dataclass(frozen=True)
class PlannedFrame:
    """One SET to send: time from playback start (s), integer Pa per rig channel, provenance."""

    t_s: float
    pressures_pa: tuple[int, ...]
    phase: Phase
    row: int | None = None  # 1-based schedule row
    line: int | None = None  # schedule file line
    t_file_s: float | None = None  # the row's t_s in the schedule file

    def where(self) -> str:
        if self.row is None:
            return f"during the ramp-in ({self.t_s:.3f} s into playback)"
        return f"at row {self.row} (line {self.line}, t_s={self.t_file_s:g})"


@dataclass(frozen=True)
class Plan:
    frames: tuple[PlannedFrame, ...]
    channels: int
    channel_ids: tuple[str | None, ...]  # IAB id driven by each rig channel
    ramp_in_s: float
    duration_s: float

    def channel_label(self, ch: int) -> str:
        iid = self.channel_ids[ch]
        return f"IAB {iid!r} (channel {ch})" if iid else f"unused channel {ch}"


def build_plan(
    schedule: Schedule,
    layout: LoadedLayout,
    *,
    channels: int | None = None,
    rig_limits_pa: Sequence[int] | None = None,
    ramp_dt_s: float | None = None,
) -> Plan:
    """The frames a run will send, checked against the layout (and the rig, when known).

    Parameters
    ----------
    schedule
        A :class:`~iabcli.layout.schedule.Schedule` already validated against ``layout``.
    layout
        The loaded layout (valve channels, pressure limits).
    channels, rig_limits_pa
        The session's channel count and the effective limits the rig reported in ACK AUTH;
        ``None`` before the handshake (then the frames are as wide as the highest valve channel
        + 1 and only the layout's limits apply).

    Raises
    ------
    InputError
        Naming the schedule row and column, or the layout's ``iabs[i].valve``.
    """
    L = layout.layout
    file = str(schedule.path) if schedule.path is not None else "schedule"
    valve_of = {iab.id: (i, int(iab.valve)) for i, iab in enumerate(L.iabs)}
    need = max(v for _, v in valve_of.values()) + 1
    if channels is None:
        channels = need
    for iid, (i, v) in valve_of.items():
        if v >= channels:
            key = f"iabs[{i}].valve"
            raise InputError(
                f"IAB {iid!r} uses valve channel {v} but the rig has {channels} channels "
                f"(0..{channels - 1})",
                file=str(layout.path),
                line=layout.line_of(key),
                key=key,
            )
    if channels > P.MAX_CHANNELS:
        raise InputError(
            f"valve channel {channels - 1} beyond the protocol's {P.MAX_CHANNELS} channels",
            file=str(layout.path),
            key="iabs",
        )
    limits = (
        np.full(channels, np.inf)
        if rig_limits_pa is None
        else np.asarray(rig_limits_pa, dtype=float)
    )
    p_min, p_max, rate = (
        float(L.pressure.min_pa),
        float(L.pressure.max_pa),
        float(L.pressure.max_rate_pa_s),
    )
    lo, hi = math.ceil(p_min - 1e-9), math.floor(p_max + 1e-9)
    cols = [valve_of[iid][1] for iid in schedule.ids]
    channel_ids: list[str | None] = [None] * channels
    for iid, ch in zip(schedule.ids, cols, strict=False):
        channel_ids[ch] = iid

    t = np.asarray(schedule.t_s, dtype=float)
    wire = np.zeros((len(t), channels), dtype=np.int64)
    for j, (iid, ch) in enumerate(zip(schedule.ids, cols, strict=False)):
        v = np.rint(schedule.pressures_pa[:, j])
        wire[:, ch] = np.clip(v, lo, hi).astype(np.int64)  # rounding never crosses a limit
        # Rows were clipped to the layout's range, which the schema already keeps within what a
        # frame can carry (pressure.max <= 999 999 Pa); the rig's own limit is what remains.
        bad = np.nonzero(wire[:, ch] > limits[ch])[0]
        if bad.size:
            r = int(bad[0])
            raise InputError(
                f"row {r + 1}: pressure above the rig's limit for channel {ch} (got "
                f"{wire[r, ch] / 1000:.4g} kPa, expected <= {limits[ch] / 1000:.4g} kPa)",
                file=file,
                line=schedule.lines[r],
                key=iid,
            )
    dts = np.diff(t)
    # Compared in whole microseconds (the reader's exact times): rows written 128.003 and
    # 128.004 are 1 ms apart, though their binary floats differ by 0.99999999998 ms.
    t_us = np.asarray(getattr(schedule, "t_us", ()), dtype=np.int64)
    if t_us.shape != t.shape:  # a schedule built in memory: its float times, rounded to 1 us
        t_us = np.round(t * 1e6).astype(np.int64)
    dts_us = np.diff(t_us)
    if dts_us.size and dts_us.min() < round(MIN_ROW_INTERVAL_S * 1e6):
        r = int(np.argmin(dts_us)) + 1
        raise InputError(
            f"row {r + 1}: rows {1000 * dts[r - 1]:.3g} ms apart (expected >= "
            f"{1000 * MIN_ROW_INTERVAL_S:g} ms: the runner cannot pace faster)",
            file=file,
            line=schedule.lines[r],
            key="t_s",
        )

    frames: list[PlannedFrame] = []
    first = wire[0]
    peak = int(first.max())
    ramp_s = 0.0
    if peak > 0:
        # from the vented state (all 0) up to row 1 at no more than the layout's rate
        dt = (
            ramp_dt_s
            if ramp_dt_s is not None
            else float(np.clip(np.median(dts) if dts.size else 0.02, 0.01, 0.05))
        )
        n = max(1, math.ceil(peak / rate / dt - 1e-9))
        for k in range(n):
            frames.append(
                PlannedFrame(
                    k * dt,
                    tuple(int(x) for x in np.rint(first * (k / n)).astype(np.int64)),
                    Phase.RAMP_IN,
                )
            )
        ramp_s = n * dt
    t_rel = t - t[0] + ramp_s
    for r in range(len(t)):
        frames.append(
            PlannedFrame(
                float(t_rel[r]),
                tuple(int(x) for x in wire[r]),
                Phase.SCHEDULE,
                r + 1,
                schedule.lines[r],
                float(t[r]),
            )
        )
    return Plan(tuple(frames), channels, tuple(channel_ids), ramp_s, float(t_rel[-1]))


def session_limits(layout: LoadedLayout, channels: int) -> P.SessionLimits:
    """The limits the host asks the rig to enforce: the layout's maximum pressure on every
    channel (rounded down to whole Pa) and its maximum rate (rounded down to whole Pa/s)."""
    pr = layout.layout.pressure
    lim = max(1, min(P.MAX_PRESSURE_PA, math.floor(float(pr.max_pa) + 1e-9)))
    rate = max(1, min(P.MAX_RATE_PA_S, math.floor(float(pr.max_rate_pa_s) + 1e-9)))
    return P.SessionLimits((lim,) * channels, rate)
