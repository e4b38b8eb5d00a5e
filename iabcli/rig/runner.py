"""Play a pressure schedule on a rig: pre-checks, handshake, paced playback, readback, vent on fault.

:func:`run_schedule` is the ``iab run-schedule`` workflow (files in, a frozen
:class:`RunResult` out); :func:`run_session` plays on an already opened session. Order of a run
(``docs/rig.md``):

1. :func:`build_plan` turns a validated schedule into wire frames (integer Pa per rig channel)
   and refuses, as :class:`~iabcli.errors.InputError`, anything the rig must not be sent: a
   valve the rig lacks, a pressure above the layout's or the rig's limit, rows closer than the
   runner can pace. A ramp-in from the vented state to the first row, at the layout's maximum
   rate, is prepended.
2. The v2 handshake (HELLO / CHALLENGE / AUTH with the shared key) opens a session bound to the
   link, carrying the layout's limits, which the rig then enforces too; the plan is re-checked
   against the effective limits the rig reports, and the runner plays the frames at their times on
   ``time.monotonic`` (sleep to within ``spin_s`` of the deadline, then spin), with a HEARTBEAT
   whenever the link would otherwise be idle for a quarter of the watchdog timeout.
3. Each ACK carries the measured pressures. A channel whose reading leaves the command envelope
   (the band of commands in force during the last ``settle_s``, widened by ``tolerance_pa``) is
   a fault; leaving ``hold_tolerance_pa`` holds the beam.
4. On any fault, Ctrl-C, SIGTERM or SIGHUP, and at the end of the schedule, all channels are vented and
   the vent is confirmed by reading the pressures down; faults then raise
   :class:`~iabcli.errors.RigFault` (exit code 3).
"""

from __future__ import annotations

import contextlib
import enum
import math
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np
import numpy.typing as npt

from ..errors import InputError, RigError, RigFault
from . import protocol as P
from .driver import LogFailed, RigSession
from .hold import BeamHold, BeamState, HoldReason
from .plan import MIN_ROW_INTERVAL_S, Phase, Plan, PlannedFrame, build_plan, session_limits
from .runlog import RunLog

__all__ = [
    "MIN_ROW_INTERVAL_S",
    "DryRun",
    "Outcome",
    "Phase",
    "Plan",
    "PlannedFrame",
    "PreparedRun",
    "RunOptions",
    "RunResult",
    "RunSummary",
    "build_plan",
    "dry_run",
    "prepare_run",
    "run_schedule",
    "run_session",
    "session_limits",
]

if TYPE_CHECKING:
    from ..layout.loader import LoadedLayout
    from ..layout.schedule import Schedule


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


# --------------------------------------------------------------------------------------------


class Outcome(enum.StrEnum):
    """Run outcomes (strings in the log and the JSON summary)."""

    NOT_STARTED = "not started"
    COMPLETED = "completed"
    FAULT = "fault"
    INTERRUPTED = "interrupted"
    REFUSED = "refused"


@dataclass
class _Tally:
    """What a run did so far (mutable; frozen into a :class:`RunSummary` at the end)."""

    outcome: Outcome = Outcome.NOT_STARTED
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
    max_tracking_error_pa: dict[str, float] = field(default_factory=dict)
    max_readback_error_pa: dict[str, float] = field(default_factory=dict)
    vent_acked: bool = False
    vent_confirmed: bool = False
    vent_measured_pa: list[float] | None = None
    duration_s: float = 0.0
    rig: dict[str, Any] | None = None
    holds: int = 0
    internal_errors: list[str] = field(default_factory=list)
    log_error: str | None = None
    unlogged_frames: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class RunSummary:
    """What a run did; also the last record of its log (when the log still works).

    ``unlogged_frames``: frames sent after the run log failed (VENTs only), so that nothing sent
    goes unrecorded: the caller reports them.
    """

    outcome: Outcome
    fault: str | None
    fault_kind: str | None
    exit_code: int
    frames_planned: int
    frames_played: int
    frames_skipped: int
    heartbeats: int
    transmissions: int
    retries: int
    timeouts: int
    crc_errors: int
    naks: int
    stale_replies: int
    jitter_p50_ms: float | None
    jitter_p99_ms: float | None
    jitter_max_ms: float | None
    max_tracking_error_pa: dict[str, float]
    max_readback_error_pa: dict[str, float]
    vent_acked: bool
    vent_confirmed: bool
    vent_measured_pa: list[float] | None
    duration_s: float
    rig: dict[str, Any] | None
    holds: int
    internal_errors: list[str]
    log_error: str | None
    unlogged_frames: list[str]

    @classmethod
    def of(cls, tally: _Tally) -> RunSummary:
        return cls(**{f.name: getattr(tally, f.name) for f in fields(_Tally)})

    def as_record(self) -> dict[str, Any]:
        return asdict(self)

    as_dict = as_record


