"""Recorded outputs of ``iab schedule --json`` and ``iab simulate --json`` on the bundled files.

Behaviour must not change silently: each case runs the real command on the bundled paper-8iab
layout and compares every JSON value with tests/golden/control/<case>.json (floats within a relative
1e-6 / absolute 1e-9 tolerance; wall-clock timings and temporary paths are left out). A change of
behaviour that is meant regenerates the files in a commit of its own, saying why:

    IAB_REGEN_GOLDEN=1 python -m pytest tests/test_golden_control.py
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from iabcli.cli import app

GOLDEN = Path(__file__).resolve().parent / "golden" / "control"
LAYOUT = "mechanisms/paper-8iab.yaml"
#: keys whose values are wall-clock times or temporary paths
VOLATILE = {
    "median_solve_ms",
    "median_step_ms",
    "max_step_ms",
    "schedule",
    "plot",
    "cpu_s",
    "realtime_factor",
}

CASES = {
    "schedule-step": ["schedule", LAYOUT, "mechanisms/trajectories/step.csv", "-o", "{tmp}/s.csv"],
    "schedule-multi-axis": [
        "schedule",
        LAYOUT,
        "mechanisms/trajectories/multi-axis.csv",
        "-o",
        "{tmp}/s.csv",
    ],
    "schedule-drift-breathing": [
        "schedule",
        LAYOUT,
        "mechanisms/trajectories/drift-breathing.csv",
        "-o",
        "{tmp}/s.csv",
    ],
    "simulate-open-sway": ["simulate", LAYOUT, "mechanisms/schedules/paper-8iab-sway.csv"],
    "simulate-closed-step": [
        "simulate",
        LAYOUT,
        "--closed-loop",
        "--trajectory",
        "mechanisms/trajectories/step.csv",
    ],
}
#: cases that take more than a few seconds of CPU (still run in CI)
SLOW = {"schedule-drift-breathing", "schedule-multi-axis", "simulate-open-sway"}


def _strip(value):
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _compare(got, want, where="$"):
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), f"{where}: keys differ"
        for k in want:
            _compare(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: lengths differ"
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _compare(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert isinstance(got, int | float), f"{where}: {got!r} is not a number"
        assert math.isclose(got, want, rel_tol=1e-6, abs_tol=1e-9), f"{where}: {got} != {want}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


@pytest.mark.parametrize(
    "case", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW else c for c in CASES]
)
def test_golden(case, tmp_path, repo, monkeypatch):
    monkeypatch.chdir(repo)
    monkeypatch.setenv("IAB_CACHE_DIR", str(tmp_path / "cache"))
    args = [a.format(tmp=tmp_path) for a in CASES[case]] + ["--json"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    got = _strip(json.loads(res.stdout))
    path = GOLDEN / f"{case}.json"
    if os.environ.get("IAB_REGEN_GOLDEN") == "1":
        path.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    _compare(got, json.loads(path.read_text()))
