"""``iab run-schedule`` and ``iab rig serve`` end to end, against the simulated rig on loopback
(protocol v2: key file, authenticated link-bound sessions). The attack scenarios are in
tests/test_rig_attack.py."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
import re
import signal
import subprocess
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

import pytest
from rig_fixtures import (
    IabProcess,
    frame_body,
    ramp_schedule,
    wait_for,
    write_layout,
    write_sched,
)
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.rig import protocol as P
from iabcli.rig.hold import parse_hold_line
from iabcli.rig.keyfile import create_key
from iabcli.rig.runlog import read_runlog
from iabcli.rig.simrig import RigServer, SimRig, SimRigConfig, parse_fault

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def files(tmp_path):
    layout = write_layout(tmp_path)
    t, p = ramp_schedule(duration_s=0.35)  # short: each run plays in real time
    sched = write_sched(tmp_path, layout, t, p)
    create_key(tmp_path / "rig.key")
    return tmp_path, layout, sched


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def commands(log):
    return [r["frame"] for r in log if r["event"] == "command"]


def session_commands(log):
    return [
        r["frame"] for r in log if r["event"] == "command" and r["verb"] not in ("HELLO", "AUTH")
    ]


def received(rig):
    return [raw.decode().strip() for _, raw in rig.received]


def serve(tmp, *faults, **cfg):
    from iabcli.rig.keyfile import load_key

    cfg.setdefault("noise_pa", 20.0)
    rig = SimRig(
        SimRigConfig(faults=tuple(parse_fault(f) for f in faults), **cfg), load_key(tmp / "rig.key")
    )
    return rig, RigServer(rig).start()


def run_on(server, tmp, layout, sched, *extra, log="run.jsonl"):
    return invoke(
        "run-schedule", sched, "--layout", layout.path, "--rig", server.url,
        "--key-file", tmp / "rig.key", "--log", tmp / log, *extra,
    )  # fmt: skip


def test_clean_run_on_the_in_process_rig(files):
    tmp, layout, sched = files
    log = tmp / "run.jsonl"
    r = invoke("run-schedule", sched, "--layout", layout.path, "--log", log)
    assert r.exit_code == 0, r.stderr
    assert r.stdout.startswith("run completed: ") and "/56 frames (" in r.stdout.splitlines()[0]
    assert "vent confirmed; log: " in r.stdout
    recs = read_runlog(log)
    assert [x["n"] for x in recs] == list(range(len(recs)))
    assert recs[0]["event"] == "start" and recs[0]["protocol"] == 2
    assert recs[-1]["event"] == "summary" and recs[-1]["outcome"] == "completed"
    cmds = [x for x in recs if x["event"] == "command"]
    assert [c["verb"] for c in cmds[:2]] == ["HELLO", "AUTH"] and cmds[-1]["verb"] == "VENT"
    for c in cmds:  # each command is logged before its acknowledgement
        acks = [
            x
            for x in recs
            if x["event"] == "ack" and x["seq"] == c["seq"] and x["verb"] == c["verb"]
        ]
        assert c["verb"] == "HELLO" or (acks and acks[0]["n"] > c["n"])


def test_clean_run_over_a_socket_json_summary(files):
    tmp, layout, sched = files
    rig, server = serve(tmp)
    try:
        r = run_on(server, tmp, layout, sched, "--json")
        assert r.exit_code == 0, r.stderr
        s = json.loads(r.stdout)
        assert (
            s["outcome"] == "completed" and s["frames_played"] + s["frames_skipped"] == 56
        )  # 36 rows + 20 ramp-in
        assert s["crc_errors"] == 0 and s["log"] == str(tmp / "run.jsonl")
        assert s["rig"]["limits_pa"] == [50000] * 3 and s["rig"]["rate_pa_s"] == 100_000
        assert set(s["max_tracking_error_pa"]) == {"left", "right", "temple"}
        # every frame of the session that reached the rig was logged first, in order
        assert received(rig) == session_commands(read_runlog(tmp / "run.jsonl"))
        # the host closed the link at the end: the rig vented (HOST) and the session is over
        assert wait_for(lambda: rig.snapshot()["session"] is False)
        assert [e.reason for e in rig.vents()][-2:] == ["HOST", "LINK"]
    finally:
        server.stop()


FAULTS = {
    "drop:20": ("link", "VENT not acknowledged: the rig vents on link loss"),
    "crc:20": ("crc", "VENT not acknowledged"),
    "stall:20:1.0": ("link", "VENT not acknowledged"),
    "stuck:20:1": ("readback", "all channels vented (vent confirmed)"),
    "sensor:20:2": ("sensor", "VENT acknowledged, vent not confirmed"),
    "reboot:20": ("link", "VENT not acknowledged"),
    "surge:20:1": ("readback", "all channels vented (vent confirmed)"),
}


def fault_options(fault):
    """A tight readback check where the readback is what must catch the fault (a stuck or
    surging regulator); the defaults elsewhere, so that a loaded machine delaying the rig's
    plant is not taken for the fault under test."""
    return ["--tolerance", "2 kPa", "--settle", "0.2 s"] if FAULTS[fault][0] == "readback" else []


@pytest.mark.parametrize("fault", list(FAULTS))
def test_every_injected_fault_vents_and_exits_3(files, fault):
    tmp, layout, sched = files
    rig, server = serve(tmp, fault, limit_pa=120_000)
    try:
        r = run_on(server, tmp, layout, sched, *fault_options(fault))
        assert r.exit_code == 3, (r.stdout, r.stderr)
        assert r.stderr.startswith("iab: ") and FAULTS[fault][1] in r.stderr, r.stderr
        recs = read_runlog(tmp / "run.jsonl")
        summary = recs[-1]
        assert summary["event"] == "summary" and summary["exit_code"] == 3
        assert summary["fault_kind"] == FAULTS[fault][0], summary["fault"]
        # the rig ends vented and without a session: by our VENT, or on the link's close
        assert wait_for(lambda: rig.snapshot()["session"] is False and rig.vented)
        sent = session_commands(recs)
        got = received(rig)
        assert set(got) <= set(sent)  # nothing reached the rig that was not logged
        if fault not in ("drop:20", "reboot:20"):
            assert frame_body(sent[-1].encode())[1] == "VENT"
    finally:
        server.stop()


def test_attack_scenarios_do_not_disturb_the_run(long_files):
    tmp, layout, sched = long_files  # 2 s of playback: the attacks end well before the run
    rig, server = serve(tmp, "stranger:20", "replay:40", "squat:30:0.5")
    try:
        r = run_on(server, tmp, layout, sched, "--json")
        assert r.exit_code == 0, r.stderr
        assert wait_for(lambda: len(server.attack_results) == 3, timeout_s=5.0)
        from iabcli.rig.attack import STRANGER_VIEW

        views = {res.scenario: res.view for res in server.attack_results}
        for res in server.attack_results:
            assert not res.set_acked and res.other_replies == (), res
        # during the run, the same view as of an idle rig (a decoy CHALLENGE per HELLO)
        assert views["stranger"] == STRANGER_VIEW
        replayed = (("replayed", ()), ("hello", ("CHALLENGE",)), ("replayed after hello", ()))
        assert views["replay"] == replayed
        squat = next(x for x in server.attack_results if x.scenario == "squat")
        assert squat.closed_by_rig is False or squat.closed_after_s >= 0.4
        attacks = [e.line() for e in rig.events if e.kind == "attack"]
        assert len(attacks) == 3 and all("no SET acknowledged" in a for a in attacks)
    finally:
        server.stop()


def test_single_corrupted_reply_is_retried_and_the_run_completes(files):
    tmp, layout, sched = files
    rig, server = serve(tmp, "crc:20:1")
    try:
        r = run_on(server, tmp, layout, sched, "--json")
        assert r.exit_code == 0, r.stderr
        s = json.loads(r.stdout)
        assert s["crc_errors"] == 1 and s["retries"] >= 1
        frames = received(rig)
        # every retransmission reached the rig as a duplicate, and none was executed again
        assert len(frames) - len(set(frames)) == s["retries"]
        assert rig.executed == s["transmissions"] - s["retries"] - 1  # HELLO is not executed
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
}


@pytest.mark.parametrize("kind", [*list(BAD), "hash"])
def test_bad_schedules_are_refused_before_the_rig_is_touched(files, kind):
    tmp, layout, _ = files
    path = tmp / "bad.csv"
    digest = "f" * 64 if kind == "hash" else layout.sha256
    body = "t_s,left,right,temple\n0,1,1,1\n" if kind == "hash" else BAD[kind][0]
    path.write_text(f"# layout: rig-test sha256:{digest}\n" + body)
    rig, server = serve(tmp)
    try:
        r = run_on(server, tmp, layout, path, log="x.jsonl")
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


def test_schedule_above_the_rig_limit_is_refused_after_the_handshake_only(files):
    tmp, layout, sched = files
    rig, server = serve(tmp, limit_pa=18_000)
    try:
        r = run_on(server, tmp, layout, sched)
        assert r.exit_code == 2, r.stderr
        assert r.stderr.strip().endswith(
            "right: row 1: pressure above the rig's limit for channel 2 (got 20 kPa, expected <= 18 kPa)"
        )
        verbs = [frame_body(raw)[1] for _, raw in rig.received]
        assert "SET" not in verbs and verbs[-1] == "VENT"
        assert [c.split()[1] for c in commands(read_runlog(tmp / "run.jsonl"))][:2] == [
            "HELLO",
            "AUTH",
        ]
    finally:
        server.stop()


def test_dry_run_prints_frames_and_sends_nothing(files):
    tmp, layout, sched = files
    _rig, server = serve(tmp)
    try:
        r = invoke("run-schedule", sched, "--layout", layout.path, "--rig", server.url, "--dry-run")
        assert r.exit_code == 0, r.stderr
        lines = r.stdout.splitlines()
        assert lines[0].startswith("# dry run: nothing sent.")
        body = [ln for ln in lines if not ln.startswith("#")][1:]
        assert "$0 HELLO 2 <host nonce>*<CRC>" in body[0]
        assert "$1 AUTH 3 50000 50000 50000 100000 <tag>*<CRC>" in body[1]
        assert body[-1].split()[1] == "vent" and "VENT*<MAC>" in body[-1]
        assert len(body) == 2 + 56 + 1
        assert "$57 SET 13500 22000 18250*<MAC>" in r.stdout  # 3 valves wide: 0..2
        assert server.connections == 0
        j = invoke("run-schedule", sched, "--layout", layout.path, "--dry-run", "--json")
        d = json.loads(j.stdout)
        assert d["dry_run"] and d["channels"] == 3 and len(d["frames"]) == 59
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
        "run-schedule", sched, "--layout", layout.path, "--log", tmp / "run.jsonl", "--json",
        "--hold-command", f"{sys.executable} {script}",
    )  # fmt: skip
    assert r.exit_code == 0, r.stderr
    assert sorted(out.read_text().splitlines()) == sorted(["HOLD start", "RESUME ", "HOLD end"])


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--json", "--beam-hold"],
            "--beam-hold: --beam-hold prints on stdout, which --json reserves",
        ),
        (["--tolerance", "-1 kPa"], "--tolerance: expected a value > 0 (got -1 kPa)"),
        (["--rig", "bogus://x"], "--rig: cannot use rig URL 'bogus://x'"),
        (["--sim-fault", "melt:1"], "--sim-fault: unknown fault 'melt'"),
    ],
)
def test_bad_options(files, args, message):
    tmp, layout, sched = files
    args = [*args, "--key-file", tmp / "rig.key"] if "--rig" in args else args
    r = invoke("run-schedule", sched, "--layout", layout.path, "--log", tmp / "o.jsonl", *args)
    assert r.exit_code == 2
    assert r.stderr.startswith(message), r.stderr
    assert not (tmp / "o.jsonl").exists()  # refused before a log exists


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
    # a log that cannot be created (its folder is a file): exit 2 before the rig is touched
    _rig, server = serve(tmp)
    try:
        bad = log / "run.jsonl"
        r = run_on(server, tmp, layout, sched, log=bad)
        assert r.exit_code == 2 and r.stderr == (
            f"{bad}: --log: cannot create log file (a part of its folder path is not a folder)\n"
        )
        assert server.connections == 0 and log.read_text() == "precious\n"
    finally:
        server.stop()


def test_missing_or_open_key_file_is_refused_before_anything(files):
    tmp, layout, sched = files
    _rig, server = serve(tmp)
    try:
        r = run_on(server, tmp, layout, sched)  # the good key: fine
        assert r.exit_code == 0, r.stderr
        (tmp / "rig.key").chmod(0o644)
        r = run_on(server, tmp, layout, sched, log="b.jsonl")
        assert r.exit_code == 2
        assert r.stderr.strip() == (
            f"{tmp / 'rig.key'}: --key-file: rig key is accessible by group or others "
            "(mode 0644, expected 0600)"
        )
        r = invoke(
            "run-schedule", sched, "--layout", layout.path, "--rig", server.url,
            "--key-file", tmp / "none.key", "--log", tmp / "c.jsonl",
        )  # fmt: skip
        assert r.exit_code == 2 and "rig key file not found" in r.stderr
        assert server.connections == 1 and not (tmp / "b.jsonl").exists()
    finally:
        server.stop()


def test_wrong_key_is_a_handshake_failure_and_no_set_is_sent(files):
    tmp, layout, sched = files
    rig, server = serve(tmp)
    try:
        create_key(tmp / "other.key")
        r = invoke(
            "run-schedule", sched, "--layout", layout.path, "--rig", server.url,
            "--key-file", tmp / "other.key", "--log", tmp / "run.jsonl",
        )  # fmt: skip
        assert r.exit_code == 3
        assert "the rig did not accept AUTH" in r.stderr
        assert r.stderr.strip().endswith(
            "no session was opened, so no SET was sent (the rig stays vented)"
        )
        assert len(rig.received) == 0 and rig.session is None
    finally:
        server.stop()


def test_a_busy_rig_is_one_line_for_run_schedule_and_probe(files):
    from iabcli.rig.driver import open_session
    from iabcli.rig.keyfile import load_key
    from iabcli.rig.transport import open_transport

    tmp, layout, sched = files
    rig, server = serve(tmp, watchdog_ms=5000)
    holder = open_session(
        open_transport(server.url), load_key(tmp / "rig.key"), P.SessionLimits((50_000,) * 3, 10**5)
    )
    try:
        holder.set([20_000, 20_000, 20_000])
        busy = "the rig is busy: another controller holds its session (NAK AUTH BUSY)"
        r = run_on(server, tmp, layout, sched)
        assert r.exit_code == 3
        assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"iab: {busy}"), r.stderr
        assert "no SET was sent" in r.stderr
        r = invoke("rig", "probe", server.url, "--channels", 3, "--key-file", tmp / "rig.key")
        assert r.exit_code == 1 and r.stdout == ""  # a probe that fails is a runtime failure
        assert r.stderr == f"iab: probe of {server.url} failed: {busy}; wait for that run to end\n"
        # the holder's session went on untouched
        assert rig.session.link is not None and rig.state == P.State.ACTIVE
        assert holder.read().status.state == P.State.ACTIVE
        assert [e.reason for e in rig.events if e.kind == "auth"] == ["busy", "busy"]
        holder.vent()
    finally:
        holder.close()
        server.stop()


def test_unreachable_rig_exits_1_nothing_sent(files):
    tmp, layout, sched = files
    import socket

    # a port bound but not listening refuses connections, and holding it keeps another test
    # (another pytest-xdist worker) from starting a server there meanwhile
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        r = invoke(
            "run-schedule", sched, "--layout", layout.path, "--rig", f"socket://127.0.0.1:{port}",
            "--key-file", tmp / "rig.key", "--log", tmp / "run.jsonl",
        )  # fmt: skip
    assert r.exit_code == 1 and "(nothing was sent)" in r.stderr


# -- the run log's disk ---------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """A tmpfs of 2 MiB where the machine allows mounting one (root), else None."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)],
        capture_output=True,
        check=False,
    )
    if r.returncode != 0:
        yield None
        return
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True, check=False)


