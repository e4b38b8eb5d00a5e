"""The session driver: handshake, ACK/NAK, retries with the same sequence number, logging order."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest

from iabcli.rig import protocol as P
from iabcli.rig.driver import FrameErrorsExceeded, LinkLost, NakError, RigSession
from iabcli.rig.runlog import RunLog
from iabcli.rig.simrig import Fault, RigServer, SimRig, SimRigConfig
from iabcli.rig.transport import open_transport


class FakeTransport:
    """Scripted rig: ``replies`` is a list of callables frame -> bytes, one per transmission."""

    def __init__(self, replies):
        self.replies = list(replies)
        self.written = []
        self._pending = b""

    def write(self, data):
        self.written.append(data)
        if data.strip():
            frame = P.decode_line(data.strip(b"\n"))
            self._pending += self.replies.pop(0)(frame)

    def read(self, timeout_s):
        out, self._pending = self._pending, b""
        return out

    def close(self):
        pass


def ack_read(frame):
    return P.encode(P.ack_status(frame.seq, frame.verb, P.Status(1, P.ACTIVE, "NONE", (0.0,))))


def silent(frame):
    return b""


def garbled(frame):
    good = ack_read(frame)
    return good[:-3] + (b"0" if good[-3:-2] != b"0" else b"1") + good[-2:]


def session(replies, **kw):
    kw.setdefault("reply_timeout_s", 0.01)
    return RigSession(FakeTransport(replies), log=RunLog(None), **kw)


def test_retry_resends_identical_bytes_with_the_same_seq():
    s = session([silent, silent, ack_read])
    s.seq = 41
    ack = s.read()
    assert ack.seq == 42
    frames = list(s.transport.written)
    assert frames[0] == P.encode(P.read(42))
    assert frames[1] == frames[2] == b"\n" + P.encode(P.read(42))  # LF flushes a partial line
    assert (s.stats.retries, s.stats.timeouts, s.stats.transmissions) == (2, 2, 3)


def test_every_transmission_is_logged_before_it_is_sent():
    s = session([silent, ack_read])
    order = []
    real_write = s.transport.write
    s.log.write = (lambda f: lambda event, **kw: (order.append(event), f(event, **kw))[1])(
        s.log.write
    )
    s.transport.write = lambda data: (order.append("WIRE"), real_write(data))
    s.read()
    assert order == ["command", "WIRE", "timeout", "command", "WIRE", "ack"]
    cmds = [r for r in s.log.records if r["event"] == "command"]
    assert [c["attempt"] for c in cmds] == [1, 2] and cmds[0]["frame"] == cmds[1]["frame"]


def test_gives_up_after_retries_and_raises_link_lost():
    s = session([silent] * 4, retries=3)
    with pytest.raises(LinkLost, match=r"no reply to READ \(seq 1\) after 4 attempts"):
        s.read()


def test_garbled_reply_is_retried_at_once_and_counted():
    s = session([garbled, ack_read], reply_timeout_s=5.0)
    assert s.read().seq == 1
    assert s.stats.frame_errors == 1 and s.stats.timeouts == 0 and s.stats.retries == 1


def test_too_many_invalid_frames_fault_the_session():
    s = session([garbled] * 3, max_frame_errors=2, reply_timeout_s=5.0)
    with pytest.raises(FrameErrorsExceeded, match="3 invalid frames"):
        s.read()


def test_stale_reply_with_another_seq_is_never_taken_for_the_answer():
    def stale_then_good(frame):
        return P.encode(
            P.ack_status(frame.seq - 1, frame.verb, P.Status(1, P.ACTIVE, "NONE", (0.0,)))
        ) + ack_read(frame)

    s = session([stale_then_good])
    s.seq = 5
    assert s.read().seq == 6 and s.stats.stale_replies == 1


def test_nak_raises_with_code():
    s = session([lambda f: P.encode(P.nak(f.seq, f.verb, "RANGE", "2"))])
    with pytest.raises(NakError, match="NAK RANGE 2") as exc:
        s.set([1, 2, 3])
    assert exc.value.nak.code_number == 3


@pytest.fixture
def server():
    rig = SimRig(SimRigConfig(channels=4, watchdog_ms=300, noise_pa=0.0))
    with RigServer(rig) as srv:
        yield srv


def live(server, **kw):
    return RigSession(open_transport(server.url), log=RunLog(None), **kw)


def test_handshake_and_commands_against_the_simulated_rig(server):
    s = live(server)
    try:
        info = s.hello()
        assert (info.channels, info.watchdog_ms, info.limits_pa[0]) == (4, 300, 50000)
        assert s.set([1000, 0, 0, 2000]).status.state == P.ACTIVE
        assert s.heartbeat().verb == P.HEARTBEAT
        assert s.read().status.uptime_ms >= 0
        v = s.vent()
        assert v.status.state == P.VENTED
        with pytest.raises(NakError, match="NAK VENTED HOST"):
            s.set([1, 1, 1, 1])
    finally:
        s.close()


def test_lost_reply_is_recovered_without_applying_twice():
    # the rig corrupts its reply to the 2nd frame (the SET): the host retries the same seq and
    # the rig answers from its cache without executing the SET again
    rig = SimRig(SimRigConfig(channels=2, noise_pa=0.0, faults=(Fault("crc", 2, count=1),)))
    with RigServer(rig) as srv:
        s = live(srv, reply_timeout_s=0.2)
        try:
            s.hello()
            ack = s.set([5000, 6000])
            assert ack.verb == P.SET and s.stats.retries == 1 and s.stats.frame_errors == 1
            assert rig.executed == 2  # HELLO + one SET, not two
            sets = [raw for raw in rig.received_frames() if b" SET " in raw]
            assert len(sets) == 2 and sets[0] == sets[1]
        finally:
            s.close()


def test_vent_is_accepted_even_without_a_session(server):
    s = live(server)
    try:
        assert s.vent().status.state == P.VENTED
    finally:
        s.close()
