"""``iab run-schedule --rig /dev/pts/N`` against the firmware's own code behind a pty, through
pyserial exactly as against a board: the clean run and the rig tests' fault matrix with the
same assertions as against ``iab rig serve`` (exit 3, the rig vented, a complete log), host
SIGKILL, a stranger on the line, and ``iab rig serve --firmware`` as a process."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
import signal
import sys
import time
from pathlib import Path

import pytest
from rig_fixtures import IabProcess, frame_body, ramp_schedule, wait_for, write_layout, write_sched
from test_cli_rig import FAULTS, fault_options
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.rig.keyfile import create_key, load_key
from iabcli.rig.runlog import read_runlog

REPO = Path(__file__).resolve().parent.parent
sys.path.append(str(REPO / "firmware"))

from iabfw_host.ptyrig import PtyRig, PtyRigConfig, parse_fault  # noqa: E402


@pytest.fixture
def files(tmp_path):
    layout = write_layout(tmp_path)
    t, p = ramp_schedule()
    sched = write_sched(tmp_path, layout, t, p)
    create_key(tmp_path / "rig.key")
    return tmp_path, layout, sched


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def firmware(tmp, *faults, **cfg):
    cfg.setdefault("channels", 8)
    config = PtyRigConfig(faults=tuple(parse_fault(f) for f in faults), **cfg)
    return PtyRig(load_key(tmp / "rig.key"), config).start()


def run_on(rig, tmp, layout, sched, *extra, log="run.jsonl"):
    return invoke(
        "run-schedule", sched, "--layout", layout.path, "--rig", rig.path,
        "--key-file", tmp / "rig.key", "--log", tmp / log, *extra,
    )  # fmt: skip


def session_commands(log):
    return [
        r["frame"] for r in log if r["event"] == "command" and r["verb"] not in ("HELLO", "AUTH")
    ]


def received(rig):
    lines = [raw.decode().strip() for raw in rig.received]
    return [ln for ln in lines if frame_body(ln.encode())[1] not in ("HELLO", "AUTH")]


def vent_reasons(rig):
    return [e.reason for e in rig.events if e.kind == "vent"]


def test_clean_run_through_the_pty(files):
    tmp, layout, sched = files
    rig = firmware(tmp)
    try:
        r = run_on(rig, tmp, layout, sched, "--json")
        assert r.exit_code == 0, r.stderr
        s = json.loads(r.stdout)
        assert s["outcome"] == "completed" and s["frames_played"] + s["frames_skipped"] == 81
        assert s["crc_errors"] == 0 and s["rig"]["limits_pa"] == [50000] * 3
        assert s["rig"]["firmware"].startswith("iab-fw-")
        assert received(rig) == session_commands(read_runlog(tmp / "run.jsonl"))
        # the host closed the port at the end: the firmware saw the hang-up
        assert wait_for(lambda: rig.ctl.session is None)
        assert vent_reasons(rig)[-1] in ("HOST", "LINK") and rig.vented()
    finally:
        rig.stop()


@pytest.mark.parametrize("fault", list(FAULTS))
def test_every_injected_fault_vents_and_exits_3(files, fault):
    tmp, layout, sched = files
    rig = firmware(tmp, fault, limit_pa=120_000)
    try:
        r = run_on(rig, tmp, layout, sched, *fault_options(fault))
        assert r.exit_code == 3, (r.stdout, r.stderr)
        assert r.stderr.startswith("iab: ") and FAULTS[fault][1] in r.stderr, r.stderr
        recs = read_runlog(tmp / "run.jsonl")
        summary = recs[-1]
        assert summary["event"] == "summary" and summary["exit_code"] == 3
        assert summary["fault_kind"] == FAULTS[fault][0], summary["fault"]
        assert wait_for(lambda: rig.ctl.session is None and rig.vented())
        sent = session_commands(recs)
        assert set(received(rig)) <= set(sent)  # nothing reached the rig that was not logged
        if fault not in ("drop:20", "reboot:20"):
            assert frame_body(sent[-1].encode())[1] == "VENT"
    finally:
        rig.stop()


def test_stranger_and_replay_on_the_line_do_not_disturb_the_run(files):
    tmp, layout, sched = files
    rig = firmware(tmp, "stranger:20", "replay:40")
    try:
        r = run_on(rig, tmp, layout, sched, "--json")
        assert r.exit_code == 0, r.stderr
        faults = [e.reason for e in rig.events if e.kind == "fault"]
        assert faults == ["stranger", "replay"] and rig.ctl.discarded >= 5
        # what verified at the rig was the host's (logged) frames and replayed copies of them
        assert set(received(rig)) <= set(session_commands(read_runlog(tmp / "run.jsonl")))
    finally:
        rig.stop()


def test_set_above_the_session_limit_is_refused_by_the_firmware(files):
    # the host's own checks bypassed: a raw session that asks for 50 kPa then sends 60 kPa
    from iabcli.rig import protocol as P
    from iabcli.rig.driver import NakError, open_session
    from iabcli.rig.transport import open_transport

    tmp, _, _ = files
    rig = firmware(tmp)
    try:
        session = open_session(
            open_transport(rig.path), load_key(tmp / "rig.key"), P.SessionLimits((50000,) * 3, 1000)
        )
        with pytest.raises(NakError, match="NAK RANGE 1"):
            session.set([10000, 60000, 0])
        assert max(rig.plant.u) == 0
        session.vent()
        session.close()
    finally:
        rig.stop()


def test_sigkill_of_the_host_vents_on_the_hang_up(tmp_path):
    layout = write_layout(tmp_path)
    t, p = ramp_schedule(duration_s=2.0, slope_kpa_s=(5.0, -2.0, 10.0))
    sched = write_sched(tmp_path, layout, t, p)
    create_key(tmp_path / "rig.key")
    rig = firmware(tmp_path, watchdog_ms=1000)
    log = tmp_path / "run.jsonl"
    try:
        args = ["run-schedule", sched, "--layout", layout.path, "--rig", rig.path,
                "--key-file", tmp_path / "rig.key", "--log", log]  # fmt: skip
        proc = IabProcess(args, tmp_path, cwd=tmp_path, name="host")  # real, forked: no start-up
        end = time.monotonic() + 30
        while not (log.exists() and log.read_text().count('"verb":"SET"') >= 40):
            assert proc.poll() is None and time.monotonic() < end, proc.stderr_now()
            time.sleep(0.01)
        assert not rig.vented()
        t_kill = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert wait_for(rig.vented, 2.0)
        vent = [e for e in rig.events if e.kind == "vent"][-1]
        assert vent.reason == "LINK" and vent.t - t_kill < 0.15  # the hang-up, not the watchdog
    finally:
        rig.stop()


@pytest.mark.parametrize("fault", ["sensor:20:2"])  # the clean run is covered in-process above
def test_rig_serve_firmware_process(files, fault):
    tmp, layout, sched = files
    args = ["rig", "serve", "--firmware", "--watchdog", "300 ms", "--key-file", tmp / "rig.key"]
    if fault:
        args += ["--fault", fault]
    proc = IabProcess(args, tmp, name="rig")
    try:
        path = proc.readline().decode().strip()
        assert path.startswith("/dev/pts/"), path
        r = invoke(
            "run-schedule", sched, "--layout", layout.path, "--rig", path,
            "--key-file", tmp / "rig.key", "--log", tmp / "run.jsonl",
            *fault_options(fault),
        )  # fmt: skip
        assert r.exit_code == (3 if fault else 0), (r.stdout, r.stderr)
        recs = read_runlog(tmp / "run.jsonl")
        assert recs[-1]["event"] == "summary"
        time.sleep(0.1)
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    lines = err.decode().splitlines()
    events = [ln.split("] ", 1)[1] for ln in lines if ln.startswith("[") and "] " in ln]
    stamps = [ln[1 : ln.index("]")] for ln in lines if ln.startswith("[") and "] " in ln]
    assert all(s.endswith("Z") and "T" in s for s in stamps)
    vents = [e for e in events if e.startswith("vent ")]
    assert vents[0].startswith("vent BOOT")
    expect = "vent SENSOR" if fault else "vent HOST"
    assert any(v.startswith(expect) for v in vents), events
    assert proc.returncode == 0 and lines[-1] == "stopped"


@pytest.mark.parametrize(
    "args,message",
    [
        (["--port", "5"], "--host/--port: --firmware serves on a pty, not on TCP"),
        (["--host", "0.0.0.0"], "--host/--port: --firmware serves on a pty, not on TCP"),
        (["--fault", "melt:1"], "--fault: unknown fault 'melt' (expected one of drop, crc, "
         "stall, reboot, stuck, sensor, surge, stranger, replay)"),
        (["--fault", "sensor:1:9"], "--fault: fault sensor:1:9: channel 9 outside 0..7"),
        (["--channels", "40"], "--channels: channels must be 1..32 (got 40)"),
        (["--watchdog", "0 ms"], "--watchdog: expected a value > 0 (got 0 ms)"),
    ],
)  # fmt: skip
def test_rig_serve_firmware_refuses_bad_options(args, message):
    r = invoke("rig", "serve", "--firmware", *args)
    assert r.exit_code == 2 and r.stderr.strip() == message and r.stdout == ""