def test_a_full_disk_before_the_run_is_refused_exit_2(files, small_disk, monkeypatch):
    tmp, layout, sched = files
    _rig, server = serve(tmp)
    try:
        if small_disk is not None:
            (small_disk / "ballast").write_bytes(b"\0" * (2 * 1024 * 1024 - 64 * 1024))
            log = small_disk / "run.jsonl"
        else:  # no tmpfs here: the file system reports almost no free space
            import iabcli.rig.runlog as RL

            real = os.statvfs
            monkeypatch.setattr(
                RL.os,
                "statvfs",
                lambda p: (
                    type("S", (), {"f_bavail": 1, "f_frsize": 4096})()
                    if str(p) == str(tmp)
                    else real(p)
                ),
            )
            log = tmp / "run.jsonl"
        r = invoke(
            "run-schedule", sched, "--layout", layout.path, "--rig", server.url,
            "--key-file", tmp / "rig.key", "--log", log,
        )  # fmt: skip
        assert r.exit_code == 2
        assert re.fullmatch(
            rf"{re.escape(str(log))}: --log: not enough free space for the run log \(.* MB free, the run needs about .* MB\)\n",
            r.stderr,
        )
        assert server.connections == 0  # nothing was sent
        assert not log.exists()  # and the refused log is not left behind to block a re-run
    finally:
        server.stop()


