"""Beam-hold hook: line format, transitions only, the optional command."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import io
import sys

import pytest

from iabcli.rig.hold import BeamHold, format_hold_line, parse_hold_line


def test_line_format_round_trips():
    line = format_hold_line(
        "HOLD",
        3.14159,
        "2026-12-12T01:02:03.000000Z",
        reason="tolerance",
        iab="temple-L",
        channel=4,
        error_kpa=1.23456,
    )
    assert line == (
        "IAB-BEAM HOLD t_s=3.142 wall=2026-12-12T01:02:03.000000Z reason=tolerance iab=temple-L "
        "channel=4 error_kpa=1.235"
    )
    d = parse_hold_line(line)
    assert d["state"] == "HOLD" and d["t_s"] == 3.142 and d["iab"] == "temple-L"
    with pytest.raises(ValueError):
        parse_hold_line("IAB-BEAM MAYBE t_s=1 wall=x")


def test_only_transitions_are_emitted_and_flushed():
    out = io.StringIO()
    seen = []
    h = BeamHold(out, on_line=lambda line, f: seen.append(f["state"]))
    assert h.held
    h.hold(0.0, "start")
    h.hold(0.1, "start")
    h.resume(0.2)
    h.resume(0.3)
    h.hold(0.4, "tolerance", iab="a")
    lines = out.getvalue().splitlines()
    assert [ln.split()[1] for ln in lines] == ["HOLD", "RESUME", "HOLD"] == seen
    assert h.held


def test_command_gets_state_in_environment(tmp_path):
    target = tmp_path / "got.txt"
    script = tmp_path / "hook.py"
    script.write_text(
        f"import os\nopen({str(target)!r}, 'a').write(os.environ['IAB_BEAM_STATE'] + ':' + "
        "os.environ['IAB_BEAM_REASON'] + ':' + os.environ['IAB_BEAM_T_S'] + '\\n')\n"
    )
    h = BeamHold(None, command=f"{sys.executable} {script}")
    h.hold(0.0, "start")
    h.close(timeout_s=30)
    h.resume(1.5)
    h.close(timeout_s=30)
    assert target.read_text().splitlines() == ["HOLD:start:0.000", "RESUME::1.500"]


def test_missing_command_is_reported_not_fatal(tmp_path, capsys):
    h = BeamHold(None, command="/nonexistent/iab-hold-hook")
    h.hold(0.0, "start")
    assert h.command_errors and "hold command failed" in capsys.readouterr().err
