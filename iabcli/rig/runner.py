"""Play a pressure schedule on a rig: pre-checks, handshake, paced playback, readback, vent on fault.

Order of a run (``docs/rig.md``):

1. :func:`build_plan` turns a validated schedule into wire frames (integer Pa per rig channel)
   and refuses, as :class:`~iabcli.errors.InputError`, anything the rig must not be sent: a
   valve the rig lacks, a pressure above the layout's or the rig's limit, rows closer than the
   runner can pace. A ramp-in from the vented state to the first row, at the layout's maximum
   rate, is prepended.
2. :func:`run_schedule` performs the HELLO handshake (which vents the rig), re-plans against the
   channels and limits the rig reports, and plays the frames at their times on
   ``time.monotonic`` (sleep to within ``spin_s`` of the deadline, then spin), with a HEARTBEAT
   whenever the link would otherwise be idle for a quarter of the watchdog timeout.
3. Each ACK carries the measured pressures. A channel whose reading leaves the command envelope
   (the band of commands in force during the last ``settle_s``, widened by ``tolerance_pa``) is
   a fault; leaving ``hold_tolerance_pa`` holds the beam.
4. On any fault, Ctrl-C or SIGTERM, and at the end of the schedule, all channels are vented and
   the vent is confirmed by reading the pressures down; faults then raise
   :class:`~iabcli.errors.RigFault` (exit code 3).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import InputError, RigFault
from . import protocol as P
from .driver import RigError, RigSession
from .hold import BeamHold
from .runlog import RunLog

MIN_ROW_INTERVAL_S = 0.001


@dataclass(frozen=True)
class RunOptions:
    """How a run is paced and judged (SI units)."""

    tolerance_pa: float = 3000.0  # readback error that faults the run
    hold_tolerance_pa: float | None = (
        None  # readback error that holds the beam (default tolerance / 2)
    )
    settle_s: float = 0.3  # window of commands a reading may lag behind
    reply_timeout_s: float = 0.1
    retries: int = 3
    max_frame_errors: int = 3
    vent_confirm_pa: float = 1000.0  # every channel at or below this -> vent confirmed
    vent_confirm_timeout_s: float = 2.0
    heartbeat_fraction: float = 0.25  # heartbeat after this fraction of the watchdog idle
    spin_s: float = 0.0015  # busy-wait the last part of each wait (pacing precision)
    prelog_s: float = 0.003  # log (fsync) a command this far ahead of its send time
    start_delay_s: float = 0.05
    ramp_dt_s: float | None = None  # ramp-in frame interval (default: the schedule's, 10-50 ms)

    @property
    def hold_tol(self) -> float:
        h = self.hold_tolerance_pa if self.hold_tolerance_pa is not None else self.tolerance_pa / 2
        return min(h, self.tolerance_pa)


@dataclass(frozen=True)
class PlannedFrame:
    """One SET to send: time from playback start (s), integer Pa per rig channel, provenance."""

    t_s: float
    pressures_pa: tuple[int, ...]
    phase: str  # "ramp-in" | "schedule"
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
    schedule,
    layout,
    *,
    channels: int | None = None,
    rig_limits_pa=None,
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
        What the rig reported in HELLO; ``None`` before the handshake (then the frames are as
        wide as the highest valve channel + 1 and only the layout's limits apply).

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
            f"valve channel {channels - 1} beyond protocol v1's {P.MAX_CHANNELS} channels",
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
        bad = np.nonzero(wire[:, ch] > P.MAX_PRESSURE_PA)[0]
        if bad.size:
            r = int(bad[0])
            raise InputError(
                f"row {r + 1}: pressure beyond what protocol v1 carries (got "
                f"{wire[r, ch] / 1000:.4g} kPa)",
                file=file,
                line=schedule.lines[r],
                key=iid,
            )
    dts = np.diff(t)
    if dts.size and dts.min() < MIN_ROW_INTERVAL_S:
        r = int(np.argmin(dts)) + 1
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
                    "ramp-in",
                )
            )
        ramp_s = n * dt
    t_rel = t - t[0] + ramp_s
    for r in range(len(t)):
        frames.append(
            PlannedFrame(
                float(t_rel[r]),
                tuple(int(x) for x in wire[r]),
                "schedule",
                r + 1,
                schedule.lines[r],
                float(t[r]),
            )
        )
    return Plan(tuple(frames), channels, tuple(channel_ids), ramp_s, float(t_rel[-1]))


# --------------------------------------------------------------------------------------------


@dataclass
class RunSummary:
    """What a run did; also the last record of its log."""

    outcome: str = "not started"  # completed | fault | interrupted
    fault: str | None = None
    fault_kind: str | None = None
    exit_code: int = 0
    frames_planned: int = 0
    frames_played: int = 0
    frames_skipped: int = 0  # dropped because a later frame was already due
    heartbeats: int = 0
    transmissions: int = 0
    retries: int = 0
    timeouts: int = 0
    crc_errors: int = 0
    naks: int = 0
    stale_replies: int = 0
    jitter_p50_ms: float | None = None
    jitter_p99_ms: float | None = None
    jitter_max_ms: float | None = None
    max_tracking_error_pa: dict = field(
        default_factory=dict
    )  # |measured - command in force| per IAB
    max_readback_error_pa: dict = field(
        default_factory=dict
    )  # distance outside the envelope per IAB
    vent_acked: bool = False
    vent_confirmed: bool = False
    vent_measured_pa: list | None = None
    duration_s: float = 0.0
    rig: dict | None = None
    holds: int = 0
    internal_errors: list = field(default_factory=list)  # log/hold failures met while venting

    def as_dict(self) -> dict:
        return asdict(self)


class _Stop(Exception):
    """A fault detected by the runner itself (readback, rig state, signal)."""

    def __init__(self, kind: str, message: str):
        self.kind = kind
        super().__init__(message)


class _Signals:
    """SIGINT/SIGTERM set a flag that the playback loop polls (never an exception mid-I/O)."""

    def __init__(self):
        self.received: str | None = None
        self._old: dict = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, signum, _frame):
        self.received = signal.Signals(signum).name

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(np.asarray(values), q)) if values else None


class _Runner:
    def __init__(
        self,
        session: RigSession,
        layout,
        schedule,
        log: RunLog,
        options: RunOptions,
        hold: BeamHold | None,
        progress: Callable[[dict], None] | None,
        clock: Callable[[], float],
        sleep: Callable[[float], None],
    ):
        self.session = session
        self.layout = layout
        self.schedule = schedule
        self.log = log
        self.opt = options
        self.hold = hold
        self.progress = progress
        self.clock = clock
        self.sleep = sleep
        self.summary = RunSummary()
        self.signals = _Signals()
        self.jitter: list[float] = []
        self.t_run0 = clock()
        self.plan: Plan | None = None

    # -- helpers -----------------------------------------------------------------------------

    def _t(self) -> float:
        return self.clock() - self.t_run0

    def _check_stop(self) -> None:
        if self.signals.received:
            raise _Stop("signal", f"interrupted by {self.signals.received}")

    def _wait_until(self, due: float, *, spin: bool) -> None:
        while True:
            now = self.clock()
            rem = due - now
            if rem <= 0:
                return
            if not spin:
                self._check_stop()
            if rem > self.opt.spin_s or not spin:
                self.sleep(min(rem - (self.opt.spin_s if spin else 0.0), 0.01))

    def _safe(self, fn) -> None:
        try:
            fn()
        except Exception as exc:  # noqa: BLE001
            self.summary.internal_errors.append(f"{type(exc).__name__}: {exc}")

    def _hold(self, reason: str, **fields) -> None:
        if self.hold is not None and self.hold.state != "HOLD":
            self.summary.holds += 1
            self.hold.hold(self._t(), reason, **fields)

    # -- the run -----------------------------------------------------------------------------

    def run(self) -> RunSummary:
        s = self.summary
        with self.signals:
            self._hold("start")
            try:
                self._handshake()
                self._play()
            except InputError:
                # refused after HELLO (which vents) and before any SET: vent for certainty, exit 2
                self.summary.outcome, self.summary.exit_code = "refused", 2
                self._vent_and_confirm()
                self._finish()
                raise
            except (RigError, _Stop, KeyboardInterrupt, Exception) as exc:  # noqa: BLE001 - vent on anything
                kind = getattr(exc, "kind", "internal")
                if isinstance(exc, KeyboardInterrupt):
                    kind, msg = "signal", "interrupted by SIGINT"
                elif isinstance(exc, (RigError, _Stop)):
                    msg = str(exc)
                else:
                    msg = f"internal error: {type(exc).__name__}: {exc}"
                s.outcome = "interrupted" if kind == "signal" else "fault"
                s.fault, s.fault_kind = msg, kind
                # nothing on the way to the vent may stop it: log and hold failures are swallowed
                self._safe(lambda: self.log.write("fault", sync=True, kind=kind, message=msg))
                self._safe(lambda: self._hold("fault", detail=kind))
                self._vent_and_confirm()
                s.exit_code = 3
                self._safe(self._finish)
                if s.vent_confirmed:
                    vent = "all channels vented (vent confirmed)"
                elif s.vent_acked:
                    vent = "VENT acknowledged, vent not confirmed"
                else:
                    wd = self.session.info.watchdog_ms if self.session.info else None
                    vent = "VENT not acknowledged: the rig's watchdog vents it" + (
                        f" {wd} ms after the last command it executed" if wd else ""
                    )
                err = RigFault(f"{msg}; {vent}")
                err.summary = s
                raise err from None
            self._hold("end")
            self._vent_and_confirm()
            if not s.vent_confirmed:
                s.outcome, s.fault, s.fault_kind, s.exit_code = (
                    "fault",
                    "vent not confirmed at the end",
                    "vent",
                    3,
                )
                self._finish()
                err = RigFault(
                    "schedule played, but the vent at the end was not confirmed "
                    f"(measured {s.vent_measured_pa})"
                )
                err.summary = s
                raise err
            s.outcome = "completed"
            self._finish()
            return s

    def _handshake(self) -> None:
        info = self.session.hello()
        self.log.write(
            "handshake",
            sync=True,
            version=info.version,
            firmware=info.firmware,
            boot_id=info.boot_id,
            watchdog_ms=info.watchdog_ms,
            channels=info.channels,
            limits_pa=list(info.limits_pa),
        )
        self.summary.rig = {
            "firmware": info.firmware,
            "boot_id": info.boot_id,
            "watchdog_ms": info.watchdog_ms,
            "channels": info.channels,
            "limits_pa": list(info.limits_pa),
        }
        try:
            self.plan = build_plan(
                self.schedule,
                self.layout,
                channels=info.channels,
                rig_limits_pa=info.limits_pa,
                ramp_dt_s=self.opt.ramp_dt_s,
            )
        except InputError:
            # Nothing but HELLO (which vents) has been sent: refuse as bad input, exit 2.
            self.log.write(
                "fault",
                sync=True,
                kind="input",
                message="schedule refused against the rig's limits",
            )
            raise
        self.summary.frames_planned = len(self.plan.frames)
        self.log.write(
            "plan",
            sync=True,
            frames=len(self.plan.frames),
            ramp_in_s=self.plan.ramp_in_s,
            duration_s=self.plan.duration_s,
            channel_ids=list(self.plan.channel_ids),
        )
        self.hb_interval = self.opt.heartbeat_fraction * info.watchdog_ms / 1000.0
        self._await_vented_start()

    def _await_vented_start(self) -> None:
        """Before the first SET: every sensor works and reads vented (HELLO vented the rig, but the
        exhaust takes time, e.g. right after another run). The readback envelope starts at 0."""
        end = self.clock() + self.opt.vent_confirm_timeout_s
        while True:
            self._check_stop()
            st = self.session.read().status
            m = np.asarray(st.measured_pa, dtype=float)
            if np.isnan(m).any():
                ch = int(np.nonzero(np.isnan(m))[0][0])
                raise _Stop(
                    "sensor",
                    f"pressure sensor failed on {self.plan.channel_label(ch)} before the start",
                )
            if m.max() <= self.opt.vent_confirm_pa:
                self.log.write("precheck", sync=True, vented=True, measured_pa=list(st.measured_pa))
                return
            if self.clock() >= end:
                ch = int(np.argmax(m))
                raise _Stop(
                    "rig",
                    f"rig not vented before the start: {self.plan.channel_label(ch)} reads "
                    f"{m[ch] / 1000:.3f} kPa after {self.opt.vent_confirm_timeout_s:g} s",
                )
            self.sleep(0.02)

    def _heartbeat(self) -> None:
        ack = self.session.heartbeat()
        self.summary.heartbeats += 1
        if ack.status.state == P.VENTED:
            raise _Stop("rig", f"rig reports VENTED ({ack.status.reason}) during the run")

    def _play(self) -> None:
        plan, opt, s, session = self.plan, self.opt, self.summary, self.session
        frames = plan.frames
        n = len(frames)
        channels = plan.channels
        # commands in force: (time sent, vector); starts with the vented state
        history: deque[tuple[float, np.ndarray]] = deque([(-math.inf, np.zeros(channels))])
        in_force = np.zeros(channels)
        max_track = np.zeros(channels)
        max_env = np.zeros(channels)
        t0 = self.clock() + opt.start_delay_s
        self.t_play0 = t0
        last_progress = -math.inf
        k = 0
        while k < n:
            now = self.clock()
            while k + 1 < n and t0 + frames[k + 1].t_s <= now:
                k += 1
                s.frames_skipped += 1
            fr = frames[k]
            due = t0 + fr.t_s
            # idle until just before the deadline, keeping the watchdog fed
            while True:
                self._check_stop()
                now = self.clock()
                if due - now <= opt.prelog_s:
                    break
                if now - session.last_tx_t >= self.hb_interval:
                    self._heartbeat()
                    continue
                self.sleep(
                    max(
                        0.0,
                        min(
                            due - opt.prelog_s - now,
                            session.last_tx_t + self.hb_interval - now,
                            0.01,
                        ),
                    )
                )
            pending = session.prepare_set(
                fr.pressures_pa,
                phase=fr.phase,
                row=fr.row,
                line=fr.line,
                t_plan_s=round(fr.t_s, 6),
                due_mono=round(due, 6),
            )
            self._wait_until(due, spin=True)
            ack = session.complete(pending)
            late = session.last_sent_t - due
            self.jitter.append(late)
            s.frames_played += 1
            st = ack.status
            cmd = np.asarray(fr.pressures_pa, dtype=float)
            # readback: the reading was taken as this SET arrived, under the commands before it
            meas = np.asarray(st.measured_pa, dtype=float)
            if meas.shape != (channels,):
                raise _Stop("protocol", f"rig reported {meas.size} pressures, expected {channels}")
            now = self.clock()
            while len(history) > 1 and history[1][0] <= now - opt.settle_s:
                history.popleft()
            window = np.array([v for _, v in history])
            lo_env, hi_env = window.min(axis=0), window.max(axis=0)
            history.append((session.last_sent_t, cmd))
            if st.state != P.ACTIVE:
                raise _Stop(
                    "rig", f"rig reports {st.state} ({st.reason}) after SET seq {pending.frame.seq}"
                )
            failed = np.nonzero(np.isnan(meas))[0]
            if failed.size:
                ch = int(failed[0])
                self.log.write(
                    "readback",
                    seq=pending.frame.seq,
                    ok=False,
                    sensor_failed=[int(c) for c in failed],
                )
                raise _Stop(
                    "sensor", f"pressure sensor failed on {plan.channel_label(ch)} {fr.where()}"
                )
            err_env = np.maximum(0.0, np.maximum(lo_env - meas, meas - hi_env))
            track = np.abs(meas - in_force)
            np.maximum(max_track, track, out=max_track)
            np.maximum(max_env, err_env, out=max_env)
            in_force = cmd
            worst = int(np.argmax(err_env))
            ok = bool(err_env[worst] <= opt.tolerance_pa)
            self.log.write(
                "readback",
                seq=pending.frame.seq,
                ok=ok,
                late_s=round(late, 6),
                error_pa=[round(float(e)) for e in err_env],
            )
            self._record_max(max_track, max_env)
            if not ok:
                self._hold(
                    "tolerance",
                    iab=plan.channel_ids[worst] or "-",
                    channel=worst,
                    error_kpa=float(err_env[worst]) / 1000,
                )
                raise _Stop(
                    "readback",
                    f"readback out of tolerance on {plan.channel_label(worst)} "
                    f"{fr.where()}: measured {meas[worst] / 1000:.3f} kPa, "
                    f"commanded {lo_env[worst] / 1000:.3f}-{hi_env[worst] / 1000:.3f} kPa "
                    f"(tolerance {opt.tolerance_pa / 1000:g} kPa)",
                )
            if self.hold is not None:
                if err_env[worst] > opt.hold_tol:
                    self._hold(
                        "tolerance",
                        iab=plan.channel_ids[worst] or "-",
                        channel=worst,
                        error_kpa=float(err_env[worst]) / 1000,
                    )
                elif fr.phase == "schedule" and self.hold.held:
                    self.hold.resume(self._t())
            if (
                self.progress is not None
                and now - last_progress >= 0.2
                and k + 1 < n
                and t0 + frames[k + 1].t_s - self.clock() > 0.004
            ):
                last_progress = now
                self.progress(
                    {
                        "t_s": fr.t_s,
                        "total_s": plan.duration_s,
                        "phase": fr.phase,
                        "frame": k + 1,
                        "frames": n,
                        "measured_kpa": [float(m) / 1000 for m in meas],
                        "commanded_kpa": [float(c) / 1000 for c in cmd],
                        "channel_ids": plan.channel_ids,
                        "retries": session.stats.retries,
                        "crc_errors": session.stats.frame_errors,
                        "jitter_max_ms": 1000 * max(self.jitter),
                        "held": bool(self.hold and self.hold.held),
                    }
                )
            k += 1

    def _record_max(self, max_track, max_env) -> None:
        ids = self.plan.channel_ids
        self.summary.max_tracking_error_pa = {
            (ids[c] or f"ch{c}"): round(float(max_track[c]), 1) for c in range(len(ids)) if ids[c]
        }
        self.summary.max_readback_error_pa = {
            (ids[c] or f"ch{c}"): round(float(max_env[c]), 1) for c in range(len(ids)) if ids[c]
        }

    def _log_safe(self, event: str, **fields) -> None:
        self._safe(lambda: self.log.write(event, **fields))

    def _vent_and_confirm(self) -> None:
        """VENT, then VENT again (always accepted, carries the pressures) until they read low."""
        s, session, opt = self.summary, self.session, self.opt
        deadline = self.clock() + opt.vent_confirm_timeout_s
        last = None
        while True:
            try:
                ack = session.vent()
            except Exception as exc:  # noqa: BLE001 - whatever failed, report it and stop trying
                self._log_safe(
                    "vent", sync=True, acked=s.vent_acked, confirmed=False, error=str(exc)
                )
                break
            s.vent_acked = True
            st = ack.status
            last = list(st.measured_pa)
            m = np.asarray(st.measured_pa, dtype=float)
            finite = np.isfinite(m)
            low = bool(np.all(m[finite] <= opt.vent_confirm_pa))
            if st.state == P.VENTED and low and finite.all():
                s.vent_confirmed = True
                self._log_safe("vent", sync=True, acked=True, confirmed=True, measured_pa=last)
                break
            if st.state == P.VENTED and low:
                # the working sensors read vented; a failed one can never confirm its channel
                self._log_safe(
                    "vent",
                    sync=True,
                    acked=True,
                    confirmed=False,
                    measured_pa=last,
                    unverifiable_channels=[int(c) for c in np.nonzero(~finite)[0]],
                    error="vented, but a failed sensor cannot confirm its channel",
                )
                break
            if self.clock() >= deadline:
                why = (
                    "a sensor reads NAN"
                    if not np.all(np.isfinite(m))
                    else f"pressures still above {opt.vent_confirm_pa:g} Pa"
                )
                self._log_safe(
                    "vent",
                    sync=True,
                    acked=True,
                    confirmed=False,
                    measured_pa=last,
                    error=f"not confirmed within {opt.vent_confirm_timeout_s:g} s: {why}",
                )
                break
            self.sleep(0.02)
        s.vent_measured_pa = last

    def _finish(self) -> None:
        s, st = self.summary, self.session.stats
        s.transmissions, s.retries, s.timeouts = st.transmissions, st.retries, st.timeouts
        s.crc_errors, s.naks, s.stale_replies = st.frame_errors, st.naks, st.stale_replies
        j = [1000 * x for x in self.jitter]
        s.jitter_p50_ms = None if not j else round(_percentile(j, 50), 4)
        s.jitter_p99_ms = None if not j else round(_percentile(j, 99), 4)
        s.jitter_max_ms = None if not j else round(max(j), 4)
        s.duration_s = round(self._t(), 4)
        self.log.write("summary", sync=True, **s.as_dict())
        if self.hold is not None:
            self.hold.close()


def run_schedule(
    session: RigSession,
    layout,
    schedule,
    *,
    log: RunLog,
    options: RunOptions = RunOptions(),
    hold: BeamHold | None = None,
    progress: Callable[[dict], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> RunSummary:
    """Handshake, play ``schedule`` on the rig behind ``session``, vent; return the summary.

    Raises
    ------
    InputError
        If the rig's channels or limits refuse the schedule (only HELLO, which vents, was sent).
    RigFault
        After venting, on any fault or signal (``exc.summary`` holds the :class:`RunSummary`).
    """
    return _Runner(session, layout, schedule, log, options, hold, progress, clock, sleep).run()
