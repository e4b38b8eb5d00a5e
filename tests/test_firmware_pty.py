"""The firmware's controller behind a real pseudo-terminal (firmware/iabfw_host/ptyrig.py),
driven through pyserial by a minimal host written here from the spec (``hmac``/``hashlib``):
the fault matrix as the firmware sees it (link loss, host SIGKILL, stranger, over-limit SET,
stuck valve, failed sensor, surging regulator, hung interpreter, silence, garbage)."""

import contextlib
import hashlib
import hmac
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import serial
from rig_fixtures import wait_for

REPO = Path(__file__).resolve().parent.parent
sys.path.append(str(REPO / "firmware"))

from iabfw import codec as C  # noqa: E402
from iabfw_host.ptyrig import PtyRig, PtyRigConfig, parse_fault  # noqa: E402

KEY = bytes(range(32))


class Host:
    """A minimal protocol-v2 host: stop-and-wait, no retries (the tests want to see silence)."""

    def __init__(self, path, key=KEY, timeout_s=0.3):
        self.ser = serial.Serial(path, 115200, timeout=timeout_s)
        self.key = key
        self.ks = None
        self.seq = 1

    def close(self):
        self.ser.close()

    def _crc(self, body):
        return f"${body}*{C.crc16(body.encode()):04X}\n".encode()

    def _mac(self, body, d=b"H"):
        tag = hmac.new(self.ks, d + body.encode(), hashlib.sha256).digest()[:16].hex().upper()
        return f"${body}*{tag}\n".encode()

    def exchange(self, data):
        self.ser.write(data)
        return self.ser.readline()

    def handshake(self, n=3, lims=(50000, 50000, 50000), rate=100000, key=None):
        hn = os.urandom(16).hex().upper()
        ch = self.exchange(b"\n" + self._crc(f"0 HELLO 2 {hn}"))
        if not ch:
            return None
        rn = ch.decode().split()[3].split("*")[0]
        prefix = f"1 AUTH {n} {' '.join(map(str, lims))} {rate}"
        msg = b"\0".join([b"iab-rig-v2-auth", rn.encode(), hn.encode(), prefix.encode()])
        tag = hmac.new(key or self.key, msg, hashlib.sha256).hexdigest().upper()
        self.ks = hmac.new(
            self.key, b"\0".join([b"iab-rig-v2-session", rn.encode(), hn.encode()]), hashlib.sha256
        ).digest()
        reply = self.exchange(self._crc(f"{prefix} {tag}"))
        if not reply:
            return None
        body, mac = reply.decode().strip()[1:].split("*")
        assert mac == self._mac(body, b"R").decode().strip().split("*")[1]  # mutual auth
        self.seq = 1
        return body.split()

    def command(self, text):
        self.seq += 1
        reply = self.exchange(self._mac(f"{self.seq} {text}"))
        if not reply:
            return None
        body, mac = reply.decode().strip()[1:].split("*")
        assert mac == self._mac(body, b"R").decode().strip().split("*")[1]
        return body.split()


def status(words):
    """(state, reason, measured Pa) of a status block."""
    n = int(words[6])
    return words[4], words[5], [None if w == "NAN" else int(w) for w in words[7 : 7 + n]]


def rig_with(*faults, **cfg):
    cfg.setdefault("channels", 3)
    return PtyRig(KEY, PtyRigConfig(faults=tuple(parse_fault(f) for f in faults), **cfg)).start()


def vents(rig):
    return [(e.t, e.reason) for e in rig.events if e.kind == "vent"]


def hold(host, setpoints, seconds):
    end = time.monotonic() + seconds
    words = None
    while time.monotonic() < end:
        words = host.command("SET " + " ".join(map(str, setpoints)))
        time.sleep(0.01)
    return words


