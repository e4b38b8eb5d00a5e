"""``iab rig serve`` (a simulated valve rig) and ``iab run-schedule`` (push a schedule to a rig)."""

from __future__ import annotations

import contextlib
import math
import sys
import threading
from datetime import UTC, datetime
from pathlib import Path

import typer

from ..errors import InputError, RigFault, RuntimeFault
from ._app import app, option_quantity, print_json

rig_app = typer.Typer(
    help="The valve rig: a simulated rig speaking protocol v1 (docs/rig-protocol.md).",
    no_args_is_help=True,
)
app.add_typer(rig_app, name="rig")

DEFAULT_SIM_LIMIT_PA = 120_000


def _sim_config(channels, limit_pa, watchdog_s, time_constant_s, noise_pa, seed, faults):
    from ..rig.simrig import SimRigConfig, parse_fault

    parsed = []
    for text in faults or []:
        try:
            parsed.append(parse_fault(text))
        except ValueError as exc:
            raise InputError(str(exc), key="--fault") from None
    try:
        return SimRigConfig(
            channels=channels,
            limit_pa=int(limit_pa),
            watchdog_ms=round(watchdog_s * 1000),
            time_constant_s=time_constant_s,
            noise_pa=noise_pa,
            seed=seed,
            faults=tuple(parsed),
        )
    except ValueError as exc:
        raise InputError(
            str(exc), key="--channels" if "channel" in str(exc) else "--fault"
        ) from None


def _positive(value: float | None, option: str, what: str) -> float:
    if value is None or not (math.isfinite(value) and value > 0):
        raise InputError(f"expected {what} > 0 (got {value})", key=option)
    return value