def test_log_fills_mid_run_vents_exits_3_and_reports_every_unlogged_frame(
    files, small_disk, monkeypatch
):
    tmp, layout, sched = files
    rig, server = serve(tmp)
    log = (small_disk or tmp) / "run.jsonl"
    stop = threading.Event()
    if small_disk is not None:

        def fill_when_playing():
            while not stop.is_set():
                if log.exists() and log.read_text().count('"verb":"SET"') >= 20:
                    with open(small_disk / "ballast", "wb") as f:
                        try:
                            while True:
                                f.write(b"\0" * 65536)
                                f.flush()
                        except OSError:
                            return
                time.sleep(0.002)

        filler = threading.Thread(target=fill_when_playing, daemon=True)
        filler.start()
    else:
        from iabcli.rig.runlog import RunLog

        real = RunLog.write

        def write(self, event, **kw):
            if self.count >= 60:
                raise OSError(28, "No space left on device")
            return real(self, event, **kw)

        monkeypatch.setattr(RunLog, "write", write)
    try:
        # a loose readback check: the fault under test is the log's, and a loaded machine that
        # delays the in-process rig's plant must not be taken for a tracking fault first
        r = run_on(server, tmp, layout, sched, "--tolerance", "30 kPa", log=log)
        stop.set()
        assert r.exit_code == 3, (r.stdout, r.stderr)
        err = r.stderr.strip().splitlines()
        unlogged = [
            ln.split(": ", 2)[2]
            for ln in err
            if ln.startswith("iab: sent after the run log failed")
        ]
        final = [ln for ln in err if not ln.startswith("iab: sent after")]
        assert len(final) == 1 and final[0].startswith(
            "iab: run log write failed (No space left on device)"
        )
        assert final[0].endswith("all channels vented (vent confirmed)")
        assert unlogged and all(" VENT*" in f for f in unlogged)
        # the log holds whole records only (a record the disk could not take is cut off)
        logged = [x["frame"] for x in read_runlog(log) if x["event"] == "command"]
        # nothing sent goes unrecorded: every frame the rig received is in the log or on stderr
        assert set(received(rig)) <= set(logged) | set(unlogged)
        assert received(rig)[-len(unlogged) :] == unlogged
        assert wait_for(lambda: rig.snapshot()["session"] is False)
        assert "HOST" in [e.reason for e in rig.vents()]
    finally:
        stop.set()
        server.stop()


