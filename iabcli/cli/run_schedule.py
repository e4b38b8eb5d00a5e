"""``iab run-schedule``: a thin shell over :func:`iabcli.rig.runner.prepare_run` and
:func:`~iabcli.rig.runner.run_schedule` (options are parsed here and named in errors)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from ..errors import InputError, RigFault
from ._app import app, print_json
from ._options import positive_quantity as _q
from .rig import KEY_HELP, _faults, _stderr

_O = typer.Option
Sched = Annotated[
    Path,
    typer.Argument(help="schedule CSV (# layout: NAME sha256:HASH, t_s, one kPa column per IAB)"),
]
LayoutO = Annotated[Path, _O("--layout", help="the layout the schedule was made for")]
RigO = Annotated[
    str | None,
    _O(
        "--rig",
        help="pyserial URL: /dev/ttyUSB0, /dev/pts/N, socket://127.0.0.1:PORT "
        "(default: an in-process simulated rig)",
    ),
]
KeyO = Annotated[Path | None, _O("--key-file", help=KEY_HELP + "; with --rig")]
LogO = Annotated[
    Path | None,
    _O(
        "--log",
        help="run log JSONL (must not exist; default reports/runs/<schedule>-<UTC time>.jsonl)",
    ),
]
DryO = Annotated[bool, _O("--dry-run", help="check everything, print the frames, send nothing")]
JsonO = Annotated[bool, _O("--json", help="summary as JSON on stdout (no progress display)")]
TolO = Annotated[str, _O("--tolerance", help="readback error that faults the run")]
HoldTolO = Annotated[
    str | None,
    _O("--hold-tolerance", help="readback error that holds the beam (default tolerance/2)"),
]
SettleO = Annotated[str, _O("--settle", help="how far a reading may lag the commands")]
ReplyO = Annotated[str, _O("--reply-timeout", help="wait for each reply")]
RetriesO = Annotated[
    int, _O("--retries", min=0, help="retransmissions (same sequence number) after a timeout")
]
CrcO = Annotated[
    int, _O("--max-crc-errors", min=0, help="invalid frames (CRC or MAC) tolerated before faulting")
]
BeamO = Annotated[bool, _O("--beam-hold", help="print IAB-BEAM HOLD/RESUME lines on stdout")]
HoldCmdO = Annotated[
    str | None,
    _O("--hold-command", help="command to run at every HOLD/RESUME (env IAB_BEAM_STATE, ...)"),
]
BaudO = Annotated[int, _O("--baudrate", help="for serial devices")]
SimFaultO = Annotated[
    list[str],
    _O("--sim-fault", help="fault for the in-process simulated rig (as rig serve --fault)"),
]
SimSeedO = Annotated[int, _O("--sim-seed", help="noise seed of the in-process simulated rig")]
VentO = Annotated[
    str, _O("--vent-threshold", help="a channel reading at or below this counts as vented")
]
RtO = Annotated[
    bool,
    _O(
        "--realtime",
        help="run at real-time (SCHED_FIFO) priority if permitted: steadier pacing on a "
        "loaded machine",
    ),
]


def _check_combinations(
    json_out: bool, beam_hold: bool, rig: str | None, faults: list[str]
) -> None:
    if json_out and beam_hold:
        raise InputError(
            "--beam-hold prints on stdout, which --json reserves for the summary "
            "(use --hold-command, or drop --json)",
            key="--beam-hold",
        )
    if rig is not None and faults:
        raise InputError(
            "--sim-fault applies to the in-process simulated rig only (drop --rig)",
            key="--sim-fault",
        )
    if rig is not None:
        from ..rig.transport import check_url

        try:
            check_url(rig)
        except InputError as exc:
            raise exc.located(key="--rig") from None


@app.command("run-schedule")
def run_schedule_cmd(
    schedule: Sched,
    layout: LayoutO,
    rig: RigO = None,
    key_file: KeyO = None,
    log: LogO = None,
    dry_run: DryO = False,
    json_out: JsonO = False,
    tolerance: TolO = "3 kPa",
    hold_tolerance: HoldTolO = None,
    settle: SettleO = "0.3 s",
    reply_timeout: ReplyO = "100 ms",
    retries: RetriesO = 3,
    max_crc_errors: CrcO = 3,
    beam_hold: BeamO = False,
    hold_command: HoldCmdO = None,
    baudrate: BaudO = 115200,
    sim_fault: SimFaultO = [],  # noqa: B006 - typer's option default, never mutated
    sim_seed: SimSeedO = 0,
    vent_threshold: VentO = "1 kPa",
    realtime: RtO = False,
) -> None:
    """Push a pressure schedule to the valve rig, safely, with a full log.

    Everything is checked before a frame is sent (hash, channels, limits, ramps, time, key, log
    space); the authenticated session carries the layout's limits, which the rig enforces too.
    On any fault, Ctrl-C, SIGTERM or SIGHUP all channels are vented; exit code 3.
    """
    from ..rig import runner as R

    _check_combinations(json_out, beam_hold, rig, sim_fault)
    hold_tol = (
        None if hold_tolerance is None else _q(hold_tolerance, "pressure", "--hold-tolerance")
    )
    options = R.RunOptions(
        tolerance_pa=_q(tolerance, "pressure", "--tolerance"),
        hold_tolerance_pa=hold_tol,
        settle_s=_q(settle, "time", "--settle", allow_zero=True),
        reply_timeout_s=_q(reply_timeout, "time", "--reply-timeout"),
        retries=retries,
        max_frame_errors=max_crc_errors,
        vent_confirm_pa=_q(vent_threshold, "pressure", "--vent-threshold"),
    )
    faults = _faults(sim_fault, "--sim-fault")
    prepared = R.prepare_run(schedule, layout, rig_url=rig, sim_faults=faults, sim_seed=sim_seed)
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
    from ._rig_progress import RunProgress

    def show(result: Any) -> None:
        text = R.summary_text(result.summary, result.log_path)
        print_json(result.as_record()) if json_out else sys.stdout.write(text)
        for frame in result.summary.unlogged_frames:
            _stderr(f"iab: sent after the run log failed (not in the log): {frame}")

    display = RunProgress(prepared.plan.duration_s, enabled=sys.stderr.isatty() and not json_out)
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