@rig_app.command("serve")
def serve(
    host: str = typer.Option(
        "127.0.0.1", "--host", help="address to bind (loopback unless told otherwise)"
    ),
    port: int = typer.Option(0, "--port", help="TCP port (0: any free port)"),
    channels: int = typer.Option(8, "--channels", help="number of valve channels"),
    limit: str = typer.Option(
        "120 kPa", "--limit", help="per-channel pressure limit (relief valve setting)"
    ),
    watchdog: str = typer.Option(
        "500 ms", "--watchdog", help="vent all channels after this long without a valid command"
    ),
    time_constant: str = typer.Option("50 ms", "--time-constant", help="first-order regulator lag"),
    noise: str = typer.Option("20 Pa", "--noise", help="sensor noise (standard deviation)"),
    seed: int = typer.Option(0, "--seed", help="seed of the sensor noise"),
    fault: list[str] = typer.Option(
        [],
        "--fault",
        help="inject a fault: drop:N, crc:N[:COUNT], stall:N[:SECONDS], "
        "stuck:N[:CHANNEL], sensor:N[:CHANNEL], reboot:N (N: the N-th valid frame)",
    ),
    json_out: bool = typer.Option(False, "--json", help="print the URL as JSON"),
) -> None:
    """Serve a simulated valve rig on TCP. Prints its URL (socket://HOST:PORT) on stdout, then
    logs connections, vents and faults on stderr until Ctrl-C or SIGTERM."""
    import signal

    from ..rig.simrig import RigServer, SimRig

    limit_pa = _positive(
        option_quantity(limit, "pressure", "--limit"), "--limit", "a pressure limit"
    )
    watchdog_s = _positive(
        option_quantity(watchdog, "time", "--watchdog"), "--watchdog", "a timeout"
    )
    tau = _positive(
        option_quantity(time_constant, "time", "--time-constant"),
        "--time-constant",
        "a time constant",
    )
    noise_pa = option_quantity(noise, "pressure", "--noise")
    if noise_pa < 0:
        raise InputError(f"expected a noise >= 0 (got {noise_pa:g} Pa)", key="--noise")
    if not (0 <= port <= 65535):
        raise InputError(f"expected a port in 0..65535 (got {port})", key="--port")
    cfg = _sim_config(channels, round(limit_pa), watchdog_s, tau, noise_pa, seed, fault)
    rig = SimRig(cfg)

    def event(msg: str) -> None:
        stamp = datetime.now(UTC).strftime("%H:%M:%S.%f")[:-3]
        print(f"[{stamp}] {msg}", file=sys.stderr, flush=True)

    try:
        server = RigServer(rig, host, port, on_event=event)
    except OSError as exc:
        raise InputError(f"cannot listen on {host}:{port} ({exc.strerror})", key="--port") from None
    if json_out:
        print_json(
            {
                "url": server.url,
                "channels": cfg.channels,
                "limit_pa": cfg.limit_pa,
                "watchdog_ms": cfg.watchdog_ms,
                "faults": [f.describe() for f in cfg.faults],
            }
        )
    else:
        print(server.url, flush=True)
    sys.stdout.flush()
    if host not in ("127.0.0.1", "::1", "localhost"):
        event(
            f"WARNING: listening on {host}, not loopback: anyone who can reach it can drive the rig"
        )
    event(
        f"simulated rig: {cfg.channels} channels, limit {cfg.limit_pa / 1000:g} kPa, watchdog "
        f"{cfg.watchdog_ms} ms, faults: {', '.join(f.describe() for f in cfg.faults) or 'none'}"
    )
    done = threading.Event()
    old = {s: signal.signal(s, lambda *_: done.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    server.start()
    try:
        while not done.wait(0.2):
            pass
    finally:
        server.stop()
        for s, h in old.items():
            signal.signal(s, h)
        event("stopped")


def _default_log(schedule: Path) -> Path:
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S%fZ")
    return Path("reports") / "runs" / f"{schedule.stem}-{stamp}.jsonl"


def _dry_run(plan, json_out: bool, note: str) -> None:
    from ..rig import protocol as P

    frames = [
        {
            "t_s": 0.0,
            "phase": "handshake",
            "row": None,
            "frame": P.encode(P.hello(0, "0")).decode().strip(),
        }
    ]
    seq = 0
    for fr in plan.frames:
        seq = P.next_seq(seq)
        frames.append(
            {
                "t_s": round(fr.t_s, 6),
                "phase": fr.phase,
                "row": fr.row,
                "frame": P.encode(P.set_pressures(seq, list(fr.pressures_pa))).decode().strip(),
            }
        )
    seq = P.next_seq(seq)
    frames.append(
        {
            "t_s": round(plan.duration_s, 6),
            "phase": "vent",
            "row": None,
            "frame": P.encode(P.vent(seq)).decode().strip(),
        }
    )
    if json_out:
        print_json(
            {
                "dry_run": True,
                "note": note,
                "channels": plan.channels,
                "channel_ids": list(plan.channel_ids),
                "ramp_in_s": plan.ramp_in_s,
                "frames": frames,
            }
        )
        return
    out = [
        f"# dry run: nothing sent. {note}",
        f"# {plan.channels} channels: "
        + ", ".join(f"{c}={i or '-'}" for c, i in enumerate(plan.channel_ids)),
        f"# ramp-in from vented: {plan.ramp_in_s:g} s; HELLO nonce is random in a real run; "
        "HEARTBEATs are added whenever the link would idle for a quarter of the rig's watchdog",
        f"{'t_s':>10}  {'phase':<9} {'row':>5}  frame",
    ]
    for f in frames:
        out.append(
            f"{f['t_s']:>10.3f}  {f['phase']:<9} {f['row'] if f['row'] is not None else '':>5}  {f['frame']}"
        )
    sys.stdout.write("\n".join(out) + "\n")


class _ProgressDisplay:
    """rich progress on stderr: time, bar, pressures, status."""

    def __init__(self, total_s: float, enabled: bool, console=None):
        self.progress = None
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.progress = Progress(
            TextColumn("{task.fields[t]}"),
            BarColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.fields[status]}"),
            console=console or Console(stderr=True),
            auto_refresh=False,
            transient=False,
        )
        self.task = self.progress.add_task(
            "run", total=max(total_s, 1e-9), t="", status="handshake"
        )
        self.progress.start()

    def __call__(self, snap: dict) -> None:
        if self.progress is None:
            return
        pairs = [
            f"{i}={m:.1f}"
            for i, m in zip(snap["channel_ids"], snap["measured_kpa"], strict=False)
            if i
        ][:8]
        flag = "HOLD " if snap["held"] else ""
        status = (
            f"{flag}{snap['phase']} kPa {' '.join(pairs)} | retries {snap['retries']} crc {snap['crc_errors']} "
            f"jitter max {snap['jitter_max_ms']:.2f} ms"
        )
        self.progress.update(
            self.task,
            completed=snap["t_s"],
            t=f"{snap['t_s']:7.2f}/{snap['total_s']:.2f} s",
            status=status,
        )
        self.progress.refresh()

    def stop(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def _enter_realtime():
    """Best effort SCHED_FIFO for this process; returns what to restore, or None."""
    import os

    try:
        old = (os.sched_getscheduler(0), os.sched_getparam(0))
        prio = min(10, os.sched_get_priority_max(os.SCHED_FIFO))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        return old
    except (AttributeError, OSError) as exc:
        print(
            f"iab: --realtime: no real-time priority ({getattr(exc, 'strerror', None) or exc}); "
            "continuing at normal priority",
            file=sys.stderr,
        )
        return None


def _leave_realtime(old) -> None:
    import os

    with contextlib.suppress(OSError):
        os.sched_setscheduler(0, old[0], old[1])


def _print_summary(s, log_path) -> None:
    lines = [
        f"run {s.outcome}: {s.frames_played}/{s.frames_planned} frames ({s.frames_skipped} skipped, "
        f"{s.heartbeats} heartbeats) in {s.duration_s:.2f} s; {s.transmissions} transmissions, "
        f"{s.retries} retries, {s.crc_errors} CRC errors, {s.naks} NAKs"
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
    sys.stdout.write("\n".join(lines) + "\n")


@app.command("run-schedule")
def run_schedule_cmd(
    schedule: Path = typer.Argument(
        ..., help="schedule CSV (# layout: NAME sha256:HASH, t_s, one kPa column per IAB)"
    ),
    layout: Path = typer.Option(..., "--layout", help="the layout the schedule was made for"),
    rig: str | None = typer.Option(
        None,
        "--rig",
        help="pyserial URL: /dev/ttyUSB0, socket://127.0.0.1:PORT, "
        "loop:// (default: an in-process simulated rig)",
    ),
    log: Path | None = typer.Option(
        None,
        "--log",
        help="run log JSONL (must not exist; default reports/runs/<schedule>-<UTC time>.jsonl)",
    ),
    dry_run: bool = typer.Option(
        False, "--dry-run", help="check everything, print the frames, send nothing"
    ),
    json_out: bool = typer.Option(
        False, "--json", help="summary as JSON on stdout (no progress display)"
    ),
    tolerance: str = typer.Option(
        "3 kPa", "--tolerance", help="readback error that faults the run"
    ),
    hold_tolerance: str | None = typer.Option(
        None, "--hold-tolerance", help="readback error that holds the beam (default tolerance/2)"
    ),
    settle: str = typer.Option("0.3 s", "--settle", help="how far a reading may lag the commands"),
    reply_timeout: str = typer.Option("100 ms", "--reply-timeout", help="wait for each reply"),
    retries: int = typer.Option(
        3, "--retries", help="retransmissions (same sequence number) after a timeout"
    ),
    max_crc_errors: int = typer.Option(
        3, "--max-crc-errors", help="invalid frames tolerated before faulting"
    ),
    beam_hold: bool = typer.Option(
        False, "--beam-hold", help="print IAB-BEAM HOLD/RESUME lines on stdout"
    ),
    hold_command: str | None = typer.Option(
        None, "--hold-command", help="command to run at every HOLD/RESUME (env IAB_BEAM_STATE, ...)"
    ),
    baudrate: int = typer.Option(115200, "--baudrate", help="for serial devices"),
    sim_fault: list[str] = typer.Option(
        [], "--sim-fault", help="fault for the in-process simulated rig (as rig serve --fault)"
    ),
    sim_seed: int = typer.Option(
        0, "--sim-seed", help="noise seed of the in-process simulated rig"
    ),
    vent_threshold: str = typer.Option(
        "1 kPa", "--vent-threshold", help="a channel reading at or below this counts as vented"
    ),
    realtime: bool = typer.Option(
        False,
        "--realtime",
        help="run at real-time (SCHED_FIFO) priority if "
        "permitted: steadier pacing on a loaded machine",
    ),
) -> None:
    """Push a pressure schedule to the valve rig, safely, with a full log.

    Everything is checked before a frame is sent (hash, channels, limits, ramps, time); on any
    fault, Ctrl-C or SIGTERM all channels are vented and the exit code is 3.
    """
    from ..layout import load_layout
    from ..layout.schedule import read_schedule
    from ..rig.runner import RunOptions, build_plan

    if json_out and beam_hold:
        raise InputError(
            "--beam-hold prints on stdout, which --json reserves for the summary "
            "(use --hold-command, or drop --json)",
            key="--beam-hold",
        )
    tol = _positive(
        option_quantity(tolerance, "pressure", "--tolerance"), "--tolerance", "a tolerance"
    )
    hold_tol = option_quantity(hold_tolerance, "pressure", "--hold-tolerance")
    if hold_tol is not None:
        _positive(hold_tol, "--hold-tolerance", "a tolerance")
    settle_s = option_quantity(settle, "time", "--settle")
    if settle_s < 0:
        raise InputError(f"expected a time >= 0 (got {settle_s:g} s)", key="--settle")
    timeout_s = _positive(
        option_quantity(reply_timeout, "time", "--reply-timeout"), "--reply-timeout", "a timeout"
    )
    if retries < 0:
        raise InputError(f"expected retries >= 0 (got {retries})", key="--retries")
    if max_crc_errors < 0:
        raise InputError(f"expected >= 0 (got {max_crc_errors})", key="--max-crc-errors")
    if rig is not None and sim_fault:
        raise InputError(
            "--sim-fault applies to the in-process simulated rig only (drop --rig)",
            key="--sim-fault",
        )

    loaded = load_layout(layout)
    sched = read_schedule(schedule, loaded)
    L = loaded.layout
    need = max(int(i.valve) for i in L.iabs) + 1
    sim_cfg = None
    if rig is None:
        sim_cfg = _sim_config(
            max(8, need),
            max(DEFAULT_SIM_LIMIT_PA, math.ceil(L.pressure.max_pa)),
            0.5,
            float(L.pressure.time_constant_s),
            20.0,
            sim_seed,
            sim_fault,
        )
        plan = build_plan(
            sched,
            loaded,
            channels=sim_cfg.channels,
            rig_limits_pa=[sim_cfg.limit_pa] * sim_cfg.channels,
        )
        note = f"in-process simulated rig ({sim_cfg.channels} channels, limit {sim_cfg.limit_pa / 1000:g} kPa)"
    else:
        plan = build_plan(sched, loaded)
        note = f"rig {rig}: its channels and limits are checked after the handshake"
    vent_pa = _positive(
        option_quantity(vent_threshold, "pressure", "--vent-threshold"),
        "--vent-threshold",
        "a pressure",
    )
    options = RunOptions(
        tolerance_pa=tol,
        hold_tolerance_pa=hold_tol,
        settle_s=settle_s,
        reply_timeout_s=timeout_s,
        retries=retries,
        max_frame_errors=max_crc_errors,
        vent_confirm_pa=vent_pa,
    )
    if dry_run:
        _dry_run(plan, json_out, note)
        return

    from ..rig.driver import RigSession
    from ..rig.hold import BeamHold
    from ..rig.runlog import RunLog
    from ..rig.runner import run_schedule
    from ..rig.transport import LinkError, open_transport

    log_path = log if log is not None else _default_log(schedule)
    runlog = RunLog(log_path)
    server = None
    try:
        runlog.write(
            "start",
            sync=True,
            schedule=str(schedule),
            layout=str(layout),
            layout_sha256=loaded.sha256,
            rig=rig or "in-process simulated rig",
            options=options.__dict__,
            rows=len(sched.t_s),
            ids=list(sched.ids),
        )
        if sim_cfg is not None:
            from ..rig.simrig import RigServer, SimRig

            server = RigServer(SimRig(sim_cfg)).start()
            url = server.url
        else:
            url = rig
        try:
            transport = open_transport(url, baudrate=baudrate)
        except LinkError as exc:
            runlog.write("link_error", sync=True, error=str(exc))
            raise RuntimeFault(f"{exc} (nothing was sent)") from None
        session = RigSession(
            transport,
            log=runlog,
            reply_timeout_s=timeout_s,
            retries=retries,
            max_frame_errors=max_crc_errors,
        )
        hold = None
        if beam_hold or hold_command:
            hold = BeamHold(
                sys.stdout if beam_hold else None,
                hold_command,
                on_line=lambda line, f: runlog.write("hold", line=line, **f),
            )
        display = _ProgressDisplay(plan.duration_s, enabled=sys.stderr.isatty() and not json_out)
        old_policy = _enter_realtime() if realtime else None
        try:
            summary = run_schedule(
                session, loaded, sched, log=runlog, options=options, hold=hold, progress=display
            )
        except RigFault as exc:
            display.stop()
            s = getattr(exc, "summary", None)
            if s is not None:
                if json_out:
                    print_json({**s.as_dict(), "log": str(log_path)})
                else:
                    _print_summary(s, log_path)
            raise
        finally:
            display.stop()
            session.close()
            if old_policy is not None:
                _leave_realtime(old_policy)
        if json_out:
            print_json({**summary.as_dict(), "log": str(log_path)})
        else:
            _print_summary(summary, log_path)
    finally:
        runlog.close()
        if server is not None:
            server.stop()