# -- real processes ---------------------------------------------------------------------------


def _host(tmp, layout, sched, url, log):
    """``iab run-schedule`` as a real process (forked from a preloaded server: no start-up)."""
    args = [
        "run-schedule", sched, "--layout", layout.path, "--rig", url,
        "--key-file", tmp / "rig.key", "--log", log,
    ]  # fmt: skip
    return IabProcess(args, tmp, cwd=tmp, name="host")


def _wait_for_sets(log, n, proc, timeout_s=30.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if log.exists() and log.read_text().count('"verb":"SET"') >= n:
            return
        if proc.poll() is not None:
            pytest.fail(f"host ended early: {proc.stderr_now().decode()}")
        time.sleep(0.005)
    pytest.fail("host never started playing")


def rig_serve(tmp, *args):
    """``iab rig serve`` as a real process; returns it and the URL it printed first."""
    proc = IabProcess(["rig", "serve", "--key-file", tmp / "rig.key", *args], tmp, name="rig")
    return proc, proc.readline().decode().strip()


def rig_events(err):
    """(UTC time, event text) of each line ``iab rig serve`` logged on stderr."""
    out = []
    for line in err.decode().splitlines():
        m = re.fullmatch(r"\[(\S+)Z\] (.*)", line)
        if m:
            out.append((datetime.fromisoformat(m.group(1) + "+00:00").timestamp(), m.group(2)))
    return out


@pytest.fixture
def long_files(files):
    tmp, layout, _ = files
    t, p = ramp_schedule(duration_s=2.0, slope_kpa_s=(5.0, -2.0, 10.0))
    return tmp, layout, write_sched(tmp, layout, t, p, filename="long.csv")


def test_sigkill_of_the_host_vents_the_rig_within_150_ms_on_the_closed_link(long_files):
    tmp, layout, sched = long_files
    rig, url = rig_serve(tmp, "--watchdog", "2 s")  # a long watchdog: the link close must act
    try:
        proc = _host(tmp, layout, sched, url, tmp / "run.jsonl")
        _wait_for_sets(tmp / "run.jsonl", 25, proc)
        t_kill = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        time.sleep(0.3)
    finally:
        rig.send_signal(signal.SIGTERM)
        _, err = rig.communicate(timeout=10)
    events = rig_events(err)
    vents = [(t, e) for t, e in events if e.startswith("vent ")]
    assert vents, events
    t_vent, text = vents[-1]
    assert text.startswith("vent LINK ") and "was ACTIVE" in text, events
    assert -0.005 <= t_vent - t_kill <= 0.150, (t_vent - t_kill, events)
    assert not [e for _, e in events if e.startswith("vent WATCHDOG")]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_sigterm_or_ctrl_c_of_the_host_vents_and_exits_3(long_files, sig):
    tmp, layout, sched = long_files
    rig, server = serve(tmp)
    try:
        proc = _host(tmp, layout, sched, server.url, tmp / "run.jsonl")
        _wait_for_sets(tmp / "run.jsonl", 20, proc)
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
        assert wait_for(lambda: [e.reason for e in rig.vents()][-2:] == ["HOST", "LINK"])
    finally:
        server.stop()


@pytest.mark.parametrize("fault", [None, "drop:20", "reboot:20"])
def test_against_iab_rig_serve_process(files, fault):
    tmp, layout, sched = files
    rig, url = rig_serve(tmp, "--watchdog", "300 ms", *(["--fault", fault] if fault else []))
    try:
        r = invoke(
            "run-schedule",
            sched,
            "--layout",
            layout.path,
            "--rig",
            url,
            "--key-file",
            tmp / "rig.key",
            "--log",
            tmp / "run.jsonl",
        )
        assert r.exit_code == (3 if fault else 0), (r.stdout, r.stderr)
        time.sleep(0.1)
    finally:
        rig.send_signal(signal.SIGTERM)
        _, err = rig.communicate(timeout=10)
    events = [e for _, e in rig_events(err)]
    vents = [e.split()[1] for e in events if e.startswith("vent ")]
    assert vents[-1] in (("LINK",) if not fault else ("LINK", "BOOT")), events
    if not fault:
        assert vents == ["HOST", "LINK"]
    else:
        assert any(e.startswith(f"fault {fault.split(':')[0]}") for e in events), events
    assert err.decode().strip().endswith("stopped")


def test_rig_serve_creates_the_key_prints_its_url_and_serves(tmp_path):
    from iabcli.rig.driver import open_session
    from iabcli.rig.keyfile import load_key
    from iabcli.rig.transport import open_transport

    env = {"XDG_CONFIG_HOME": str(tmp_path / "cfg")}
    args = ["rig", "serve", "--channels", "4", "--watchdog", "250 ms"]
    proc = IabProcess(args, tmp_path, env=env)
    try:
        url = proc.readline().decode().strip()
        assert url.startswith("socket://127.0.0.1:")
        path = tmp_path / "cfg" / "iab" / "rig.key"
        assert (path.stat().st_mode & 0o777) == 0o600  # created at the default path, 0600
        assert (path.parent.stat().st_mode & 0o777) == 0o700
        s = open_session(open_transport(url), load_key(path), P.SessionLimits((1000,) * 4, 1000))
        assert (s.info.channels, s.info.watchdog_ms) == (4, 250)
        s.close()
        # the default path is shared: run-schedule with no --key-file finds the same key
        layout = write_layout(tmp_path)
        t, p = ramp_schedule(duration_s=0.1)
        sched = write_sched(tmp_path, layout, t, p)
        args = ["run-schedule", sched, "--layout", layout.path, "--rig", url, "--json"]
        r = CliRunner().invoke(app, [str(a) for a in args], env=env)
        assert r.exit_code == 0 and json.loads(r.stdout)["outcome"] == "completed", r.stderr
        time.sleep(0.1)
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    text = err.decode()
    assert f"key created ({path})" in text and "session start link 1" in text
    assert re.search(r"\] vent LINK link 1 closed by the peer", text) and text.strip().endswith(
        "stopped"
    )


@pytest.mark.parametrize(("sig", "host"), [(signal.SIGHUP, None), (signal.SIGINT, "127.0.0.2")])
def test_rig_serve_stops_cleanly_on_hangup_or_ctrl_c(tmp_path, sig, host):
    # loopback by default; any other address (here 127.0.0.2, which is not 127.0.0.1, ::1 or
    # localhost) is served with a warning
    env = {"XDG_CONFIG_HOME": str(tmp_path / "cfg")}
    args = ["rig", "serve", "--channels", "2", *(["--host", host] if host else [])]
    proc = IabProcess(args, tmp_path, env=env)
    try:
        url = proc.readline().decode().strip()
        assert url.startswith(f"socket://{host or '127.0.0.1'}:")
    finally:
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    warning = (
        f"WARNING: listening on {url}, not loopback: anyone who can reach it can attempt to "
        "authenticate"
    )
    assert (err.decode().splitlines()[0] == warning) == (host is not None), err
    assert err.decode().strip().endswith("stopped")


def test_progress_display_draws_on_a_console():
    import io

    from rich.console import Console

    from iabcli.cli._rig_progress import RunProgress

    buf = io.StringIO()
    d = RunProgress(2.0, enabled=True, console=Console(file=buf, force_terminal=True, width=160))
    d({
        "t_s": 1.0, "total_s": 2.0, "phase": "schedule", "frame": 5, "frames": 10,
        "measured_kpa": [12.5, 0.0], "commanded_kpa": [12.0, 0.0], "channel_ids": ("left", None),
        "retries": 0, "crc_errors": 0, "jitter_max_ms": 0.1, "held": False,
    })  # fmt: skip
    d.stop()
    text = buf.getvalue()
    assert "1.00/2.00 s" in text and "left=12.5" in text and "jitter max 0.10 ms" in text


def test_rig_serve_refuses_bad_options(tmp_path):
    r = invoke("rig", "serve", "--fault", "drop")
    assert r.exit_code == 2 and r.stderr.strip() == "--fault: bad fault 'drop' (expected drop:N)"
    r = invoke("rig", "serve", "--channels", "40")
    assert r.exit_code == 2 and "channels must be 1..32" in r.stderr
    bad = tmp_path / "k"
    bad.write_text("nope\n")
    bad.chmod(0o600)
    r = invoke("rig", "serve", "--key-file", bad)
    assert (
        r.exit_code == 2
        and r.stderr.strip() == f"{bad}:1: --key-file: rig key must be 64 hex digits and a newline"
    )


@pytest.mark.parametrize("firmware", [False, True])
@pytest.mark.parametrize(
    ("args", "message"),
    [
        # a watchdog that never fires in practice would let a silent host hold the pressures
        (
            ["--watchdog", "1e9 s"],
            "--watchdog: expected 20 ms to 2 s (got 1e9 s): the rig vents after this long "
            "without a command",
        ),
        (
            ["--watchdog", "5 ms"],
            "--watchdog: expected 20 ms to 2 s (got 5 ms): the rig vents after this long "
            "without a command",
        ),
        (
            ["--limit", "1e12 psi"],
            "--limit: at most 999999 Pa, the largest pressure the protocol carries (got 1e12 psi)",
        ),
        (["--seed", "-1"], "--seed: expected a non-negative integer (got -1)"),
    ],
)
def test_rig_serve_bounds_its_settings_before_serving(args, message, firmware):
    r = invoke("rig", "serve", *(["--firmware"] if firmware else []), *args)
    assert r.exit_code == 2 and r.stderr.strip() == message and r.stdout == ""


def test_rig_serve_names_the_option_a_serving_error_is_about(tmp_path):
    r = invoke("rig", "serve", "--port", "0", "--key-file", tmp_path)  # a folder
    assert r.exit_code == 2
    assert r.stderr.strip() == "--key-file: cannot use the key file (Is a directory)"
    r = invoke("rig", "serve", "--port", "0", "--host", "no-such-host.invalid")
    assert r.exit_code == 2 and r.stderr.startswith(
        "--host: cannot resolve the host 'no-such-host.invalid' ("
    )


def test_realtime_priority_is_restored_or_refused_with_a_warning():
    from iabcli.rig.runner import realtime_priority

    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    warnings = []
    with realtime_priority(True, warnings.append):
        if warnings:
            assert warnings[0].startswith("no real-time priority")
        else:
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before


def test_the_serve_stop_event_can_be_set_from_a_signal_handler_mid_wait():
    from iabcli.cli.rig import SignalEvent

    ev = SignalEvent()
    # a handler runs in the main thread, possibly while that thread is inside wait() holding
    # the event's lock: setting must not need the lock (threading.Event.set would deadlock)
    with ev._cond:
        ev.set()
    assert ev.is_set() and ev.wait(0.0) and ev.wait()
    ev = SignalEvent()
    old = signal.signal(signal.SIGALRM, lambda *_: ev.set())
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.05)
        assert ev.wait(30.0)  # woken by the handler, not by the timeout
        assert not SignalEvent().wait(0.01)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
