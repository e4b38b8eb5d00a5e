"""Red-team review of the rig (issue 10): attacks by a stranger, a flaky link and a dying host,
against a real ``iab rig serve`` process on loopback where possible and against the classes
otherwise. Every test here was written failing against the hole it names, before the fix.

The attacks that held from the start (and are covered by tests/test_rig_attack.py,
tests/test_rig_simrig.py and tests/test_rig_protocol.py) are listed in docs/rig.md.
"""

import contextlib
import os

os.environ.setdefault("MPLBACKEND", "Agg")

import signal
import socket
import threading
import time

import pytest
from rig_fixtures import (
    KEY,
    DirectLink,
    FakeClock,
    IabProcess,
    frame_body,
    ramp_schedule,
    write_layout,
    write_sched,
)

from iabcli.rig import auth as A
from iabcli.rig import driver, simrig
from iabcli.rig import protocol as P
from iabcli.rig.driver import ProtocolViolation, open_session
from iabcli.rig.keyfile import KeyFileError, create_key, load_key
from iabcli.rig.runlog import read_runlog
from iabcli.rig.simrig import MAX_PREAUTH_LINKS, SimRig, SimRigConfig, serving
from iabcli.rig.transport import open_transport

# (getattr: so that this file also runs, and fails, against the code before the fixes)
MAX_EVENTS = getattr(simrig, "MAX_EVENTS", 4096)
VENT_SEQ_RESERVE = getattr(driver, "VENT_SEQ_RESERVE", 16)
LIMITS = P.SessionLimits((50_000,) * 3, 100_000)


def _serve_process(tmp_path, *args, nofile=None):
    """A real ``iab rig serve`` (optionally with a small RLIMIT_NOFILE) and its URL."""
    create_key(tmp_path / "rig.key")

    args = ["rig", "serve", "--key-file", tmp_path / "rig.key", *args]
    proc = IabProcess(args, tmp_path, name="rig", nofile=nofile)
    url = proc.readline().decode().strip()
    assert url.startswith("socket://127.0.0.1:"), proc.stderr_now().decode()
    return proc, url


def _stop(proc):
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    return err.decode()


def _address(url):
    host, port = url[len("socket://") :].rsplit(":", 1)
    return host, int(port)


# -- the rig: a crowd of connections and a flood must not disturb a running session -----------


def test_fd_exhaustion_by_a_crowd_of_connections_does_not_kill_the_rig_or_the_session(tmp_path):
    # Hole: accept() failing with EMFILE raised out of the server loop: the server thread died
    # (its session vented LINK), the process lived on serving nothing.
    proc, url = _serve_process(tmp_path, "--watchdog", "2 s", nofile=16)
    crowd = []
    try:
        s = open_session(open_transport(url), load_key(tmp_path / "rig.key"), LIMITS)
        s.set([1000, 1000, 1000])
        for _ in range(40):  # far more than the rig has descriptors for
            crowd.append(socket.create_connection(_address(url), timeout=2))
            s.read()  # the session keeps working while the crowd arrives
        for c in crowd:
            c.close()
        crowd.clear()
        assert s.read().status.state == P.State.ACTIVE
        s.vent()
        s.close()
        # and the rig still takes a new controller afterwards
        s2 = open_session(open_transport(url), load_key(tmp_path / "rig.key"), LIMITS)
        assert s2.read().status.state == P.State.IDLE
        s2.close()
    finally:
        for c in crowd:
            c.close()
        err = _stop(proc)
    assert "Traceback" not in err, err
    assert err.strip().endswith("stopped"), err
    vents = [line for line in err.splitlines() if "] vent " in line]
    assert [v.split("] vent ")[1].split()[0] for v in vents] == ["HOST", "LINK", "LINK"], vents


