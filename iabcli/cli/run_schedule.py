"""``iab run-schedule``: push a pressure schedule to the valve rig (protocol v2).

A thin shell over :func:`iabcli.rig.runner.prepare_run` / :func:`~iabcli.rig.runner.run_schedule`:
options are parsed here and named in errors.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import typer

from ..errors import InputError, RigFault
from ._app import app, print_json
from .rig import KEY_HELP, _faults, _q, _stderr


@app.command("run-schedule")
def run_schedule_cmd(
    schedule: Path = typer.Argument(
        ..., help="schedule CSV (# layout: NAME sha256:HASH, t_s, one kPa column per IAB)"
    ),
    layout: Path = typer.Option(..., "--layout", help="the layout the schedule was made for"),
    rig: str | None = typer.Option(
        None,
        "--rig",
        help="pyserial URL: /dev/ttyUSB0, /dev/pts/N, socket://127.0.0.1:PORT (default: an in-process simulated rig)",
    ),
    key_file: Path | None = typer.Option(None, "--key-file", help=KEY_HELP + "; with --rig"),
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
        3, "--retries", min=0, help="retransmissions (same sequence number) after a timeout"
    ),
    max_crc_errors: int = typer.Option(
        3, "--max-crc-errors", min=0, help="invalid frames (CRC or MAC) tolerated before faulting"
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
        help="run at real-time (SCHED_FIFO) priority if permitted: steadier pacing on a loaded machine",
    ),
) -> None:
    """Push a pressure schedule to the valve rig, safely, with a full log.

    Everything is checked before a frame is sent (hash, channels, limits, ramps, time, key, log
    space); the session is authenticated (protocol v2) and carries the layout's limits, which the
    rig enforces too. On any fault, Ctrl-C or SIGTERM all channels are vented; exit code 3.
    """
    from ..rig import runner as R

    if json_out and beam_hold:
        raise InputError(
            "--beam-hold prints on stdout, which --json reserves for the summary (use --hold-command, or drop --json)",
            key="--beam-hold",
        )
    if rig is not None and sim_fault:
        raise InputError(
            "--sim-fault applies to the in-process simulated rig only (drop --rig)",
            key="--sim-fault",
        )
    options = R.RunOptions(
        tolerance_pa=_q(tolerance, "pressure", "--tolerance"),
        hold_tolerance_pa=None
        if hold_tolerance is None
        else _q(hold_tolerance, "pressure", "--hold-tolerance"),
        settle_s=_q(settle, "time", "--settle", positive=False),
        reply_timeout_s=_q(reply_timeout, "time", "--reply-timeout"),
        retries=retries,
        max_frame_errors=max_crc_errors,
        vent_confirm_pa=_q(vent_threshold, "pressure", "--vent-threshold"),
    )
    prepared = R.prepare_run(
        schedule,
        layout,
        rig_url=rig,
        sim_faults=_faults(sim_fault, "--sim-fault"),
        sim_seed=sim_seed,
    )
    if dry_run:
        d = R.dry_run(prepared)
        print_json(d.as_record()) if json_out else sys.stdout.write(d.text())
        return
    _run(prepared, options, key_file, log, baudrate, json_out, beam_hold, hold_command, realtime)


def _run(
    prepared: Any,
    options: Any,
    key_file: Path | None,
    log: Path | None,
    baudrate: int,
    json_out: bool,
    beam_hold: bool,
    hold_command: str | None,
    realtime: bool,
) -> None:
    from ..rig import runner as R
    from ..rig.keyfile import KeyFileError
    from ..rig.runlog import LogFileError

    def show(result: Any) -> None:
        print_json(result.as_record()) if json_out else sys.stdout.write(
            R.summary_text(result.summary, result.log_path)
        )
        for frame in result.summary.unlogged_frames:
            _stderr(f"iab: sent after the run log failed (not in the log): {frame}")

    display = _Progress(prepared.plan.duration_s, enabled=sys.stderr.isatty() and not json_out)
    try:
        with R.realtime_priority(realtime, lambda m: _stderr(f"iab: --realtime: {m}")):
            result = R.run_schedule(
                prepared,
                key_path=key_file,
                log_path=log,
                options=options,
                baudrate=baudrate,
                beam_hold=sys.stdout if beam_hold else None,
                hold_command=hold_command,
                progress=display,
            )
    except KeyFileError as exc:
        raise exc.located(key="--key-file") from None
    except LogFileError as exc:
        raise exc.located(key="--log") from None
    except RigFault as exc:
        display.stop()
        if getattr(exc, "result", None) is not None:
            show(exc.result)  # type: ignore[attr-defined]
        raise
    finally:
        display.stop()
    show(result)


class _Progress:
    """rich progress on stderr (time, bar, status line from the runner)."""

    def __init__(self, total_s: float, enabled: bool):
        self.progress: Any = None
        if enabled:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            cols = (
                TextColumn("{task.fields[t]}"),
                BarColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[status]}"),
            )
            self.progress = Progress(*cols, console=Console(stderr=True), auto_refresh=False)
            self.task = self.progress.add_task(
                "run", total=max(total_s, 1e-9), t="", status="handshake"
            )
            self.progress.start()

    def __call__(self, snap: dict[str, Any]) -> None:
        from ..rig.runner import progress_text

        if self.progress is not None:
            t = f"{snap['t_s']:7.2f}/{snap['total_s']:.2f} s"
            self.progress.update(self.task, completed=snap["t_s"], t=t, status=progress_text(snap))
            self.progress.refresh()

    def stop(self) -> None:
        if self.progress is not None:
            self.progress.stop()