def test_clean_session_tracks_setpoints_and_vents_through_the_pty():
    rig = rig_with(noise_pa=0.0)
    host = Host(rig.path)
    try:
        ack = host.handshake()
        assert ack[:3] == ["1", "ACK", "AUTH"] and ack[3].startswith("iab-fw-1.0")
        assert ack[6:] == ["3", "50000", "50000", "50000", "100000"]
        hold(host, (20000, 30000, 10000), 0.8)
        state, reason, m = status(host.command("READ"))
        assert (state, reason) == ("ACTIVE", "NONE")
        # first-order regulator lag tau = 50 ms, slew <= 100 kPa/s: settled well within 1 kPa
        assert all(abs(a - b) < 1000 for a, b in zip(m, (20000, 30000, 10000), strict=True)), m
        assert not any(rig.plant.exhaust_open)
        state, reason, _ = status(host.command("VENT"))
        assert (state, reason) == ("VENTED", "HOST") and rig.vented()
        assert wait_for(lambda: max(status(host.command("READ"))[2]) < 1000, 1.0)
        assert host.command("SET 1 1 1")[1:] == ["NAK", "SET", "VENTED", "HOST"]
    finally:
        host.close()
        rig.stop()


def test_over_limit_set_is_refused_by_the_firmware():
    rig = rig_with()
    host = Host(rig.path)
    try:
        host.handshake(lims=(50000, 40000, 50000))
        assert host.command("SET 10000 40001 0")[1:] == ["NAK", "SET", "RANGE", "1"]
        assert host.command("SET 10000 40000 0")[1:3] == ["ACK", "SET"]
        time.sleep(0.05)
        assert rig.plant.u[1] <= 40000
    finally:
        host.close()
        rig.stop()


def test_closing_the_port_vents_at_once():
    rig = rig_with()
    host = Host(rig.path)
    try:
        host.handshake()
        hold(host, (20000, 20000, 20000), 0.2)
        assert not rig.vented()
        t_close = time.monotonic()
        host.close()
        assert wait_for(rig.vented, 1.0)
        t_vent, reason = vents(rig)[-1]
        assert reason == "LINK" and t_vent - t_close < 0.15
    finally:
        rig.stop()


