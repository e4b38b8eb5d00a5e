"""The firmware's controller on TCP (firmware/iabfw_host/tcprig.py), several links at once, under
the attacks of tests/test_rig_attack.py (iabcli.rig.attack): a stranger before and during a run,
replays of live and old frames, silent squatters, a SET above the session limit with the host's
checks bypassed, a half-closed link; with the same assertions as against ``iab rig serve``."""

import json
import socket
import sys
import threading
import time
from pathlib import Path

import pytest
from rig_fixtures import ramp_schedule, write_layout, write_sched
from test_rig_attack import (
    assert_learned_nothing,
    attack_live_run,
    check_views_do_not_depend_on_the_session,
    logged_frames,
)
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.rig import attack
from iabcli.rig import protocol as P
from iabcli.rig.driver import NakError, open_session
from iabcli.rig.keyfile import create_key
from iabcli.rig.runner import session_limits
from iabcli.rig.transport import open_transport

REPO = Path(__file__).resolve().parent.parent
sys.path.append(str(REPO / "firmware"))

from iabfw_host.ptyrig import PtyRigConfig  # noqa: E402
from iabfw_host.tcprig import MAX_LINKS, TcpRig  # noqa: E402


@pytest.fixture
def rig(tmp_path):
    key, _ = create_key(tmp_path / "rig.key")
    layout = write_layout(tmp_path)
    t, p = ramp_schedule(duration_s=1.5, slope_kpa_s=(5.0, -2.0, 10.0))
    sched = write_sched(tmp_path, layout, t, p)
    server = TcpRig(key, PtyRigConfig(channels=8, limit_pa=120_000)).start()
    yield {"url": server.url, "key": key, "tmp": tmp_path, "layout": layout, "sched": sched,
           "server": server}  # fmt: skip
    server.stop()


def cli_run(r, log):
    args = ["run-schedule", r["sched"], "--layout", r["layout"].path, "--rig", r["url"], "--json"]
    args += ["--key-file", r["tmp"] / "rig.key", "--log", r["tmp"] / log]
    return CliRunner().invoke(app, [str(a) for a in args])


def test_a_strangers_view_is_the_same_before_during_and_after_a_run(rig, tmp_path):
    first = cli_run(rig, "first.jsonl")
    assert first.exit_code == 0, first.stderr
    old_frames = logged_frames(tmp_path / "first.jsonl")
    assert rig["server"].vented()
    r = check_views_do_not_depend_on_the_session(
        rig["url"],
        old_frames,
        lambda scenarios: attack_live_run(
            rig, tmp_path, scenarios, lambda: cli_run(rig, "run.jsonl")
        ),
    )
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["outcome"] == "completed"
    after = attack.replay(rig["url"], logged_frames(tmp_path / "run.jsonl"))
    assert_learned_nothing(after)
    assert rig["server"].vented()


def test_a_second_host_with_the_key_gets_busy_and_the_run_goes_on(rig, tmp_path):
    from iabcli.rig.driver import RigBusy

    def second_host(_live):
        with pytest.raises(RigBusy, match="another controller holds its session"):
            open_session(open_transport(rig["url"]), rig["key"], session_limits(rig["layout"], 3))
        return "refused"

    r, outcome, _ = attack_live_run(rig, tmp_path, [second_host], lambda: cli_run(rig, "run.jsonl"))
    assert r.exit_code == 0, r.stderr
    assert outcome == [("refused", True)]
    assert json.loads(r.stdout)["outcome"] == "completed"
    assert ("auth", "BUSY") in [(e.kind, e.reason) for e in rig["server"].events]


def test_silent_squatters_do_not_keep_the_real_host_out(rig):
    squatters = []
    threads = [
        threading.Thread(target=lambda: squatters.append(attack.squat(rig["url"], 1.6)))
        for _ in range(3)
    ]
    for t in threads:
        t.start()
    r = cli_run(rig, "run.jsonl")
    for t in threads:
        t.join(timeout=10)
    assert r.exit_code == 0, r.stderr
    for s in squatters:  # the firmware closes an unauthenticated link after 1 s
        assert s.closed_by_rig and 0.9 <= s.closed_after_s < 2.5, s  # as in test_rig_attack
        assert s.learned_nothing and s.view == (("silent", ("closed",)),)


def test_a_set_above_the_session_limit_is_refused_by_the_firmware(rig):
    limits = session_limits(rig["layout"], 3)
    s = open_session(open_transport(rig["url"]), rig["key"], limits)
    try:
        assert s.info.limits_pa == (50_000,) * 3
        for bad in ([110_000, 0, 0], [0, 50_001, 0], [0, 0, 119_999]):
            with pytest.raises(NakError, match="NAK RANGE"):
                s.set(bad)
        assert s.read().status.state == P.State.IDLE and rig["server"].vented()
        assert s.set([50_000, 0, 0]).status.state == P.State.ACTIVE
        s.vent()
    finally:
        s.close()


def test_a_half_closed_link_vents_at_once_and_links_are_bounded(rig):
    s = open_session(open_transport(rig["url"]), rig["key"], P.SessionLimits((50_000,) * 3, 10**5))
    s.set([20_000, 20_000, 20_000])
    time.sleep(0.05)
    assert not rig["server"].vented()
    t_fin = time.monotonic()
    s.transport._ser._socket.shutdown(socket.SHUT_WR)  # FIN: end of input, socket still open
    end = time.monotonic() + 1.0
    while not rig["server"].vented() and time.monotonic() < end:
        time.sleep(0.002)
    vent = [e for e in rig["server"].events if e.kind == "vent"][-1]
    assert vent.reason == "LINK" and vent.t - t_fin < 0.15
    s.close()
    # a flood of connections: at most MAX_LINKS are held, the rest are closed at once
    socks = [socket.create_connection((rig["server"].host, rig["server"].port)) for _ in range(12)]
    time.sleep(0.1)
    assert len(rig["server"]._socks) <= MAX_LINKS
    for x in socks:
        x.close()
