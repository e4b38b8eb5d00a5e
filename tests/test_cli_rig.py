"""``iab run-schedule`` and ``iab rig serve`` end to end, against the simulated rig on loopback."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rig_fixtures import ramp_schedule, write_layout, write_sched
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.rig import protocol as P
from iabcli.rig.hold import parse_hold_line
from iabcli.rig.runlog import read_runlog
from iabcli.rig.simrig import RigServer, SimRig, SimRigConfig, parse_fault

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def files(tmp_path):
    layout = write_layout(tmp_path)
    t, p = ramp_schedule()
    sched = write_sched(tmp_path, layout, t, p)
    return tmp_path, layout, sched


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def commands(log):
    return [r["frame"] for r in log if r["event"] == "command"]


def is_subsequence(short, long):
    it = iter(long)
    return all(any(x == y for y in it) for x in short)


def serve(*faults, **cfg):
    cfg.setdefault("noise_pa", 20.0)
    rig = SimRig(SimRigConfig(faults=tuple(parse_fault(f) for f in faults), **cfg))
    return rig, RigServer(rig).start()


def wait_for(pred, timeout_s=3.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def test_clean_run_on_the_in_process_rig(files):
    tmp, layout, sched = files
    log = tmp / "run.jsonl"
    r = invoke("run-schedule", sched, "--layout", layout.path, "--log", log)
    assert r.exit_code == 0, r.stderr
    # (how many frames a loaded machine had to skip is timing, not asserted; see test_rig_runner)
    assert r.stdout.startswith("run completed: ") and "/81 frames (" in r.stdout.splitlines()[0]
    assert "vent confirmed; log: " in r.stdout
    recs = read_runlog(log)
    assert [x["n"] for x in recs] == list(range(len(recs)))
    assert recs[0]["event"] == "start" and recs[-1]["event"] == "summary"
    assert recs[-1]["outcome"] == "completed" and recs[-1]["vent_confirmed"]
    assert all("t_mono" in x and x["t_wall"].endswith("Z") for x in recs)
    cmds = [x for x in recs if x["event"] == "command"]
    assert cmds[0]["verb"] == "HELLO" and cmds[-1]["verb"] == "VENT"
    # each command is logged before its acknowledgement
    for c in cmds:
        acks = [
            x
            for x in recs
            if x["event"] == "ack" and x["seq"] == c["seq"] and x["verb"] == c["verb"]
        ]
        assert acks and acks[0]["n"] > c["n"]


def test_clean_run_over_a_socket_json_summary(files):
    tmp, layout, sched = files
    rig, server = serve()
    try:
        r = invoke(
            "run-schedule",
            sched,
            "--layout",
            layout.path,
            "--rig",
            server.url,
            "--log",
            tmp / "run.jsonl",
            "--json",
        )
        assert r.exit_code == 0, r.stderr
        s = json.loads(r.stdout)
        assert s["outcome"] == "completed" and s["frames_played"] + s["frames_skipped"] == 81
        assert s["crc_errors"] == 0
        assert set(s["max_tracking_error_pa"]) == {"left", "right", "temple"}
        assert s["jitter_p99_ms"] is not None and s["log"] == str(tmp / "run.jsonl")
        assert rig.state == P.VENTED and rig.reason == "HOST"
        assert [raw.decode().strip() for raw in rig.received_frames()] == commands(
            read_runlog(tmp / "run.jsonl")
        )
    finally:
        server.stop()


FAULTS = {
    "drop:20": "link",
    "crc:20": "crc",
    "stall:20:1.0": "link",
    "stuck:20:1": "readback",
    "sensor:20:2": "sensor",
    "reboot:20": "nak",
}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_every_injected_fault_vents_and_exits_3(files, fault):
    tmp, layout, sched = files
    log = tmp / "run.jsonl"
    rig, server = serve(fault)
    try:
        r = invoke(
            "run-schedule",
            sched,
            "--layout",
            layout.path,
            "--rig",
            server.url,
            "--log",
            log,
            "--tolerance",
            "2 kPa",
            "--settle",
            "0.2 s",
        )
        assert r.exit_code == 3, (r.stdout, r.stderr)
        assert r.stderr.startswith("iab: ")
        ending = {
            "drop:20": "VENT not acknowledged: the rig's watchdog vents it 500 ms after the last command "
            "it executed",
            "crc:20": "VENT not acknowledged",
            "stall:20:1.0": "VENT not acknowledged",
            "sensor:20:2": "VENT acknowledged, vent not confirmed",
        }.get(fault, "all channels vented (vent confirmed)")
        assert ending in r.stderr, r.stderr
        recs = read_runlog(log)  # parses line by line
        summary = recs[-1]
        assert summary["event"] == "summary" and summary["exit_code"] == 3
        assert summary["fault_kind"] == FAULTS[fault], summary["fault"]
        sent = commands(recs)
        # the rig ends vented: by our VENT, or by its own watchdog when the link is gone
        assert wait_for(lambda: rig.snapshot()["state"] == P.VENTED and not rig._held)
        snap = rig.snapshot()
        received = [raw.decode().strip() for raw in rig.received_frames()]
        assert is_subsequence(received, sent)
        last_to_rig = P.decode_line(received[-1].encode()).verb
        assert last_to_rig == "VENT" or snap["reason"] == "WDOG", (received[-3:], snap["reason"])
        if fault != "drop:20":
            assert P.decode_line(sent[-1].encode()).verb == "VENT"
    finally:
        server.stop()


@pytest.mark.parametrize("fault", [None, *list(FAULTS)])
def test_against_iab_rig_serve_process(files, fault):
    # the same matrix against a real `iab rig serve` process; the rig's own account (stderr)
    # must show that it ended vented, by our VENT or by its watchdog
    tmp, layout, sched = files
    args = [sys.executable, "-m", "iabcli", "rig", "serve", "--watchdog", "300 ms"]
    if fault:
        args += ["--fault", fault]
    rig = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        url = rig.stdout.readline().decode().strip()
        r = invoke(
            "run-schedule",
            sched,
            "--layout",
            layout.path,
            "--rig",
            url,
            "--log",
            tmp / "run.jsonl",
            "--tolerance",
            "2 kPa",
            "--settle",
            "0.2 s",
        )
        assert r.exit_code == (3 if fault else 0), (r.stdout, r.stderr)
        recs = read_runlog(tmp / "run.jsonl")
        assert recs[-1]["event"] == "summary" and recs[-1]["fault_kind"] == (
            FAULTS[fault] if fault else None
        )
        time.sleep(0.6 if fault in ("drop:20", "stall:20:1.0") else 0.05)  # let a watchdog fire
    finally:
        rig.send_signal(signal.SIGTERM)
        _, err = rig.communicate(timeout=10)
    events = [line.split("] ", 1)[1] for line in err.decode().splitlines() if "] " in line]
    vents = [e for e in events if e.startswith("vent")]
    assert vents, events
    assert vents[-1].split()[:2] in (["vent", "HOST"], ["vent", "WDOG"]), events
    if fault:
        assert any(e.startswith(f"fault {fault.split(':')[0]}") for e in events), events
    assert events[-1] == "stopped"


def test_single_corrupted_reply_is_retried_and_the_run_completes(files):
    tmp, layout, sched = files
    rig, server = serve("crc:20:1")
    try:
        r = invoke(
            "run-schedule",
            sched,
            "--layout",
            layout.path,
            "--rig",
            server.url,
            "--log",
            tmp / "run.jsonl",
            "--json",
        )
        assert r.exit_code == 0, r.stderr
        s = json.loads(r.stdout)
        assert s["crc_errors"] == 1 and s["retries"] >= 1
        frames = rig.received_frames()
        # every retransmission reached the rig as a duplicate, and none was executed again
        assert len(frames) - len(set(frames)) == s["retries"]
        assert rig.executed == s["transmissions"] - s["retries"]
    finally:
        server.stop()


BAD = {
    "column": (
        "t_s,left,right,temple,chin\n0,1,1,1,1\n",
        "S:2: chin: unknown IAB column 'chin' (expected one of: left, right, temple)",
    ),
    "limit": (
        "t_s,left,right,temple\n0,1,1,1\n1,1,62,1\n",
        "S:4: right: row 2: pressure above the layout's maximum (got 62 kPa, expected <= 50 kPa)",
    ),
    "ramp": (
        "t_s,left,right,temple\n0,1,1,1\n0.1,1,1,12\n",
        "S:4: temple: row 2: ramp too steep from line 3 (got 110 kPa/s, expected <= 100 kPa/s)",
    ),
    "time": (
        "t_s,left,right,temple\n0,1,1,1\n0.5,1,1,1\n0.4,1,1,1\n",
        "S:5: t_s: row 3: time does not increase (got t_s=0.4 after t_s=0.5 on line 4, expected > 0.5)",
    ),
}


@pytest.mark.parametrize("kind", [*list(BAD), "hash"])
def test_bad_schedules_are_refused_before_the_rig_is_touched(files, kind):
    tmp, layout, _ = files
    path = tmp / "bad.csv"
    digest = "f" * 64 if kind == "hash" else layout.sha256
    body = (
        BAD.get(kind, BAD["column"])[0]
        .replace("chin", "temple")
        .replace(",temple,temple", ",temple")
        if kind == "hash"
        else BAD[kind][0]
    )
    if kind == "hash":
        body = "t_s,left,right,temple\n0,1,1,1\n"
    path.write_text(f"# layout: rig-test sha256:{digest}\n" + body)
    rig, server = serve()
    try:
        r = invoke(
            "run-schedule",
            path,
            "--layout",
            layout.path,
            "--rig",
            server.url,
            "--log",
            tmp / "x.jsonl",
        )
        assert r.exit_code == 2
        line = r.stderr.strip().replace(str(path), "S")
        assert "\n" not in line
        if kind == "hash":
            assert line.startswith(
                "S:1: layout: schedule was made for layout 'rig-test' sha256:ffffffffffff..., but "
            )
        else:
            assert line == BAD[kind][1]
        assert server.connections == 0 and rig.valid_frames == 0
        assert not (tmp / "x.jsonl").exists()
    finally:
        server.stop()


def test_schedule_above_the_rig_limit_is_refused_after_hello_only(files):
    tmp, layout, sched = files
    rig, server = serve(limit_pa=18_000)
    try:
        r = invoke(
            "run-schedule",
            sched,
            "--layout",
            layout.path,
            "--rig",
            server.url,
            "--log",
            tmp / "run.jsonl",
        )
        assert r.exit_code == 2, r.stderr
        assert r.stderr.strip().endswith(
            "right: row 1: pressure above the rig's limit for channel 2 "
            "(got 20 kPa, expected <= 18 kPa)"
        )
        verbs = [P.decode_line(raw[:-1]).verb for raw in rig.received_frames()]
        assert verbs[0] == "HELLO" and "SET" not in verbs and rig.state == P.VENTED
    finally:
        server.stop()


def test_dry_run_prints_frames_and_sends_nothing(files):
    _tmp, layout, sched = files
    _rig, server = serve()
    try:
        r = invoke("run-schedule", sched, "--layout", layout.path, "--rig", server.url, "--dry-run")
        assert r.exit_code == 0, r.stderr
        lines = r.stdout.splitlines()
        assert lines[0].startswith("# dry run: nothing sent.")
        frames = [ln.split()[-1] for ln in lines if "$" in ln]
        body = [ln for ln in lines if not ln.startswith("#")][1:]
        assert body[0].split()[1] == "handshake" and "HELLO" in body[0]
        assert body[-1].split()[1] == "vent" and "VENT" in body[-1]
        assert len(body) == 1 + 81 + 1
        assert "SET 0 15000 20000" not in r.stdout  # 3 valves wide: 0..2
        assert "$81 SET 16000 27000 17000*" in r.stdout
        assert server.connections == 0 and frames
        j = invoke("run-schedule", sched, "--layout", layout.path, "--dry-run", "--json")
        d = json.loads(j.stdout)
        assert d["dry_run"] and d["channels"] == 8 and len(d["frames"]) == 83
        for f in d["frames"]:
            P.decode_line(f["frame"].encode())  # every printed frame is valid
    finally:
        server.stop()


def test_beam_hold_lines_on_stdout(files):
    tmp, layout, sched = files
    r = invoke(
        "run-schedule", sched, "--layout", layout.path, "--log", tmp / "run.jsonl", "--beam-hold"
    )
    assert r.exit_code == 0, r.stderr
    holds = [parse_hold_line(ln) for ln in r.stdout.splitlines() if ln.startswith("IAB-BEAM")]
    assert [(h["state"], h.get("reason")) for h in holds] == [
        ("HOLD", "start"),
        ("RESUME", None),
        ("HOLD", "end"),
    ]
    assert holds[1]["t_s"] >= 0.2  # not before the ramp-in is over
    logged = [x for x in read_runlog(tmp / "run.jsonl") if x["event"] == "hold"]
    assert [x["line"] for x in logged] == [
        ln for ln in r.stdout.splitlines() if ln.startswith("IAB-BEAM")
    ]


def test_hold_command_runs_with_environment(files):
    tmp, layout, sched = files
    out = tmp / "holds.txt"
    script = tmp / "hook.py"
    script.write_text(
        f"import os\nwith open({str(out)!r}, 'a') as f:\n    f.write(os.environ['IAB_BEAM_STATE'] + ' ' + "
        "os.environ['IAB_BEAM_REASON'] + '\\n')\n"
    )
    r = invoke(
        "run-schedule",
        sched,
        "--layout",
        layout.path,
        "--log",
        tmp / "run.jsonl",
        "--json",
        "--hold-command",
        f"{sys.executable} {script}",
    )
    assert r.exit_code == 0, r.stderr
    assert sorted(out.read_text().splitlines()) == sorted(["HOLD start", "RESUME ", "HOLD end"])


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--json", "--beam-hold"],
            "--beam-hold: --beam-hold prints on stdout, which --json reserves for the summary",
        ),
        (["--tolerance", "-1 kPa"], "--tolerance: expected a tolerance > 0 (got -1000.0)"),
        (["--rig", "bogus://x"], "--rig: cannot use rig URL 'bogus://x'"),
        (["--sim-fault", "melt:1"], "--fault: unknown fault 'melt'"),
    ],
)
def test_bad_options(files, args, message):
    tmp, layout, sched = files
    r = invoke("run-schedule", sched, "--layout", layout.path, "--log", tmp / "o.jsonl", *args)
    assert r.exit_code == 2
    assert r.stderr.startswith(message), r.stderr


def test_existing_log_is_never_overwritten(files):
    tmp, layout, sched = files
    log = tmp / "run.jsonl"
    log.write_text("precious\n")
    r = invoke("run-schedule", sched, "--layout", layout.path, "--log", log)
    assert r.exit_code == 2
    assert (
        r.stderr.strip()
        == f"{log}: --log: log file exists (expected a new file: run logs are never overwritten)"
    )
    assert log.read_text() == "precious\n"


def test_unreachable_rig_exits_1_nothing_sent(files):
    tmp, layout, sched = files
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    r = invoke(
        "run-schedule",
        sched,
        "--layout",
        layout.path,
        "--rig",
        f"socket://127.0.0.1:{port}",
        "--log",
        tmp / "run.jsonl",
    )
    assert r.exit_code == 1 and "(nothing was sent)" in r.stderr


# ---------------------------------------------------------------------------------------------
# Real processes: the host killed mid-run; SIGTERM; `iab rig serve`.


def _host(tmp, layout, sched, url, log):
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "iabcli",
            "run-schedule",
            str(sched),
            "--layout",
            str(layout.path),
            "--rig",
            url,
            "--log",
            str(log),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp,
    )


def _wait_for_sets(log, n, proc, timeout_s=30.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if log.exists() and log.read_text().count('"verb":"SET"') >= n:
            return
        if proc.poll() is not None:
            pytest.fail(f"host ended early: {proc.stderr.read().decode()}")
        time.sleep(0.01)
    pytest.fail("host never started playing")


@pytest.fixture
def long_files(tmp_path):
    layout = write_layout(tmp_path)
    t, p = ramp_schedule(duration_s=2.0, slope_kpa_s=(5.0, -2.0, 10.0))
    return tmp_path, layout, write_sched(tmp_path, layout, t, p)


def test_sigkill_of_the_host_leaves_the_rig_vented_by_its_watchdog(long_files):
    tmp, layout, sched = long_files
    rig, server = serve(watchdog_ms=300)
    try:
        proc = _host(tmp, layout, sched, server.url, tmp / "run.jsonl")
        _wait_for_sets(tmp / "run.jsonl", 40, proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert wait_for(lambda: rig.snapshot()["reason"] == "WDOG", timeout_s=3.0)
        with rig.lock:
            vent = [e for e in rig.events if e.kind == "vent"][-1]
            last_exec = rig.last_executed_t
        assert vent.reason == "WDOG"
        # the watchdog fired its timeout after the last command the rig executed
        assert vent.t == pytest.approx(last_exec + 0.3, abs=1e-6)
        assert rig.state == P.VENTED and max(rig.setpoint_pa) == 0
        recs = (
            read_runlog(tmp / "run.jsonl")
            if (tmp / "run.jsonl").read_text().endswith("\n")
            else None
        )
        if recs is not None:
            assert recs[-1]["event"] != "summary"
    finally:
        server.stop()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_or_ctrl_c_of_the_host_vents_and_exits_3(long_files, sig):
    tmp, layout, sched = long_files
    rig, server = serve()
    try:
        proc = _host(tmp, layout, sched, server.url, tmp / "run.jsonl")
        _wait_for_sets(tmp / "run.jsonl", 40, proc)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10)
        assert proc.returncode == 3, err
        assert f"interrupted by {sig.name}; all channels vented (vent confirmed)" in err.decode()
        recs = read_runlog(tmp / "run.jsonl")
        assert (
            recs[-1]["outcome"] == "interrupted"
            and recs[-2]["event"] == "vent"
            and recs[-2]["confirmed"]
        )
        assert rig.state == P.VENTED and rig.reason == "HOST"
    finally:
        server.stop()


def test_rig_serve_prints_its_url_and_serves():
    proc = subprocess.Popen(
        [sys.executable, "-m", "iabcli", "rig", "serve", "--channels", "4", "--watchdog", "250 ms"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        url = proc.stdout.readline().decode().strip()
        assert url.startswith("socket://127.0.0.1:")
        from iabcli.rig.driver import RigSession
        from iabcli.rig.transport import open_transport

        s = RigSession(open_transport(url))
        info = s.hello()
        assert (info.channels, info.watchdog_ms) == (4, 250)
        s.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert b"hello" in err and b"stopped" in err


def test_progress_display_draws_on_a_console():
    import io

    from rich.console import Console

    from iabcli.cli.rig import _ProgressDisplay

    buf = io.StringIO()
    d = _ProgressDisplay(
        2.0, enabled=True, console=Console(file=buf, force_terminal=True, width=160)
    )
    d(
        {
            "t_s": 1.0,
            "total_s": 2.0,
            "phase": "schedule",
            "frame": 5,
            "frames": 10,
            "measured_kpa": [12.5, 0.0],
            "commanded_kpa": [12.0, 0.0],
            "channel_ids": ("left", None),
            "retries": 0,
            "crc_errors": 0,
            "jitter_max_ms": 0.1,
            "held": False,
        }
    )
    d.stop()
    text = buf.getvalue()
    assert "1.00/2.00 s" in text and "left=12.5" in text and "jitter max 0.10 ms" in text


def test_rig_serve_refuses_bad_options():
    r = invoke("rig", "serve", "--fault", "drop")
    assert r.exit_code == 2 and r.stderr.strip() == "--fault: bad fault 'drop' (expected drop:N)"
    r = invoke("rig", "serve", "--channels", "40")
    assert r.exit_code == 2 and "channels must be 1..32" in r.stderr


def test_realtime_priority_is_restored_or_refused_with_a_warning(capsys):
    from iabcli.cli.rig import _enter_realtime, _leave_realtime

    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    old = _enter_realtime()
    if old is None:
        assert "--realtime: no real-time priority" in capsys.readouterr().err
    else:
        assert os.sched_getscheduler(0) == os.SCHED_FIFO
        _leave_realtime(old)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