def test_a_garbage_flood_on_unauthenticated_links_does_not_starve_the_session(tmp_path):
    # Hole: every pre-auth link's buffered lines were all parsed on every pass of the loop, so
    # a few strangers sending "$\n" at full speed delayed the controller's replies past its
    # retries: a running session failed (link lost, vent) without the attacker holding a key.
    proc, url = _serve_process(tmp_path, "--watchdog", "2 s")
    stop = threading.Event()

    def flood():
        while not stop.is_set():
            try:
                c = socket.create_connection(_address(url), timeout=1)
            except OSError:
                continue
            c.setblocking(False)
            while not stop.is_set():
                try:
                    c.send(b"$\n" * 8192)
                except BlockingIOError:
                    time.sleep(0.0005)
                except OSError:
                    break  # closed by the rig (auth timeout): come back
            c.close()

    threads = [threading.Thread(target=flood) for _ in range(4)]
    try:
        s = open_session(open_transport(url), load_key(tmp_path / "rig.key"), LIMITS)
        s.set([1000, 1000, 1000])
        for t in threads:
            t.start()
        for _ in range(100):
            s.read()  # raises LinkLost if four transmissions in a row go unanswered
            time.sleep(0.01)
        s.vent()
        s.close()
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=5)
        err = _stop(proc)
    vents = [line.split("] vent ")[1].split()[0] for line in err.splitlines() if "] vent " in line]
    assert vents == ["HOST", "LINK"], err[-3000:]


