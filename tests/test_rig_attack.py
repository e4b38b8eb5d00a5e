"""Attacks against a real ``iab rig serve`` process on loopback (issue 10, "How it is shown"):

- a second client before, during and after a run, with or without HELLO, with guessed or
  replayed frames, never gets a SET acknowledged and learns nothing (no reply but a fresh
  CHALLENGE nonce when no session is active; nothing at all while one is);
- a silent squatter does not keep the real host out;
- a SET above the session's limits is refused by the rig even when the host's checks are
  bypassed.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
import signal
import subprocess
import sys
import threading

import pytest
from rig_fixtures import ramp_schedule, write_layout, write_sched

from iabcli.rig import attack
from iabcli.rig import protocol as P
from iabcli.rig.driver import NakError, open_session
from iabcli.rig.keyfile import create_key
from iabcli.rig.runlog import read_runlog
from iabcli.rig.runner import session_limits
from iabcli.rig.transport import open_transport


@pytest.fixture
def rig(tmp_path):
    """A real ``iab rig serve`` (limit 120 kPa, above the layout's 50) and the files of a run."""
    key, _ = create_key(tmp_path / "rig.key")
    layout = write_layout(tmp_path)
    t, p = ramp_schedule(duration_s=1.5, slope_kpa_s=(5.0, -2.0, 10.0))
    sched = write_sched(tmp_path, layout, t, p)
    cmd = [sys.executable, "-m", "iabcli", "rig", "serve", "--limit", "120 kPa"]
    proc = subprocess.Popen(
        [*cmd, "--key-file", str(tmp_path / "rig.key")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    url = proc.stdout.readline().decode().strip()
    assert url.startswith("socket://127.0.0.1:")
    state = {"url": url, "key": key, "tmp": tmp_path, "layout": layout, "sched": sched}
    yield state
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    state["stderr"] = err.decode()


def host_run(r, log="run.jsonl", *extra):
    args = [
        sys.executable, "-m", "iabcli", "run-schedule", str(r["sched"]),
        "--layout", str(r["layout"].path), "--rig", r["url"],
        "--key-file", str(r["tmp"] / "rig.key"), "--log", str(r["tmp"] / log), "--json", *extra,
    ]  # fmt: skip
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=r["tmp"])


def logged_frames(path):
    return [x["frame"].encode() + b"\n" for x in read_runlog(path) if x["event"] == "command"]


def assert_learned_nothing(res, *, session_active):
    assert not res.set_acked, res
    assert res.other_replies == (), res  # no NAK, no status, no seq: nothing but CHALLENGEs
    if session_active:
        assert res.challenges == 0, res  # one controller at a time: not even a CHALLENGE


def test_stranger_before_a_run_gets_only_a_challenge_and_is_closed(rig):
    res = attack.stranger(rig["url"], channels=3)
    assert_learned_nothing(res, session_active=False)
    assert res.challenges >= 1  # the fresh nonce of each HELLO, which is useless without K
    assert res.closed_by_rig  # after 3 bad AUTHs


def test_strangers_and_replays_during_a_run_learn_nothing_and_change_nothing(rig, tmp_path):
    # a first run, whose log an attacker can read: its frames are replayed later
    first = host_run(rig, "first.jsonl")
    out, err = first.communicate(timeout=60)
    assert first.returncode == 0, err
    old_frames = logged_frames(tmp_path / "first.jsonl")
    assert any(b" SET " in f for f in old_frames)

    proc = host_run(rig, "run.jsonl")
    results = []
    started = threading.Event()

    def attacker():
        import time

        # wait until the second run is playing, then attack while it is
        path = tmp_path / "run.jsonl"
        while not (path.exists() and path.read_text().count('"verb":"SET"') >= 10):
            if proc.poll() is not None:
                return
            time.sleep(0.005)
        started.set()
        results.append(("stranger", attack.stranger(rig["url"], channels=3)))
        results.append(("replay", attack.replay(rig["url"], old_frames)))
        live = [f for f in logged_frames(path) if b" SET " in f][-5:]
        results.append(("replay-live", attack.replay(rig["url"], live)))

    th = threading.Thread(target=attacker)
    th.start()
    out, err = proc.communicate(timeout=60)
    th.join(timeout=30)
    assert started.is_set() and len(results) == 3
    assert proc.returncode == 0, err  # the run was not disturbed
    summary = json.loads(out)
    assert summary["outcome"] == "completed" and summary["stale_replies"] == 0
    for _, res in results:
        assert_learned_nothing(res, session_active=True)

    # after the run: the old session's frames are worthless too
    after = attack.replay(rig["url"], logged_frames(tmp_path / "run.jsonl"))
    assert_learned_nothing(after, session_active=False)
    assert after.challenges >= 1  # replayed HELLOs get fresh nonces; the replayed AUTH fails


def test_a_silent_squatter_does_not_keep_the_real_host_out(rig):
    squatters = []
    threads = [
        threading.Thread(target=lambda: squatters.append(attack.squat(rig["url"], 3.0)))
        for _ in range(3)
    ]
    for t in threads:
        t.start()
    proc = host_run(rig)
    out, err = proc.communicate(timeout=60)
    for t in threads:
        t.join(timeout=10)
    assert proc.returncode == 0, err
    assert json.loads(out)["outcome"] == "completed"
    for s in squatters:
        assert s.closed_by_rig and 0.9 <= s.closed_after_s <= 2.0, s  # dropped after 1 s
        assert s.learned_nothing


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
