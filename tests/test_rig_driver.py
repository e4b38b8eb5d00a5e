"""The v2 host session: handshake and mutual authentication, MAC'd exchanges, retries with the
same seq, logging order, the log-failure rule (nothing but VENT is sent, VENTs recorded)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest

from iabcli.errors import RigError
from iabcli.rig import auth as A
from iabcli.rig import protocol as P
from iabcli.rig.driver import (
    FrameErrorsExceeded,
    HandshakeFailed,
    LinkLost,
    LogFailed,
    NakError,
    RigSession,
    open_session,
)
from iabcli.rig.runlog import RunLog
from iabcli.rig.simrig import Fault, FaultKind, SimRigConfig, serving
from iabcli.rig.transport import open_transport

KS = bytes(range(100, 132))
KEY = bytes(range(32))


def status(frame, state=P.State.ACTIVE):
    return P.ack_status(frame.seq, frame.verb, P.Status(1, state, P.VentReason.NONE, (0.0,)))


class FakeTransport:
    """Scripted rig already in a session (K_s = KS): one callable per transmission."""

    def __init__(self, replies):
        self.replies = list(replies)
        self.written = []
        self._pending = b""

    def write(self, data):
        self.written.append(data)
        if data.strip():
            frame = P.decode_line(data.strip(b"\n"), KS, P.Sender.HOST)
            self._pending += self.replies.pop(0)(frame)

    def read(self, timeout_s):
        out, self._pending = self._pending, b""
        return out

    def close(self):
        pass


def ack_read(frame):
    return P.encode(status(frame), KS, P.Sender.RIG)


def silent(frame):
    return b""


def garbled(frame):
    good = ack_read(frame)
    return good[:-3] + (b"0" if good[-3:-2] != b"0" else b"1") + good[-2:]


def session(replies, log=None, **kw):
    kw.setdefault("reply_timeout_s", 0.01)
    s = RigSession(FakeTransport(replies), log=log or RunLog(None), **kw)
    s.session_key = KS
    s._decoder.session_key = KS
    return s


def test_errors_are_project_errors():
    assert all(issubclass(c, RigError) for c in (LinkLost, NakError, HandshakeFailed, LogFailed))


def test_retry_resends_identical_bytes_with_the_same_seq():
    s = session([silent, silent, ack_read])
    s.seq = 41
    assert s.read().seq == 42
    frames = list(s.transport.written)
    assert frames[0] == P.encode(P.read(42), KS)
    assert frames[1] == frames[2] == b"\n" + P.encode(P.read(42), KS)
    assert (s.stats.retries, s.stats.timeouts, s.stats.transmissions) == (2, 2, 3)


def test_every_transmission_is_logged_before_it_is_sent():
    s = session([silent, ack_read])
    order = []
    real_write, real_log = s.transport.write, s.log.write
    s.log.write = lambda event, **kw: (order.append(event), real_log(event, **kw))[1]
    s.transport.write = lambda data: (order.append("WIRE"), real_write(data))
    s.read()
    assert order == ["command", "WIRE", "timeout", "command", "WIRE", "ack"]
    cmds = [r for r in s.log.records if r["event"] == "command"]
    assert [c["attempt"] for c in cmds] == [1, 2] and cmds[0]["frame"] == cmds[1]["frame"]


def test_gives_up_after_retries_and_raises_link_lost():
    s = session([silent] * 4, retries=3)
    with pytest.raises(LinkLost, match=r"no valid reply to READ \(seq 2\) after 4 attempts"):
        s.read()


def test_a_reply_with_a_bad_mac_is_an_invalid_frame_and_retried():
    s = session([garbled, ack_read], reply_timeout_s=5.0)
    assert s.read().seq == 2
    assert s.stats.frame_errors == 1 and s.stats.timeouts == 0 and s.stats.retries == 1


def test_a_reply_reflected_back_or_under_another_key_is_refused():
    reflect = [lambda f: P.encode(status(f), KS, P.Sender.HOST)]  # D = H: our own direction
    other = [lambda f: P.encode(status(f), bytes(32), P.Sender.RIG)]
    for replies in (reflect, other):
        s = session(replies * 3, max_frame_errors=2, reply_timeout_s=5.0)
        with pytest.raises(FrameErrorsExceeded):
            s.read()


def test_stale_reply_with_another_seq_is_never_taken_for_the_answer():
    def stale_then_good(frame):
        old = P.ack_status(
            frame.seq - 1, frame.verb, P.Status(1, P.State.ACTIVE, P.VentReason.NONE, (0.0,))
        )
        return P.encode(old, KS, P.Sender.RIG) + ack_read(frame)

    s = session([stale_then_good])
    s.seq = 5
    assert s.read().seq == 6 and s.stats.stale_replies == 1


def test_nak_raises_with_code():
    s = session([lambda f: P.encode(P.nak(f.seq, f.verb, P.NakCode.RANGE, "2"), KS, P.Sender.RIG)])
    with pytest.raises(NakError, match="NAK RANGE 2") as exc:
        s.set([1, 2, 3])
    assert exc.value.nak.code.number == 3


class FailingLog(RunLog):
    def __init__(self, fail_after):
        super().__init__(None)
        self.fail_after = fail_after

    def write(self, event, **kw):
        if self.count >= self.fail_after:
            raise OSError(28, "No space left on device")
        return super().write(event, **kw)


def test_after_a_log_failure_only_vent_is_sent_and_every_vent_is_kept():
    s = session(
        [ack_read, lambda f: P.encode(status(f, P.State.VENTED), KS, P.Sender.RIG)] * 3,
        log=FailingLog(2),
    )
    s.read()  # command + ack records: the log is now full
    with pytest.raises(LogFailed, match="No space left on device"):
        s.set([1000])
    assert len(s.transport.written) == 1  # the SET was not sent
    s.vent()
    assert s.unlogged == [P.encode(P.vent(4), KS).decode().strip()]
    assert s.transport.written[-1] == P.encode(P.vent(4), KS)


# -- against the simulated rig ------------------------------------------------------------


def live(url, key=KEY, limits=None, **kw):
    limits = limits or P.SessionLimits((40_000,) * 4, 100_000)
    return open_session(open_transport(url), key, limits, log=RunLog(None), **kw)


def test_handshake_and_commands_against_the_simulated_rig():
    with serving(SimRigConfig(channels=4, watchdog_ms=300, noise_pa=0.0), KEY) as srv:
        s = live(srv.url)
        try:
            assert s.info == P.SessionInfo("iab-sim-2.0", "00000000", 300, (40_000,) * 4, 100_000)
            assert s.set([1000, 0, 0, 2000]).status.state == P.State.ACTIVE
            assert s.heartbeat().verb == P.Verb.HEARTBEAT
            with pytest.raises(NakError, match="NAK RANGE 1"):
                s.set([0, 45_000, 0, 0])  # the rig enforces the session's 40 kPa, not its 50
            assert s.vent().status.state == P.State.VENTED
            with pytest.raises(NakError, match="NAK VENTED HOST"):
                s.set([1, 1, 1, 1])
        finally:
            s.close()


def test_a_rig_with_another_key_is_not_authenticated():
    with (
        serving(SimRigConfig(channels=4), bytes(32)) as srv,
        pytest.raises(HandshakeFailed, match="did not accept AUTH"),
    ):
        live(srv.url, reply_timeout_s=0.05, retries=1)


def test_an_impostor_rig_cannot_fake_the_ack_auth():
    """A 'rig' without the key answers HELLO, then fakes ACK AUTH: the host refuses it."""

    class Impostor(FakeTransport):
        def write(self, data):
            self.written.append(data)
            line = data.strip(b"\n")
            if not line:
                return
            frame = P.decode_line(line)
            if frame.verb == "HELLO":
                self.rn = A.new_nonce()
                self._pending += P.encode(P.challenge(self.rn))
            else:
                info = P.SessionInfo("evil", "00000000", 500, (999_999,) * 4, 10**7)
                self._pending += P.encode(P.ack_auth(info), bytes(32), P.Sender.RIG)

    s = RigSession(Impostor([]), log=RunLog(None), reply_timeout_s=0.01, retries=1)
    with pytest.raises(HandshakeFailed):
        s.authenticate(KEY, P.SessionLimits((40_000,) * 4, 100_000))
    assert s.session_key is None


def test_lost_reply_is_recovered_without_applying_twice():
    # the rig corrupts its reply to the 3rd frame (the SET): the host retries the same seq and
    # the rig answers from its cache without executing the SET again
    cfg = SimRigConfig(channels=2, noise_pa=0.0, faults=(Fault(FaultKind.CRC, 3, count=1),))
    with serving(cfg, KEY) as srv:
        s = live(srv.url, limits=P.SessionLimits((40_000,) * 2, 100_000), reply_timeout_s=0.2)
        try:
            ack = s.set([5000, 6000])
            assert ack.verb == P.Verb.SET and s.stats.retries == 1 and s.stats.frame_errors == 1
            assert srv.rig.executed == 2  # AUTH + one SET, not two
            sets = [raw for _, raw in srv.rig.received if b" SET " in raw]
            assert len(sets) == 2 and sets[0] == sets[1]
        finally:
            s.close()


def test_vent_without_a_session_is_not_sent():
    s = RigSession(FakeTransport([]), log=RunLog(None))
    with pytest.raises(LinkLost, match="no session"):
        s.vent()
    assert s.transport.written == []
