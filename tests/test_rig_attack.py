"""Attacks against a real ``iab rig serve`` process on loopback (issue 10, "How it is shown"):

- a second client before, during and after a run, with or without HELLO, with guessed or
  replayed frames, never gets a SET acknowledged and learns nothing: its whole view, reply by
  reply, is the same whether or not a session is running (a CHALLENGE with a fresh nonce for
  each HELLO, a decoy while a session runs, then silence; closed after 3 bad AUTHs);
- a second host with the key is refused with a MAC'd NAK AUTH BUSY, the run undisturbed;
- a silent squatter does not keep the real host out;
- a SET above the session's limits is refused by the rig even when the host's checks are
  bypassed.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
import signal
import threading

import pytest
from rig_fixtures import IabProcess, ramp_schedule, write_layout, write_sched

from iabcli.rig import attack
from iabcli.rig import protocol as P
from iabcli.rig.driver import NakError, open_session
from iabcli.rig.keyfile import create_key
from iabcli.rig.runner import session_limits
from iabcli.rig.transport import open_transport


@pytest.fixture(scope="module")
def rig_process(tmp_path_factory):
    """One real ``iab rig serve`` for the module (limit 120 kPa, above the layout's 50; a 2 s
    watchdog, so that a vent on link loss is never the watchdog's), its stderr read as it comes.

    Sharing it is part of the test: each test's sessions must end cleanly for the next test's
    host to get in, exactly as successive runs on one rig do."""
    tmp = tmp_path_factory.mktemp("rig")
    key, _ = create_key(tmp / "rig.key")
    layout = write_layout(tmp)
    t, p = ramp_schedule(duration_s=1.5, slope_kpa_s=(5.0, -2.0, 10.0))
    sched = write_sched(tmp, layout, t, p)
    t, p = ramp_schedule(duration_s=0.3, slope_kpa_s=(5.0, -2.0, 10.0))
    short = write_sched(tmp, layout, t, p, filename="short.csv")  # when no attack must overlap
    args = [
        "rig",
        "serve",
        "--limit",
        "120 kPa",
        "--watchdog",
        "2 s",
        "--key-file",
        tmp / "rig.key",
    ]
    proc = IabProcess(args, tmp, name="rig")
    url = proc.readline().decode().strip()
    assert url.startswith("socket://127.0.0.1:")

    def lines():
        return proc.stderr_now().splitlines(keepends=True)

    state = {"url": url, "key": key, "tmp": tmp, "layout": layout, "sched": sched, "short": short}
    yield state, lines
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=10)
    assert lines()[-1].strip() == b"stopped", lines()[-5:]


@pytest.fixture
def rig(rig_process, tmp_path):
    state, lines = rig_process
    return {**state, "logs": tmp_path, "stderr_lines": lines}  # lines(): its stderr so far


def cli_run(r, log, sched="sched"):
    """The same run in this process (no interpreter start-up)."""
    from typer.testing import CliRunner

    from iabcli.cli import app

    args = ["run-schedule", r[sched], "--layout", r["layout"].path, "--rig", r["url"], "--json"]
    args += ["--key-file", r["tmp"] / "rig.key", "--log", r["logs"] / log]
    return CliRunner().invoke(app, [str(a) for a in args])


def logged_frames(path):
    """The frames a run log recorded (complete records only: the run may still be writing)."""
    lines = path.read_text().split("\n")[:-1]
    recs = [json.loads(x) for x in lines]
    return [x["frame"].encode() + b"\n" for x in recs if x["event"] == "command"]


def assert_learned_nothing(res):
    assert not res.set_acked, res
    assert res.other_replies == (), res  # no NAK, no status, no seq: nothing but CHALLENGEs


def attack_live_run(r, tmp_path, scenarios, run=None):
    """Run ``run()`` (a schedule), and once it has sent 10 SETs run each scenario (called with
    the run's last 5 SET frames) while it plays; returns the run's result, per scenario
    (result, whether the run was still going when it ended), and those SET frames."""
    results, started, done, used = [], threading.Event(), threading.Event(), []

    def attacker():
        import time

        path = tmp_path / "run.jsonl"
        while not (path.exists() and path.read_text().count('"verb":"SET"') >= 10):
            if done.is_set():
                return
            time.sleep(0.005)
        started.set()
        live = [f for f in logged_frames(path) if b" SET " in f][-5:]
        used.extend(live)
        for fn in scenarios:
            res = fn(live)
            results.append((res, not done.is_set()))

    th = threading.Thread(target=attacker)
    th.start()
    out = run() if run is not None else cli_run(r, "run.jsonl")
    done.set()
    th.join(timeout=30)
    assert started.is_set() and len(results) == len(scenarios), results
    return out, results, used


def check_views_do_not_depend_on_the_session(url, first_frames, run_attacks):
    """The shared body of the rig and firmware tests: the stranger and replay views before,
    during and after a run are identical, and the stranger's is :data:`attack.STRANGER_VIEW`."""
    before = [
        attack.stranger(url, channels=3),
        attack.replay(url, first_frames),
    ]
    r, during, live = run_attacks(
        [
            lambda live: attack.stranger(url, channels=3),
            lambda live: attack.replay(url, live),
            lambda live: attack.replay(url, first_frames),
        ]
    )
    assert during[0][1], "the run ended before the stranger was done: no attack during a run"
    after = [
        attack.stranger(url, channels=3),
        attack.replay(url, live),
        attack.replay(url, first_frames),
    ]
    for res in [*before, *(x for x, _ in during), *after]:
        assert_learned_nothing(res)
    strangers = [before[0], during[0][0], after[0]]
    assert [x.view for x in strangers] == [attack.STRANGER_VIEW] * 3, strangers
    nonces = [n for x in strangers for n in x.nonces]
    assert len(nonces) == 9 and len(set(nonces)) == 9  # a fresh nonce for every HELLO
    assert during[1][0].view == after[1].view  # the live frames, during and after the run
    assert before[1].view == during[2][0].view == after[2].view  # an old run's frames
    assert after[1].view == (
        ("replayed", ()),
        ("hello", ("CHALLENGE",)),
        ("replayed after hello", ()),
    )
    return r


def test_a_strangers_view_is_the_same_before_during_and_after_a_run(rig, tmp_path):
    # a first run, whose log an attacker can read: its frames are replayed later
    first = cli_run(rig, "first.jsonl", "short")
    assert first.exit_code == 0, first.stderr
    old_frames = logged_frames(tmp_path / "first.jsonl")
    assert any(b" SET " in f for f in old_frames)

    r = check_views_do_not_depend_on_the_session(
        rig["url"], old_frames, lambda scenarios: attack_live_run(rig, tmp_path, scenarios)
    )
    assert r.exit_code == 0, r.stderr  # the run was not disturbed
    summary = json.loads(r.stdout)
    # not disturbed: completed; a stale reply can only be the late answer to a retry (a loaded
    # machine), never a frame from the attacker
    assert summary["outcome"] == "completed"
    assert summary["stale_replies"] <= summary["retries"]
    # after the run: the old session's frames (HELLO, AUTH and all) are worthless too
    after = attack.replay(rig["url"], logged_frames(tmp_path / "run.jsonl"))
    assert_learned_nothing(after)
    assert after.challenges >= 1  # replayed HELLOs get fresh nonces; the replayed AUTH fails


def test_a_silent_squatter_does_not_keep_the_real_host_out(rig):
    squatters = []
    threads = [
        threading.Thread(target=lambda: squatters.append(attack.squat(rig["url"], 2.5)))
        for _ in range(3)
    ]
    for t in threads:
        t.start()
    r = cli_run(rig, "run.jsonl", "short")  # the squatters connected first: they hold slots
    for t in threads:
        t.join(timeout=10)
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["outcome"] == "completed"
    for s in squatters:
        assert s.closed_by_rig and 0.9 <= s.closed_after_s < 2.5, s  # dropped after 1 s
        assert s.learned_nothing and s.view == (("silent", ("closed",)),)


def test_a_set_above_the_session_limit_is_refused_by_the_rig(rig):
    limits = session_limits(rig["layout"], 3)  # the layout's 50 kPa; the rig's own is 120 kPa
    s = open_session(open_transport(rig["url"]), rig["key"], limits)
    try:
        assert s.info.limits_pa == (50_000,) * 3
        # bypass every host-side check: the driver sends whatever it is given
        for bad in ([110_000, 0, 0], [0, 50_001, 0], [0, 0, 119_999]):
            with pytest.raises(NakError, match="NAK RANGE"):
                s.set(bad)
        st = s.read().status
        assert st.state == P.State.IDLE and max(st.measured_pa) < 1000  # nothing was applied
        assert s.set([50_000, 0, 0]).status.state == P.State.ACTIVE  # the limit itself is fine
        s.vent()
    finally:
        s.close()


@pytest.mark.parametrize("how", ["half-close", "reset"])
def test_a_half_closed_or_reset_link_vents_the_rig_at_once(rig, how):
    import re
    import socket
    import struct
    import time
    from datetime import datetime

    s = open_session(
        open_transport(rig["url"]), rig["key"], P.SessionLimits((50_000,) * 3, 100_000)
    )
    s.set([20_000, 20_000, 20_000])
    seen = len(rig["stderr_lines"]())
    sock = s.transport._ser._socket
    t_cut = time.time()
    if how == "half-close":
        sock.shutdown(socket.SHUT_WR)  # FIN: end of input, socket still open
    else:  # an error on the link: the connection is reset (RST, SO_LINGER 0)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        sock.close()
    time.sleep(0.3)
    s.close()
    err = b"".join(rig["stderr_lines"]()[seen:]).decode()
    vents = re.findall(r"^\[(\S+)Z\] (vent \S+ .*)$", err, flags=re.M)
    assert vents and vents[0][1].startswith("vent LINK "), err
    assert ("end of input" in vents[0][1]) == (how == "half-close"), vents
    t_vent = datetime.fromisoformat(vents[0][0] + "+00:00").timestamp()
    assert -0.005 <= t_vent - t_cut <= 0.150


def test_flooding_a_stalled_rig_does_not_grow_its_memory():

    from iabcli.rig.simrig import Fault, FaultKind, SimRigConfig, serving

    key = bytes(range(32))
    cfg = SimRigConfig(channels=3, faults=(Fault(FaultKind.STALL, 3, seconds=3.0),))
    with serving(cfg, key) as srv:
        s = open_session(open_transport(srv.url), key, P.SessionLimits((50_000,) * 3, 100_000))
        sock = s.transport._ser._socket
        sock.settimeout(10.0)
        sock.sendall(b"\n" + P.encode(P.read(2), s.session_key))  # frame 3: the firmware hangs
        chunk = b"x" * 1_000_000
        peak = 0
        for _ in range(50):  # 50 MB while it is stalled
            sock.sendall(chunk)
            peak = max(peak, srv.rig.buffered_bytes())
        assert peak <= P.MAX_BUFFER_BYTES
        s.close()


def test_a_second_host_with_the_key_cannot_take_over_a_running_session(rig, tmp_path):
    # One controller at a time, even for a holder of the key: its HELLO gets a (decoy)
    # CHALLENGE like anyone's, its verified AUTH a MAC'd NAK AUTH BUSY, and the run goes on.
    from iabcli.rig.driver import RigBusy

    def second_host(_live):
        try:
            s = open_session(
                open_transport(rig["url"]), rig["key"], session_limits(rig["layout"], 3)
            )
        except RigBusy as exc:
            return ("refused", str(exc))
        s.close()
        return ("opened", "")

    r, outcome, _ = attack_live_run(rig, tmp_path, [second_host])
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["outcome"] == "completed"
    assert outcome[0][1], "the run ended before the second host tried"
    assert outcome[0][0] == (
        "refused",
        "the rig is busy: another controller holds its session (NAK AUTH BUSY); "
        "wait for that run to end",
    )
    assert any(b"auth busy link" in ln for ln in rig["stderr_lines"]())  # the operator sees it