HOST_SCRIPT = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_firmware_pty import Host
    h = Host({path!r})
    h.handshake()
    print("active", flush=True)
    while True:
        h.command("SET 20000 20000 20000")
        time.sleep(0.01)
    """
)


def test_sigkill_of_the_host_vents_on_the_hang_up_not_the_watchdog():
    rig = rig_with(watchdog_ms=1000)
    try:
        code = HOST_SCRIPT.format(tests=str(REPO / "tests"), path=rig.path)
        proc = subprocess.Popen(
            [sys.executable, "-c", code], stdout=subprocess.PIPE, cwd=REPO, env={**os.environ}
        )
        assert proc.stdout.readline().strip() == b"active"
        assert wait_for(lambda: not rig.vented(), 2.0)
        time.sleep(0.1)
        t_kill = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=5)
        assert wait_for(rig.vented, 1.0)
        t_vent, reason = vents(rig)[-1]
        assert reason == "LINK" and t_vent - t_kill < 0.15  # not the 1000 ms watchdog
    finally:
        rig.stop()


def test_a_stranger_on_the_line_never_moves_a_valve():
    rig = rig_with(watchdog_ms=5000)  # the stranger's silent replies take a while
    host = Host(rig.path)
    stranger = serial.Serial(rig.path, 115200, timeout=0.2)
    try:
        host.handshake()
        hold(host, (20000, 20000, 20000), 0.1)
        # the exact last frame again is a retransmission: the cached reply, nothing executed
        executed = rig.ctl.session.deadline
        stranger.write(host._mac(f"{host.seq} SET 20000 20000 20000"))
        assert stranger.readline().split(b" ")[:3] == [f"${host.seq}".encode(), b"ACK", b"SET"]
        assert rig.ctl.session.deadline == executed
        # older replays, guessed MACs, v1 frames: silence
        for junk in (
            host._mac(f"{host.seq - 1} SET 20000 20000 20000"),
            host._mac(f"{host.seq + 50} SET 49000 49000 49000").replace(b"*", b"*0", 1)[:-2]
            + b"\n",
            b"$0 HELLO 1 1A2B3C4D*33B2\n",
            b"$5 SET 49000 49000 49000*0000\n",
        ):
            stranger.write(junk)
            assert stranger.readline() == b""
        assert rig.ctl.session is not None and max(rig.plant.u) <= 20000
        assert host.command("READ")[1] == "ACK"  # the session was not disturbed
        # a stranger's HELLO on the same serial line is indistinguishable from the host
        # restarting: the firmware vents (NEWSESSION) and answers a challenge; without the key
        # its AUTH is refused silently, and the old session is gone (the host sees silence)
        other = Host(rig.path)
        assert other.handshake(key=bytes(32)) is None
        assert rig.vented() and vents(rig)[-1][1] == "NEWSESSION"
        assert host.command("SET 20000 20000 20000") is None
        assert rig.vented() and rig.ctl.session is None
        other.close()
    finally:
        stranger.close()
        host.close()
        rig.stop()


def test_stuck_regulator_still_vents():
    rig = rig_with("stuck:8:1")
    host = Host(rig.path)
    try:
        host.handshake()
        hold(host, (20000, 20000, 20000), 0.3)
        hold(host, (30000, 30000, 30000), 0.5)
        _, _, m = status(host.command("READ"))
        assert abs(m[0] - 30000) < 1000 and m[1] < 25000  # channel 1 stuck near where it froze
        host.command("VENT")
        # venting also closes the supply valve, so a stuck regulator cannot feed the bladder
        assert wait_for(lambda: max(status(host.command("READ"))[2]) < 1000, 1.0)
    finally:
        host.close()
        rig.stop()


def test_failed_sensor_vents_with_reason_sensor():
    rig = rig_with("sensor:8:2")
    host = Host(rig.path)
    try:
        host.handshake()
        hold(host, (20000, 20000, 20000), 0.3)
        state, reason, m = status(host.command("READ"))
        assert (state, reason) == ("VENTED", "SENSOR") and m[2] is None and rig.vented()
        assert [r for _, r in vents(rig)][-1] == "SENSOR"
    finally:
        host.close()
        rig.stop()


def test_surging_regulator_is_caught_by_the_rig_side_over_pressure_vent():
    rig = rig_with("surge:8:0", noise_pa=0.0)
    host = Host(rig.path)
    try:
        host.handshake(lims=(40000, 40000, 40000))
        hold(host, (20000, 20000, 20000), 0.6)  # the host keeps asking for 20 kPa
        state, reason, m = status(host.command("READ"))
        assert (state, reason) == ("VENTED", "OVERPRESSURE") and rig.vented()
        ev = [e for e in rig.events if e.kind == "vent"][-1]
        assert "channel 0" in ev.detail
        # it vented after > 50 ms above 45 kPa, before the relief valve (125 kPa) had to act
        assert max(m) < 100000
    finally:
        host.close()
        rig.stop()


def test_hung_interpreter_is_reset_by_the_hardware_watchdog_and_boots_vented():
    rig = rig_with("stall:8:2", wdt_ms=300)
    host = Host(rig.path)
    try:
        host.handshake()
        boot_id = rig.ctl.boot_id
        hold(host, (20000, 20000, 20000), 0.3)
        assert wait_for(lambda: rig.boots == 2, 3.0)
        assert rig.vented() and rig.ctl.boot_id != boot_id and rig.ctl.session is None
        kinds = [(e.kind, e.reason) for e in rig.events]
        assert ("fault", "stall") in kinds and ("boot", "RESET") in kinds
        assert kinds[-1] == ("vent", "BOOT")
        reset = next(e for e in rig.events if e.kind == "boot")
        stall = next(e for e in rig.events if e.kind == "fault")
        assert 0.29 < reset.t - stall.t < 1.0  # the WDT's 300 ms, not the 2 s hang
        host2 = Host(rig.path)
        assert host2.handshake()[4] == rig.ctl.boot_id  # a new session reports the new boot
        host2.close()
    finally:
        host.close()
        rig.stop()


def test_silence_fires_the_watchdog():
    rig = rig_with(watchdog_ms=200)
    host = Host(rig.path)
    try:
        host.handshake()
        host.command("SET 10000 10000 10000")
        t0 = time.monotonic()
        assert wait_for(rig.vented, 1.0)
        assert vents(rig)[-1][1] == "WATCHDOG" and 0.19 < vents(rig)[-1][0] - t0 < 0.6
        assert host.command("READ") is None  # session over: K_s forgotten
    finally:
        host.close()
        rig.stop()


def test_garbage_is_bounded_and_the_line_resynchronises():
    rig = rig_with(watchdog_ms=5000)
    host = Host(rig.path, timeout_s=1.0)
    try:
        host.handshake()
        junk = bytes(range(256)).replace(b"\n", b"") * 64  # every byte value but LF
        for _ in range(16):  # 260 kB without a line end
            host.ser.write(junk)
            assert rig.link.lines.pending < C.MAX_LINE
        host.ser.flush()
        assert wait_for(lambda: rig.link.lines.errors >= 1)
        host.ser.write(b"\n")  # the LF ends the discarded line
        assert host.command("HEARTBEAT")[1] == "ACK"
        assert rig.link.lines.pending == 0 and rig.ctl.session.state == "IDLE"
    finally:
        host.close()
        rig.stop()


@pytest.mark.parametrize("attack", ["stranger:10", "replay:10"])
def test_injected_stranger_and_replay_execute_nothing(attack):
    rig = rig_with(attack, watchdog_ms=2000)
    host = Host(rig.path)
    try:
        host.handshake()
        hold(host, (20000, 20000, 20000), 0.4)
        assert ("fault", attack.split(":")[0]) in [(e.kind, e.reason) for e in rig.events]
        assert rig.ctl.session is not None and rig.ctl.state() == ("ACTIVE", "NONE")
        assert max(rig.plant.u) <= 20000 and rig.ctl.discarded >= 5
        assert host.command("READ")[1] == "ACK"
    finally:
        host.close()
        rig.stop()


def test_fault_syntax():
    assert parse_fault("stall:3:0.5").seconds == 0.5 and parse_fault("crc:2").count is None
    for bad, msg in (
        ("melt:1", "unknown fault 'melt'"),
        ("drop", "expected drop:N"),
        ("stuck:0", "expected an integer N >= 1"),
        ("stall:1:-1", "expected seconds > 0"),
    ):
        with pytest.raises(ValueError, match=msg):
            parse_fault(bad)
    with pytest.raises(ValueError, match=r"channel 5 outside 0\.\.2"):
        PtyRigConfig(channels=3, faults=(parse_fault("sensor:1:5"),))


# ---------------------------------------------------------------------------------------------
# The same checks against a real board (skipped unless IAB_FIRMWARE_DEVICE names its protocol
# port; see docs/firmware.md). They use only low pressures and end vented.


@pytest.fixture
def board():
    device = os.environ.get("IAB_FIRMWARE_DEVICE")
    if not device:
        pytest.skip("no board: set IAB_FIRMWARE_DEVICE=/dev/ttyACM1 (docs/firmware.md)")
    key = bytes.fromhex(os.environ.get("IAB_FIRMWARE_KEY", KEY.hex()))
    host = Host(device, key=key)
    yield host
    with contextlib.suppress(Exception):
        host.command("VENT")
    host.close()


def test_board_session_limits_and_vent(board):
    ack = board.handshake(n=1, lims=(5000,), rate=20000)
    assert ack is not None, "no ACK AUTH: wrong key, or not the protocol port"
    assert board.command("SET 5001")[1:] == ["NAK", "SET", "RANGE", "0"]
    hold(board, (3000,), 1.0)
    _, _, m = status(board.command("READ"))
    assert abs(m[0] - 3000) < 1000
    assert status(board.command("VENT"))[:2] == ("VENTED", "HOST")
    assert wait_for(lambda: status(board.command("READ"))[2][0] < 500, 2.0)


def test_board_silence_fires_the_watchdog(board):
    ack = board.handshake(n=1, lims=(5000,), rate=20000)
    watchdog_s = int(ack[5]) / 1000
    board.command("SET 2000")
    time.sleep(watchdog_s + 0.1)
    assert board.command("READ") is None  # the session ended vented; K_s forgotten