@pytest.mark.parametrize("junk", [b"$\n", P.encode(P.hello("AB" * 16))], ids=["garbage", "hello"])
def test_unauthenticated_input_costs_a_bounded_amount_of_work_per_pass(junk):
    # The same hole, measured: how many lines (garbage, or a storm of valid HELLOs) the rig
    # parses before it answers the controller, with every pre-auth slot full of them.
    clock = FakeClock()
    rig = SimRig(SimRigConfig(channels=3, noise_pa=0.0), KEY, clock=clock)
    link = DirectLink(rig, clock)
    s = open_session(link, KEY, LIMITS, clock=clock)
    others = [rig.open_link("stranger", now=clock.t) for _ in range(MAX_PREAUTH_LINKS)]
    for lid in others:
        with rig.lock:
            rig._links[lid].lines.feed(junk * (P.MAX_BUFFER_BYTES // len(junk)))  # buffered
    before = rig.invalid_frames + rig.valid_frames
    pending = s.prepare(P.read(s._next()))
    rig.receive(link.link, pending.data, clock.t)  # one pass of the firmware
    assert link._take().startswith(b"$%d ACK READ " % pending.frame.seq)
    assert rig.invalid_frames + rig.valid_frames - before <= 1 + MAX_PREAUTH_LINKS * 8


def test_the_rigs_event_record_is_bounded_under_a_connection_storm():
    # Hole: every link open/close and discard appended to an unbounded list (memory grew with
    # every connection a stranger made); the server must still deliver every new event.
    rig = SimRig(SimRigConfig(channels=3), KEY)
    for _ in range(3 * MAX_EVENTS):
        lid = rig.open_link("storm")
        rig.receive(lid, b"$0 HELLO 1 X*0000\n")
        rig.close_link(lid, "gone")
    assert len(rig.events) <= MAX_EVENTS
    assert rig.event_count >= 6 * MAX_EVENTS
    got = rig.events_since(rig.event_count - 2)  # what a server that has seen the rest drains
    assert len(got) == 2 and got[-1].kind == "link" and got[-1].detail.endswith("gone")
    assert len(rig.events_since(0)) == len(rig.events)  # older ones are gone, not replayed


def test_a_stuck_event_log_does_not_stall_the_rig():
    # Hole: the server loop wrote each event to the log itself (stderr of `iab rig serve`); a
    # log reader that stops reading (a full pipe) blocked the loop: no replies, no watchdog,
    # no vent on link loss. (The flood test above hit it: its stderr pipe is never read.)
    gate = threading.Event()
    seen = []

    def stuck(e):
        gate.wait(20)
        seen.append(e)

    with serving(SimRigConfig(channels=3, watchdog_ms=200), KEY, on_event=stuck) as srv:
        s = open_session(open_transport(srv.url), KEY, LIMITS)
        for _ in range(2 * MAX_EVENTS // 100):  # more events than the queue holds
            c = socket.create_connection(_address(srv.url), timeout=2)
            c.sendall(b"$0 HELLO 1 X*0000\n" * 3)
            c.close()
            s.read()
        s.set([1000, 1000, 1000])
        s.close()  # the link closes: the rig vents at once, log or no log
        end = time.monotonic() + 5
        while srv.rig.snapshot()["session"] and time.monotonic() < end:
            time.sleep(0.01)
        assert [e.reason for e in srv.rig.vents()] == ["LINK"]
        gate.set()
    assert seen and seen[0].kind == "link"


def test_a_failing_event_log_does_not_stop_the_rig():
    # A log that raises (stderr closed: EPIPE) must cost log lines, not the rig.
    def broken(e):
        raise BrokenPipeError(32, "Broken pipe")

    with serving(SimRigConfig(channels=3), KEY, on_event=broken) as srv:
        s = open_session(open_transport(srv.url), KEY, LIMITS)
        s.set([1000, 1000, 1000])
        assert s.read().status.state == P.State.ACTIVE
        s.vent()
        s.close()
        assert srv.error is None


def test_a_dead_server_loop_ends_rig_serve_with_exit_1(tmp_path, monkeypatch):
    # Hole: any exception in the server thread left `iab rig serve` running with no server.
    from iabcli.rig import simrig

    def boom(self, sel):
        raise RuntimeError("injected")

    monkeypatch.setattr(simrig.RigServer, "_accept", boom)
    stop = threading.Event()
    ready = []
    from iabcli.errors import RuntimeFault

    with pytest.raises(RuntimeFault, match="rig server stopped: RuntimeError: injected"):
        th = threading.Timer(5.0, stop.set)
        th.start()
        try:
            simrig.serve(
                SimRigConfig(channels=3),
                tmp_path / "rig.key",
                on_ready=lambda info: (ready.append(info), _poke(info.url)),
                on_event=lambda e: None,
                stop=stop,
            )
        finally:
            th.cancel()
    assert ready and not stop.is_set()  # it ended by itself, not by the 5 s timer


# -- the host -----------------------------------------------------------------------------------


def _poke(url):
    with contextlib.suppress(OSError):  # the listener may already be gone
        socket.create_connection(_address(url), timeout=1).close()


class Injecting:
    """A DirectLink that, once, puts ``forged(seq)`` before the rig's answer to command ``seq``."""

    def __init__(self, link, forged, at_seq):
        self.link, self.forged, self.at_seq = link, forged, at_seq
        self.done = False
        self.last_seq = None

    def write(self, data):
        line = data.strip(b"\n")
        if line:
            self.last_seq = int(line[1:].split(b" ", 1)[0])
        self.link.write(data)

    def read(self, timeout_s):
        out = self.link.read(timeout_s)
        if not self.done and self.last_seq == self.at_seq:
            self.done = True
            return self.forged(self.at_seq) + out
        return out

    def close(self):
        self.link.close()


def _crc_frame(seq, verb, *fields):
    body = " ".join([str(seq), verb, *fields]).encode()
    return b"$" + body + b"*%04X\n" % P.crc16(body)


@pytest.mark.parametrize(
    "forged",
    [
        lambda seq: _crc_frame(seq, "HELLO", "2", "00" * 16),  # CRC-only: no MAC at all
        lambda seq: _crc_frame(seq, "AUTH", "3", "1", "1", "1", "1", "AB" * 32),
        lambda seq: _crc_frame(seq, "CHALLENGE", "2", "00" * 16),
    ],
    ids=["hello", "auth", "challenge"],
)
def test_an_unauthenticated_frame_is_never_taken_for_a_reply(forged):
    # Hole: a CRC-only frame (HELLO/AUTH, which anyone can compute) carrying the outstanding
    # seq was taken for the reply; the host then raised a protocol violation and vented. Now
    # it is an invalid frame (spec §10: a reply that fails its MAC check), and the real reply
    # is used.
    clock = FakeClock()
    rig = SimRig(SimRigConfig(channels=3, noise_pa=0.0), KEY, clock=clock)
    link = Injecting(DirectLink(rig, clock), forged, at_seq=3)
    s = open_session(link, KEY, LIMITS, clock=clock)
    s.set([1000, 1000, 1000])  # seq 2
    ack = s.read()  # seq 3: the forged frame comes first
    assert ack.seq == 3 and ack.status.state == P.State.ACTIVE
    assert s.stats.frame_errors == 1


def test_the_host_reflecting_its_own_auth_does_not_abort_the_handshake():
    # The reflection of the host's own AUTH (seq 1, a valid CRC) before the ACK AUTH.
    clock = FakeClock()
    rig = SimRig(SimRigConfig(channels=3, noise_pa=0.0), KEY, clock=clock)
    inner = DirectLink(rig, clock)
    sent = []

    class Reflect(Injecting):
        def write(self, data):
            sent.append(data.strip(b"\n"))
            super().write(data)

    link = Reflect(inner, lambda seq: sent[-1] + b"\n", at_seq=1)
    s = open_session(link, KEY, LIMITS, clock=clock)
    assert s.info.limits_pa == LIMITS.limits_pa and s.stats.frame_errors == 1


def test_seq_exhaustion_still_leaves_seqs_for_the_vent():
    # Hole: at seq 2^32-1 every command, VENT included, raised before it was sent: a session
    # that ran out of seqs could not vent.
    clock = FakeClock()
    rig = SimRig(SimRigConfig(channels=3, noise_pa=0.0), KEY, clock=clock)
    s = open_session(DirectLink(rig, clock), KEY, LIMITS, clock=clock)
    s.seq = P.SEQ_MAX - VENT_SEQ_RESERVE - 1
    assert s.set([1000, 1000, 1000]).status.state == P.State.ACTIVE
    with pytest.raises(ProtocolViolation, match="sequence numbers"):
        s.read()
    for _ in range(VENT_SEQ_RESERVE):
        ack = s.vent()
        assert ack.status.state == P.State.VENTED
    assert ack.seq == P.SEQ_MAX  # the last one the protocol allows, accepted by the rig
    with pytest.raises(ProtocolViolation):
        s.vent()


def test_sighup_of_the_host_and_signals_during_its_vent_still_vent_and_exit_3(tmp_path):
    # Hole: SIGHUP (the terminal of the operator closing) killed the host without a VENT, a
    # fault record or a summary (on a serial line the rig then waits for its watchdog).
    layout = write_layout(tmp_path)
    t, p = ramp_schedule(duration_s=1.5, slope_kpa_s=(5.0, -2.0, 10.0))
    sched = write_sched(tmp_path, layout, t, p)
    create_key(tmp_path / "rig.key")
    rig_key = load_key(tmp_path / "rig.key")
    with serving(SimRigConfig(channels=8), rig_key) as server:
        log = tmp_path / "run.jsonl"
        args = [
            "run-schedule", sched, "--layout", layout.path, "--rig", server.url,
            "--key-file", tmp_path / "rig.key", "--log", log,
        ]  # fmt: skip
        proc = IabProcess(args, tmp_path, name="host")  # a real process, forked: no start-up
        end = time.monotonic() + 30
        while not (log.exists() and log.read_text().count('"verb":"SET"') >= 30):
            assert proc.poll() is None and time.monotonic() < end, proc.stderr_now().decode()
            time.sleep(0.005)
        proc.send_signal(signal.SIGHUP)
        while "VENT" not in log.read_text() and proc.poll() is None:
            time.sleep(0.001)
        proc.send_signal(signal.SIGTERM)  # while it vents: must not stop the vent
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
        assert proc.returncode == 3, err
        assert (
            err.decode()
            .strip()
            .endswith("interrupted by SIGHUP; all channels vented (vent confirmed)")
        )
        recs = read_runlog(log)
        assert recs[-1]["outcome"] == "interrupted" and recs[-2]["confirmed"]
        reasons = [e.reason for e in server.rig.vents()]
        assert reasons[0] == "HOST", reasons


def test_a_signal_during_the_handshake_vents_and_sends_no_set(tmp_path):
    from iabcli.errors import RigFault
    from iabcli.rig.runlog import RunLog
    from iabcli.rig.runner import run_session

    layout = write_layout(tmp_path)
    t, p = ramp_schedule(duration_s=0.2)
    sched = write_sched(tmp_path, layout, t, p)
    from iabcli.layout.schedule import read_schedule

    schedule = read_schedule(sched, layout)
    clock = FakeClock()
    rig = SimRig(SimRigConfig(channels=3, noise_pa=0.0), KEY, clock=clock)
    link = DirectLink(rig, clock)
    write = link.write

    def hup_on_auth(data):
        if b" AUTH " in data:
            signal.raise_signal(signal.SIGHUP)
        write(data)

    link.write = hup_on_auth
    from iabcli.rig.driver import RigSession

    session = RigSession(link, clock=clock)
    with RunLog(tmp_path / "run.jsonl") as log, pytest.raises(RigFault, match="SIGHUP"):
        run_session(session, KEY, layout, schedule, log=log, clock=clock, sleep=clock.sleep)
    verbs = [frame_body(raw)[1] for _, raw in rig.received]
    assert "SET" not in verbs and verbs[-1] == "VENT", verbs
    assert signal.getsignal(signal.SIGHUP) is signal.SIG_DFL  # restored


# -- the key file -------------------------------------------------------------------------------


def test_a_fifo_at_the_key_path_is_refused_without_blocking(tmp_path):
    # Hole: open() of a FIFO blocks until a writer comes: the host (or the rig) hung forever.
    path = tmp_path / "rig.key"
    os.mkfifo(path, 0o600)
    result = []
    th = threading.Thread(target=lambda: result.append(_try(load_key, path)), daemon=True)
    th.start()
    th.join(timeout=5)
    if th.is_alive():
        with open(path, "wb"):  # unblock it, then fail
            pass
        pytest.fail("load_key blocked on a FIFO")
    assert isinstance(result[0], KeyFileError) and "not a regular file" in str(result[0])


def _try(fn, *args):
    try:
        return fn(*args)
    except Exception as exc:
        return exc


def test_a_key_file_owned_by_someone_else_is_refused(tmp_path, monkeypatch):
    # Hole: only the mode was checked. A root-run rig or host read a 0600 key that another user
    # had planted (that user knows the key and can drive the rig).
    path = tmp_path / "rig.key"
    create_key(path)
    if os.geteuid() == 0:
        os.chown(path, 65534, 65534)
    else:
        monkeypatch.setattr(os, "geteuid", lambda: os.stat(path).st_uid + 1)
    with pytest.raises(KeyFileError, match="owned by uid"):
        load_key(path)
    with pytest.raises(KeyFileError, match="owned by uid"):
        create_key(path)


def test_a_key_in_a_directory_others_can_write_is_refused(tmp_path):
    # Hole: whoever can write the key's directory can swap the file for their own key.
    d = tmp_path / "open"
    d.mkdir()
    path = d / "rig.key"
    create_key(path)
    os.chmod(d, 0o777)
    with pytest.raises(KeyFileError, match=r"directory .* writable by group or others"):
        load_key(path)
    with pytest.raises(KeyFileError, match=r"directory .* writable by group or others"):
        create_key(d / "new.key")
    assert not (d / "new.key").exists()
    os.chmod(d, 0o1777)  # sticky, like /tmp: others cannot replace our file
    assert len(load_key(path)) == A.KEY_BYTES


def test_symlinks_at_the_key_path_are_refused_and_their_target_untouched(tmp_path):
    target = tmp_path / "theirs.key"
    create_key(target)
    before = target.read_bytes()
    link = tmp_path / "iab" / "rig.key"
    link.parent.mkdir(mode=0o700)
    link.symlink_to(target)
    for fn in (load_key, create_key):
        with pytest.raises(KeyFileError, match="symbolic link"):
            fn(link)
    assert target.read_bytes() == before


def test_a_half_written_key_is_never_read(tmp_path, monkeypatch):
    # Race: `iab rig serve` creating the key while a host starts. The file appears only whole
    # (written under a temporary name, then linked into place).
    path = tmp_path / "rig.key"
    seen = []
    real_write = os.write

    def spy(fd, data):
        seen.append(path.exists())
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", spy)
    key, created = create_key(path)
    assert created and seen == [False]
    assert load_key(path) == key
    assert [p.name for p in tmp_path.iterdir()] == ["rig.key"]  # no temporary left behind


# -- held from the start (kept as regression tests) ---------------------------------------------


def _session_on_a_class_rig(limit_pa=120_000):
    clock = FakeClock()
    rig = SimRig(SimRigConfig(channels=3, noise_pa=0.0, limit_pa=limit_pa), KEY, clock=clock)
    link = DirectLink(rig, clock)
    return rig, link, open_session(link, KEY, LIMITS, clock=clock)


def _raw_command(s, seq, verb, *fields):
    body = " ".join([str(seq), verb, *fields]).encode()
    return b"$" + body + b"*" + P.frame_mac(s.session_key, P.Sender.HOST, body) + b"\n"


def _exchange(rig, link, data):
    rig.receive(link.link, data, link.clock.t)
    return link._take()


@pytest.mark.parametrize(
    ("fields", "nak"),
    [
        (("1000",) * 4, "ARGS 3"),  # N + 1 fields
        (("1000",) * 2, "ARGS 3"),
        (("-1", "0", "0"), "RANGE 0"),
        (("0", "50001", "0"), "RANGE 1"),  # the session's limit, below the rig's 120 kPa
        (("0", "0", "999999"), "RANGE 2"),
        (("0", "0", "1000000"), "ARGS 2"),  # 7 digits: not a protocol pressure
        (("NAN", "0", "0"), "ARGS 0"),
        (("0", "inf", "0"), "ARGS 1"),
        (("0", "0", "-inf"), "ARGS 2"),
        (("+5", "0", "0"), "ARGS 0"),
        (("1e3", "0", "0"), "ARGS 0"),
        (("0x10", "0", "0"), "ARGS 0"),
        (("07", "0", "0"), "ARGS 0"),
        (("1.5", "0", "0"), "ARGS 0"),
        (("1000", "1000", "1_000"), "ARGS 2"),
    ],
)
def test_malformed_or_out_of_range_set_fields_are_nakked_and_nothing_applied(fields, nak):
    rig, link, s = _session_on_a_class_rig()
    out = _exchange(rig, link, _raw_command(s, 2, "SET", *fields))
    assert out.startswith(b"$2 NAK SET " + nak.encode() + b"*"), out
    assert rig.setpoint_pa.tolist() == [0.0] * 3 and rig.state == P.State.IDLE


@pytest.mark.parametrize(
    "mangle",
    [
        lambda f: f.lower().replace(b"read", b"READ"),  # lower-case hex digits
        lambda f: f[:-9] + b"\n",  # truncated MAC
        lambda f: f[:-1] + b" \n",  # trailing space
        lambda f: f[:-1] + b"\r\r\n",  # two CRs
        lambda f: b" " + f,  # leading space
        lambda f: f.replace(b" READ", b"  READ"),  # doubled space (MAC recomputed below)
        lambda f: f.replace(b"*", b"**"),
        lambda f: f[: f.index(b"*") + 1] + b"%04X\n" % P.crc16(f[1 : f.index(b"*")]),  # CRC
    ],
    ids=["lower", "truncated", "trailing-space", "cr-cr", "leading-space", "space", "star", "crc"],
)
def test_mac_tricks_are_discarded_silently(mangle):
    rig, link, s = _session_on_a_class_rig()
    good = _raw_command(s, 2, "READ")
    bad = mangle(good)
    if b"  READ" in bad:
        body = b"2  READ"
        bad = b"$" + body + b"*" + P.frame_mac(s.session_key, P.Sender.HOST, body) + b"\n"
    assert _exchange(rig, link, bad) == b""
    assert _exchange(rig, link, good).startswith(b"$2 ACK READ ")  # the real one still works


def test_seq_at_the_top_of_its_range_and_beyond():
    rig, link, s = _session_on_a_class_rig()
    top = P.SEQ_MAX
    assert _exchange(rig, link, _raw_command(s, top + 1, "READ")) == b""  # not a valid frame
    assert _exchange(rig, link, _raw_command(s, top, "READ")).startswith(b"$%d ACK" % top)
    assert _exchange(rig, link, _raw_command(s, top, "READ")).startswith(b"$%d ACK" % top)
    for seq in (top - 1, 2, 0):
        assert _exchange(rig, link, _raw_command(s, seq, "VENT")) == b""  # stale: silence
    assert rig.state == P.State.IDLE


def test_a_host_frame_reflected_to_the_host_or_a_rig_frame_replayed_to_the_rig_is_refused():
    rig, link, s = _session_on_a_class_rig()
    host_frame = _raw_command(s, 2, "READ")
    with pytest.raises(P.FrameError, match="MAC mismatch"):
        P.decode_line(host_frame[:-1], s.session_key, P.Sender.RIG)  # as the host sees it
    reply = _exchange(rig, link, host_frame)
    assert _exchange(rig, link, reply.replace(b"$2 ACK", b"$3 ACK")) == b""
    assert _exchange(rig, link, reply) == b""  # a rig frame sent to the rig: wrong direction