class _Stop(Exception):
    """A fault detected by the runner itself (readback, rig state, signal)."""

    def __init__(self, kind: str, message: str):
        self.kind = kind
        super().__init__(message)


_STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class _Signals:
    """SIGINT, SIGTERM and SIGHUP (the operator's terminal closing) set a flag that the run
    polls (never an exception mid-I/O): each one ends the run with a vent, like a fault."""

    def __init__(self) -> None:
        self.received: str | None = None
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Signals:
        if threading.current_thread() is threading.main_thread():
            for sig in _STOP_SIGNALS:
                self._old[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, signum: int, _frame: FrameType | None) -> None:
        if self.received is None:  # the first one names the interruption
            self.received = signal.Signals(signum).name

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


FloatArray = npt.NDArray[np.float64]


class _Runner:
    def __init__(
        self,
        session: RigSession,
        key: bytes,
        layout: LoadedLayout,
        schedule: Schedule,
        log: RunLog,
        options: RunOptions,
        hold: BeamHold | None,
        progress: Callable[[dict[str, Any]], None] | None,
        clock: Callable[[], float],
        sleep: Callable[[float], None],
    ):
        self.session = session
        self.key = key
        self.layout = layout
        self.schedule = schedule
        self.log = log
        self.opt = options
        self.hold = hold
        self.progress = progress
        self.clock = clock
        self.sleep = sleep
        self.summary = _Tally()
        self.signals = _Signals()
        self.jitter: list[float] = []
        self.t_run0 = clock()
        self.plan: Plan | None = None
        self.hb_interval = math.inf

    # -- helpers -----------------------------------------------------------------------------

    def _t(self) -> float:
        return self.clock() - self.t_run0

    def _log(self, event: str, **fields: Any) -> None:
        """A run-log record the run depends on: a failing log stops the run (LogFailed)."""
        if self.session.log_failed is not None:
            raise LogFailed(f"run log write failed ({self.session.log_failed})")
        try:
            self.log.write(event, **fields)
        except OSError as exc:
            self.session.log_failed = f"{exc.strerror or exc}"
            raise LogFailed(f"run log write failed ({self.session.log_failed})") from None

    def _log_safe(self, event: str, **fields: Any) -> None:
        if self.session.log_failed is None:
            self._safe(lambda: self.log.write(event, **fields))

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

    def _safe(self, fn: Callable[[], object]) -> None:
        try:
            fn()
        except Exception as exc:  # noqa: BLE001
            if isinstance(exc, OSError) and self.session.log_failed is None:
                self.session.log_failed = f"{exc.strerror or exc}"
            self.summary.internal_errors.append(f"{type(exc).__name__}: {exc}")

    def _hold(self, reason: HoldReason, **fields: Any) -> None:
        if self.hold is not None and self.hold.state != BeamState.HOLD:
            self.summary.holds += 1
            self.hold.hold(self._t(), reason, **fields)

    def _vent_phrase(self) -> str:
        s = self.summary
        if s.vent_confirmed:
            return "all channels vented (vent confirmed)"
        if s.vent_acked:
            return "VENT acknowledged, vent not confirmed"
        if self.session.info is None:
            return "no session was opened, so no SET was sent (the rig stays vented)"
        return (
            "VENT not acknowledged: the rig vents on link loss, or after its "
            f"{self.session.info.watchdog_ms} ms watchdog"
        )

    # -- the run -----------------------------------------------------------------------------

    def run(self) -> RunSummary:
        s = self.summary
        with self.signals:
            self._hold(HoldReason.START)
            try:
                self._handshake()
                self._play()
            except InputError:
                # refused after the handshake (which vents) and before any SET: exit 2
                s.outcome, s.exit_code = Outcome.REFUSED, 2
                self._vent_and_confirm()
                self._safe(self._finish)
                raise
            except (RigError, _Stop, KeyboardInterrupt, Exception) as exc:  # noqa: BLE001 - vent on anything
                self._fault(exc)
            self._hold(HoldReason.END)
            self._vent_and_confirm()
            if not s.vent_confirmed:
                s.outcome, s.fault, s.fault_kind, s.exit_code = (
                    Outcome.FAULT,
                    "vent not confirmed at the end",
                    "vent",
                    3,
                )
                self._safe(self._finish)
                err = RigFault(
                    "schedule played, but the vent at the end was not confirmed "
                    f"(measured {s.vent_measured_pa})"
                )
                err.summary = RunSummary.of(s)  # type: ignore[attr-defined]
                raise err
            s.outcome = Outcome.COMPLETED
            self._safe(self._finish)
            summary = RunSummary.of(s)
            if s.log_error is not None:
                err = RigFault(f"run log write failed ({s.log_error}) after the schedule played")
                err.summary = summary  # type: ignore[attr-defined]
                raise err
            return summary

    def _fault(self, exc: BaseException) -> None:
        s = self.summary
        kind = str(getattr(exc, "kind", "internal"))
        if isinstance(exc, KeyboardInterrupt):
            kind, msg = "signal", "interrupted by SIGINT"
        elif isinstance(exc, (RigError, _Stop)):
            msg = str(exc)
        else:
            msg = f"internal error: {type(exc).__name__}: {exc}"
        s.outcome = Outcome.INTERRUPTED if kind == "signal" else Outcome.FAULT
        s.fault, s.fault_kind = msg, kind
        # nothing on the way to the vent may stop it: log and hold failures are swallowed
        self._log_safe("fault", sync=True, kind=kind, message=msg)
        self._safe(lambda: self._hold(HoldReason.FAULT, detail=kind))
        self._vent_and_confirm()
        s.exit_code = 3
        self._safe(self._finish)
        err = RigFault(f"{msg}; {self._vent_phrase()}")
        err.summary = RunSummary.of(s)  # type: ignore[attr-defined]
        raise err from None

    def _handshake(self) -> None:
        need = build_plan(self.schedule, self.layout, ramp_dt_s=self.opt.ramp_dt_s).channels
        limits = session_limits(self.layout, need)
        info = self.session.authenticate(self.key, limits)
        self.summary.rig = {
            "firmware": info.firmware,
            "boot_id": info.boot_id,
            "watchdog_ms": info.watchdog_ms,
            "channels": info.channels,
            "limits_pa": list(info.limits_pa),
            "rate_pa_s": info.rate_pa_s,
        }
        self._log("handshake", sync=True, version=P.PROTOCOL_VERSION, **self.summary.rig)
        try:
            self.plan = build_plan(
                self.schedule,
                self.layout,
                channels=info.channels,
                rig_limits_pa=info.limits_pa,
                ramp_dt_s=self.opt.ramp_dt_s,
            )
        except InputError:
            # Nothing but the handshake (which vents) has been sent: refuse as bad input, exit 2.
            self._log_safe(
                "fault",
                sync=True,
                kind="input",
                message="schedule refused against the rig's limits",
            )
            raise
        self.summary.frames_planned = len(self.plan.frames)
        self._log(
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
        """Before the first SET: every sensor works and reads vented (the handshake vented the
        rig, but the exhaust takes time, e.g. right after another run)."""
        plan = self.plan
        assert plan is not None
        end = self.clock() + self.opt.vent_confirm_timeout_s
        while True:
            self._check_stop()
            st = self.session.read().status
            assert st is not None
            m = np.asarray(st.measured_pa, dtype=float)
            if np.isnan(m).any():
                ch = int(np.nonzero(np.isnan(m))[0][0])
                raise _Stop(
                    "sensor", f"pressure sensor failed on {plan.channel_label(ch)} before the start"
                )
            if m.max() <= self.opt.vent_confirm_pa:
                self._log("precheck", sync=True, vented=True, measured_pa=list(st.measured_pa))
                return
            if self.clock() >= end:
                ch = int(np.argmax(m))
                raise _Stop(
                    "rig",
                    f"rig not vented before the start: {plan.channel_label(ch)} reads "
                    f"{m[ch] / 1000:.3f} kPa after {self.opt.vent_confirm_timeout_s:g} s",
                )
            self.sleep(0.02)

    def _heartbeat(self) -> None:
        st = self.session.heartbeat().status
        assert st is not None
        self.summary.heartbeats += 1
        if st.state == P.State.VENTED:
            raise _Stop("rig", f"rig reports VENTED ({st.reason}) during the run")

    def _idle_until(self, due: float) -> None:
        """Idle until just before ``due``, keeping the watchdog fed."""
        session, opt = self.session, self.opt
        while True:
            self._check_stop()
            now = self.clock()
            if due - now <= opt.prelog_s:
                return
            if now - session.last_tx_t >= self.hb_interval:
                self._heartbeat()
                continue
            self.sleep(
                max(
                    0.0,
                    min(due - opt.prelog_s - now, session.last_tx_t + self.hb_interval - now, 0.01),
                )
            )

    def _play(self) -> None:
        plan, opt, s, session = self.plan, self.opt, self.summary, self.session
        assert plan is not None
        frames = plan.frames
        n = len(frames)
        channels = plan.channels
        # commands in force: (time sent, vector); starts with the vented state
        history: deque[tuple[float, FloatArray]] = deque([(-math.inf, np.zeros(channels))])
        self.in_force: FloatArray = np.zeros(channels)
        self.max_track: FloatArray = np.zeros(channels)
        self.max_env: FloatArray = np.zeros(channels)
        t0 = self.clock() + opt.start_delay_s
        self.last_progress = -math.inf
        k = 0
        while k < n:
            now = self.clock()
            while k + 1 < n and t0 + frames[k + 1].t_s <= now:
                k += 1
                s.frames_skipped += 1
            fr = frames[k]
            due = t0 + fr.t_s
            self._idle_until(due)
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
            assert ack.status is not None
            now = self.clock()
            while len(history) > 1 and history[1][0] <= now - opt.settle_s:
                history.popleft()
            window = np.array([v for _, v in history])
            cmd = np.asarray(fr.pressures_pa, dtype=float)
            history.append((session.last_sent_t, cmd))
            self._readback(fr, pending.frame.seq, ack.status, window, cmd, late)
            if (
                self.progress is not None
                and now - self.last_progress >= 0.2
                and k + 1 < n
                and t0 + frames[k + 1].t_s - self.clock() > 0.004
            ):
                self.last_progress = now
                self._report(fr, k, n, ack.status, cmd)
            k += 1

    def _readback(
        self,
        fr: PlannedFrame,
        seq: int,
        st: P.Status,
        window: FloatArray,
        cmd: FloatArray,
        late: float,
    ) -> None:
        """Judge the reading in a SET's ACK against the envelope of commands in force."""
        plan, opt = self.plan, self.opt
        assert plan is not None
        meas = np.asarray(st.measured_pa, dtype=float)
        if meas.shape != (plan.channels,):
            raise _Stop("protocol", f"rig reported {meas.size} pressures, expected {plan.channels}")
        failed = np.nonzero(np.isnan(meas))[0]
        if failed.size:
            ch = int(failed[0])
            self._log_safe("readback", seq=seq, ok=False, sensor_failed=[int(c) for c in failed])
            raise _Stop(
                "sensor", f"pressure sensor failed on {plan.channel_label(ch)} {fr.where()}"
            )
        if st.state != P.State.ACTIVE:
            raise _Stop("rig", f"rig reports {st.state} ({st.reason}) after SET seq {seq}")
        lo_env, hi_env = window.min(axis=0), window.max(axis=0)
        err_env = np.maximum(0.0, np.maximum(lo_env - meas, meas - hi_env))
        np.maximum(self.max_track, np.abs(meas - self.in_force), out=self.max_track)
        np.maximum(self.max_env, err_env, out=self.max_env)
        self.in_force = cmd
        worst = int(np.argmax(err_env))
        ok = bool(err_env[worst] <= opt.tolerance_pa)
        self._log(
            "readback",
            seq=seq,
            ok=ok,
            late_s=round(late, 6),
            error_pa=[round(float(e)) for e in err_env],
        )
        self._record_max()
        where = {
            "iab": plan.channel_ids[worst] or "-",
            "channel": worst,
            "error_kpa": float(err_env[worst]) / 1000,
        }
        if not ok:
            self._hold(HoldReason.TOLERANCE, **where)
            raise _Stop(
                "readback",
                f"readback out of tolerance on {plan.channel_label(worst)} "
                f"{fr.where()}: measured {meas[worst] / 1000:.3f} kPa, "
                f"commanded {lo_env[worst] / 1000:.3f}-{hi_env[worst] / 1000:.3f} kPa "
                f"(tolerance {opt.tolerance_pa / 1000:g} kPa)",
            )
        if self.hold is not None:
            if err_env[worst] > opt.hold_tol:
                self._hold(HoldReason.TOLERANCE, **where)
            elif fr.phase == Phase.SCHEDULE and self.hold.held:
                self.hold.resume(self._t())

    def _report(self, fr: PlannedFrame, k: int, n: int, st: P.Status, cmd: FloatArray) -> None:
        plan = self.plan
        assert plan is not None and self.progress is not None
        self.progress(
            {
                "t_s": fr.t_s,
                "total_s": plan.duration_s,
                "phase": fr.phase,
                "frame": k + 1,
                "frames": n,
                "measured_kpa": [float(m) / 1000 for m in st.measured_pa],
                "commanded_kpa": [float(c) / 1000 for c in cmd],
                "channel_ids": plan.channel_ids,
                "retries": self.session.stats.retries,
                "crc_errors": self.session.stats.frame_errors,
                "jitter_max_ms": 1000 * max(self.jitter),
                "held": bool(self.hold and self.hold.held),
            }
        )

    def _record_max(self) -> None:
        plan = self.plan
        assert plan is not None
        ids = plan.channel_ids
        self.summary.max_tracking_error_pa = {
            str(ids[c]): round(float(self.max_track[c]), 1) for c in range(len(ids)) if ids[c]
        }
        self.summary.max_readback_error_pa = {
            str(ids[c]): round(float(self.max_env[c]), 1) for c in range(len(ids)) if ids[c]
        }

    def _vent_and_confirm(self) -> None:
        """VENT, then VENT again (always accepted, carries the pressures) until they read low."""
        s, session, opt = self.summary, self.session, self.opt
        deadline = self.clock() + opt.vent_confirm_timeout_s
        last: list[float] | None = None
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
            assert st is not None
            last = list(st.measured_pa)
            m = np.asarray(st.measured_pa, dtype=float)
            finite = np.isfinite(m)
            low = bool(np.all(m[finite] <= opt.vent_confirm_pa))
            if st.state == P.State.VENTED and low and finite.all():
                s.vent_confirmed = True
                self._log_safe("vent", sync=True, acked=True, confirmed=True, measured_pa=last)
                break
            if st.state == P.State.VENTED and low:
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
        s.log_error = self.session.log_failed
        s.unlogged_frames = list(self.session.unlogged)
        if self.hold is not None:
            self._safe(self.hold.close)
        if s.log_error is None:
            self.log.write("summary", sync=True, **asdict(s))
        s.log_error = self.session.log_failed


def run_session(
    session: RigSession,
    key: bytes,
    layout: LoadedLayout,
    schedule: Schedule,
    *,
    log: RunLog,
    options: RunOptions = RunOptions(),
    hold: BeamHold | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> RunSummary:
    """Authenticate on ``session`` with ``key``, play ``schedule``, vent; return the summary.

    Raises
    ------
    InputError
        If the rig's effective limits refuse the schedule (only the handshake, which vents, was
        sent).
    RigFault
        After venting, on any fault, log failure or signal (``exc.summary``: the
        :class:`RunSummary`).
    """
    runner = _Runner(session, key, layout, schedule, log, options, hold, progress, clock, sleep)
    return runner.run()


# --------------------------------------------------------------------------------------------
# The ``iab run-schedule`` workflow

DEFAULT_SIM_LIMIT_PA = 120_000
LOG_BYTES_PER_FRAME = 1200  # command + ack + readback records, with room to spare
LOG_MIN_FREE_BYTES = 1 << 20


@dataclass(frozen=True)
class PreparedRun:
    """Inputs loaded and checked, the plan built: everything before anything is sent."""

    schedule_path: Path
    layout_path: Path
    layout: LoadedLayout
    schedule: Schedule
    plan: Plan
    rig_url: str | None  # None: an in-process simulated rig
    sim_config: Any  # SimRigConfig of the in-process rig, or None
    note: str


def prepare_run(
    schedule_path: Path,
    layout_path: Path,
    *,
    rig_url: str | None,
    sim_faults: Sequence[Any] = (),
    sim_seed: int = 0,
) -> PreparedRun:
    """Load the layout and schedule, check them, and plan the frames.

    Raises
    ------
    InputError
        Any bad input (file, line, key).
    """
    from ..layout import load_layout
    from ..layout.schedule import read_schedule
    from .simrig import SimRigConfig

    loaded = load_layout(layout_path)
    sched = read_schedule(schedule_path, loaded)
    need = build_plan(sched, loaded).channels
    if rig_url is not None:
        from .transport import check_url

        check_url(rig_url)  # a URL that cannot work is refused before a log exists
        plan = build_plan(sched, loaded)
        return PreparedRun(
            schedule_path,
            layout_path,
            loaded,
            sched,
            plan,
            rig_url,
            None,
            f"rig {rig_url}: the session limits are the layout's; the rig's are checked after AUTH",
        )
    pr = loaded.layout.pressure
    cfg = SimRigConfig(
        channels=max(8, need),
        limit_pa=max(DEFAULT_SIM_LIMIT_PA, math.ceil(float(pr.max_pa))),
        watchdog_ms=500,
        time_constant_s=float(pr.time_constant_s),
        seed=sim_seed,
        faults=tuple(sim_faults),
    )
    plan = build_plan(sched, loaded, channels=need, rig_limits_pa=[cfg.limit_pa] * need)
    note = f"in-process simulated rig ({cfg.channels} channels, limit {cfg.limit_pa / 1000:g} kPa)"
    return PreparedRun(schedule_path, layout_path, loaded, sched, plan, None, cfg, note)


@dataclass(frozen=True)
class DryRun:
    """The frames a run would send (bodies; CRCs and MACs depend on the session's nonces)."""

    note: str
    channels: int
    channel_ids: tuple[str | None, ...]
    ramp_in_s: float
    frames: tuple[tuple[float, str, int | None, str], ...]  # (t_s, phase, row, frame)

    def as_record(self) -> dict[str, Any]:
        return {
            "dry_run": True,
            "note": self.note,
            "channels": self.channels,
            "channel_ids": list(self.channel_ids),
            "ramp_in_s": self.ramp_in_s,
            "frames": [
                {"t_s": t, "phase": ph, "row": r, "frame": f} for t, ph, r, f in self.frames
            ],
        }

    def text(self) -> str:
        out = [
            f"# dry run: nothing sent. {self.note}",
            f"# {self.channels} channels: "
            + ", ".join(f"{c}={i or '-'}" for c, i in enumerate(self.channel_ids)),
            f"# ramp-in from vented: {self.ramp_in_s:g} s; nonces, tag and MACs are fresh in a real "
            "run; HEARTBEATs are added whenever the link would idle for a quarter of the watchdog",
            f"{'t_s':>10}  {'phase':<9} {'row':>5}  frame",
        ]
        for t, ph, r, f in self.frames:
            out.append(f"{t:>10.3f}  {ph:<9} {r if r is not None else '':>5}  {f}")
        return "\n".join(out) + "\n"


def dry_run(prepared: PreparedRun) -> DryRun:
    """What :func:`run_schedule` would send, without connecting to anything."""
    plan = prepared.plan
    lim = session_limits(prepared.layout, plan.channels)
    auth_fields = " ".join(str(x) for x in (lim.channels, *lim.limits_pa, lim.rate_pa_s))
    frames: list[tuple[float, str, int | None, str]] = [
        (0.0, "handshake", None, f"$0 HELLO {P.PROTOCOL_VERSION} <host nonce>*<CRC>"),
        (0.0, "handshake", None, f"$1 AUTH {auth_fields} <tag>*<CRC>"),
    ]
    seq = 2
    for fr in plan.frames:
        body = P.set_pressures(seq, list(fr.pressures_pa)).body().decode()
        frames.append((round(fr.t_s, 6), fr.phase, fr.row, f"${body}*<MAC>"))
        seq += 1
    frames.append((round(plan.duration_s, 6), "vent", None, f"${seq} VENT*<MAC>"))
    return DryRun(prepared.note, plan.channels, plan.channel_ids, plan.ramp_in_s, tuple(frames))


@dataclass(frozen=True)
class RunResult:
    """The outcome of :func:`run_schedule`: the summary and where the log is."""

    summary: RunSummary
    log_path: str

    def as_record(self) -> dict[str, Any]:
        return {**self.summary.as_record(), "log": self.log_path}


def default_log_path(schedule_path: Path) -> Path:
    from datetime import UTC, datetime

    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S%fZ")
    return Path("reports") / "runs" / f"{schedule_path.stem}-{stamp}.jsonl"


@contextlib.contextmanager
def _rig_link(
    prepared: PreparedRun, key_path: Path | None, baudrate: int
) -> Iterator[tuple[Any, bytes]]:
    """(transport, key) to the rig: the given URL with the key file, or an in-process rig."""
    from .keyfile import load_key
    from .transport import LinkError, open_transport

    if prepared.rig_url is not None:
        key = load_key(key_path)
        try:
            transport = open_transport(prepared.rig_url, baudrate=baudrate)
        except LinkError as exc:
            raise LinkError(f"{exc} (nothing was sent)") from None
        try:
            yield transport, key
        finally:
            transport.close()
        return
    from .simrig import serving

    key = os.urandom(32)  # the in-process rig and this host share an ephemeral key
    with serving(prepared.sim_config, key) as server:
        transport = open_transport(server.url)
        try:
            yield transport, key
        finally:
            transport.close()


def run_schedule(
    prepared: PreparedRun,
    *,
    key_path: Path | None = None,
    log_path: Path | None = None,
    options: RunOptions = RunOptions(),
    baudrate: int = 115200,
    beam_hold: TextIO | None = None,
    hold_command: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> RunResult:
    """Play a prepared schedule on its rig with a full log: the ``iab run-schedule`` workflow.

    Before anything is sent: the key is loaded (rig URL given), the log is created, checked for
    free space and its first record fsync'd; failures are :class:`InputError` (exit 2).

    Raises
    ------
    InputError
        Key file, log file or free space (before anything is sent), or the schedule against the
        rig's effective limits (after the handshake only).
    LinkError
        The link cannot be opened (nothing was sent).
    RigFault
        After venting, on any fault (``exc.result``: the :class:`RunResult`).
    """
    from .runlog import open_run_log

    path = log_path if log_path is not None else default_log_path(prepared.schedule_path)
    header = {
        "schedule": str(prepared.schedule_path),
        "layout": str(prepared.layout_path),
        "layout_sha256": prepared.layout.sha256,
        "rig": prepared.rig_url or "in-process simulated rig",
        "protocol": P.PROTOCOL_VERSION,
        "options": asdict(options),
        "rows": len(prepared.schedule.t_s),
        "ids": list(prepared.schedule.ids),
    }
    if prepared.rig_url is not None:
        from .keyfile import load_key

        load_key(key_path)  # refuse a bad key before the log exists
    need = LOG_MIN_FREE_BYTES + LOG_BYTES_PER_FRAME * len(prepared.plan.frames)
    runlog = open_run_log(path, header, min_free_bytes=need)
    try:
        with _rig_link(prepared, key_path, baudrate) as (transport, key):
            session = RigSession(
                transport,
                log=runlog,
                reply_timeout_s=options.reply_timeout_s,
                retries=options.retries,
                max_frame_errors=options.max_frame_errors,
            )
            hold = None
            if beam_hold is not None or hold_command:
                hold = BeamHold(
                    beam_hold,
                    hold_command,
                    on_line=lambda line, f: runlog.write("hold", line=line, **f),
                )
            try:
                summary = run_session(
                    session,
                    key,
                    prepared.layout,
                    prepared.schedule,
                    log=runlog,
                    options=options,
                    hold=hold,
                    progress=progress,
                )
            except RigFault as exc:
                s = getattr(exc, "summary", None)
                if s is not None:
                    exc.result = RunResult(s, str(path))  # type: ignore[attr-defined]
                raise
            return RunResult(summary, str(path))
    finally:
        runlog.close()


@contextlib.contextmanager
def realtime_priority(enabled: bool, warn: Callable[[str], None]) -> Iterator[None]:
    """Best-effort SCHED_FIFO for this process while the block runs."""
    old = None
    if enabled:
        try:
            old = (os.sched_getscheduler(0), os.sched_getparam(0))
            prio = min(10, os.sched_get_priority_max(os.SCHED_FIFO))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        except (AttributeError, OSError) as exc:
            old = None
            warn(
                f"no real-time priority ({getattr(exc, 'strerror', None) or exc}); "
                "continuing at normal priority"
            )
    try:
        yield
    finally:
        if old is not None:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, old[0], old[1])


def progress_text(snap: dict[str, Any]) -> str:
    """One status line for a progress display (from the runner's progress callback)."""
    pairs = [
        f"{i}={m:.1f}" for i, m in zip(snap["channel_ids"], snap["measured_kpa"], strict=False) if i
    ][:8]
    flag = "HOLD " if snap["held"] else ""
    return (
        f"{flag}{snap['phase']} kPa {' '.join(pairs)} | retries {snap['retries']} "
        f"crc {snap['crc_errors']} jitter max {snap['jitter_max_ms']:.2f} ms"
    )


def summary_text(s: RunSummary, log_path: str) -> str:
    """The human summary ``iab run-schedule`` prints."""
    lines = [
        f"run {s.outcome}: {s.frames_played}/{s.frames_planned} frames ({s.frames_skipped} "
        f"skipped, {s.heartbeats} heartbeats) in {s.duration_s:.2f} s; {s.transmissions} "
        f"transmissions, {s.retries} retries, {s.crc_errors} CRC/MAC errors, {s.naks} NAKs"
    ]
    if s.jitter_p99_ms is not None:
        lines.append(
            f"timing jitter: p50 {s.jitter_p50_ms:.3f} ms, p99 {s.jitter_p99_ms:.3f} ms, "
            f"max {s.jitter_max_ms:.3f} ms"
        )
    if s.max_tracking_error_pa:
        lines.append(
            "max tracking error (kPa): "
            + ", ".join(f"{k} {v / 1000:.2f}" for k, v in s.max_tracking_error_pa.items())
        )
    vent = (
        "confirmed"
        if s.vent_confirmed
        else ("acknowledged, not confirmed" if s.vent_acked else "NOT acknowledged")
    )
    lines.append(f"vent {vent}; log: {log_path}")
    return "\n".join(lines) + "\n"
