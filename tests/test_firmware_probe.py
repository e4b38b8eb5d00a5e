"""``iab rig probe URL`` (iabcli/rig/probe.py, iabcli/cli/rig_firmware.py) over the firmware's
pty and against ``iab rig serve``'s simulated rig; what it prints is checked against the rig's
own state (boot id, limits, event log)."""

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.rig.keyfile import create_key, load_key
from iabcli.rig.probe import probe_rig
from iabcli.rig.simrig import RigServer, SimRig, SimRigConfig

REPO = Path(__file__).resolve().parent.parent
sys.path.append(str(REPO / "firmware"))

from iabfw_host.ptyrig import PtyRig, PtyRigConfig, parse_fault  # noqa: E402


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture
def key(tmp_path):
    create_key(tmp_path / "rig.key")
    return tmp_path / "rig.key"


def fw(key, *faults, **cfg):
    cfg.setdefault("channels", 4)
    config = PtyRigConfig(faults=tuple(parse_fault(f) for f in faults), **cfg)
    return PtyRig(load_key(key), config).start()


def test_probe_over_the_firmware_pty(key):
    rig = fw(key, limit_pa=90_000, rate_pa_s=150_000, noise_pa=0.0)
    try:
        r = invoke("rig", "probe", rig.path, "--channels", 4, "--key-file", key)
        assert r.exit_code == 0, r.stderr
        lines = r.stdout.splitlines()
        assert lines[0] == f"rig: iab-fw-1.0-pty, boot {rig.ctl.boot_id}, at {rig.path}"
        assert lines[1] == "channels: 4; watchdog 500 ms; rate limit 150000 Pa/s"
        assert lines[2] == "limits (Pa): 90000 90000 90000 90000"  # the rig's own
        assert lines[3] == "measured (Pa): 0 0 0 0; state IDLE NONE"
        assert lines[4].startswith("round trip: median ") and lines[4].endswith(" over 5 READs")
        assert lines[5] == "vented: VENTED HOST; 0 0 0 0 Pa; vent confirmed"
        events = [(e.kind, e.reason) for e in rig.events]
        assert ("session", "AUTH") in events and ("vent", "HOST") in events
        assert max(rig.plant.u) == 0  # never a SET
    finally:
        rig.stop()


def test_probe_reports_a_failed_sensor_and_an_unconfirmed_vent(key):
    rig = fw(key, "sensor:1:2")
    try:
        res = probe_rig(rig.path, load_key(key), 4, reads=2, vent_timeout_s=0.2)
        assert str(res.measured_pa[2]) == "nan" and res.vent_confirmed is False
        r = invoke(
            "rig", "probe", rig.path, "--channels", 4, "--key-file", key, "--json",
            "--vent-timeout", "0.2 s",
        )  # fmt: skip
        rec = json.loads(r.stdout)
        assert r.exit_code == 0 and rec["measured_pa"][2] is None
        assert rec["vent_confirmed"] is False and rec["boot_id"] == rig.ctl.boot_id
    finally:
        rig.stop()


def test_probe_against_iab_rig_serve(key):
    rig = SimRig(SimRigConfig(channels=6, limit_pa=70_000), load_key(key))
    server = RigServer(rig).start()
    try:
        r = invoke("rig", "probe", server.url, "--channels", 6, "--key-file", key, "--json")
        assert r.exit_code == 0, r.stderr
        rec = json.loads(r.stdout)
        assert rec["firmware"] == rig.config.firmware and rec["boot_id"] == rig.boot_id
        assert rec["limits_pa"] == [70_000] * 6 and rec["channels"] == 6
        assert rec["vent_state"] == "VENTED" and rec["vent_reason"] == "HOST"
        assert rec["vent_confirmed"] and len(rec["rtt_ms"]) == 5
    finally:
        server.stop()


def test_probe_refusals(key, tmp_path):
    rig = fw(key, channels=2)
    try:
        r = invoke("rig", "probe", rig.path, "--channels", 3, "--key-file", key)
        assert r.exit_code == 1 and r.stderr.startswith(f"iab: probe of {rig.path} failed: ")
        assert len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""
        other = tmp_path / "other.key"
        create_key(other)
        r = invoke("rig", "probe", rig.path, "--channels", 2, "--key-file", other)
        assert r.exit_code == 1 and "failed: " in r.stderr and r.stdout == ""
        assert rig.ctl.session is None and rig.vented()
    finally:
        rig.stop()
    r = invoke("rig", "probe", "/dev/pts/0", "--key-file", tmp_path / "missing.key")
    assert r.exit_code == 2 and r.stderr.startswith(f"{tmp_path / 'missing.key'}: --key-file: ")
    r = invoke("rig", "probe", "bogus://x", "--key-file", key)
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
