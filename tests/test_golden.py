"""Behaviour unchanged (mechanics): ``iab inflate`` and ``iab calibrate`` on bundled inputs print
what tests/golden/mechanics/ recorded (the shared harness: tests/golden_harness.py, which also
regenerates the records)."""

from __future__ import annotations

import pytest
from golden_harness import cases, differences, mismatches

CASES = cases("mechanics")


def test_comparison_detects_differences():
    assert mismatches({"a": [1.0, "x", None]}, {"a": [1.0 + 1e-12, "x", None]}, 1e-9, 0.0) == []
    assert mismatches({"a": 1.0}, {"a": 1.0 + 1e-6}, 1e-9, 1e-12)
    assert mismatches({"a": 1}, {"b": 1}, 1e-9, 0.0)
    assert mismatches([1, 2], [1, 2, 3], 1e-9, 0.0)
    assert mismatches({"a": True}, {"a": 1}, 1e-9, 0.0)
    assert mismatches({"a": None}, {"a": 0.0}, 1e-9, 0.0)
    assert mismatches({"a": 2}, {"a": 3}, 1.0, 1.0)  # integers are counts: exact


def test_every_recorded_file_is_a_case():
    recorded = sorted(p.stem for p in CASES[0].path.parent.glob("*.json"))
    assert recorded == sorted(c.name for c in CASES) and len(CASES) >= 10


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("IAB_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "iab-cache"))


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_command_output_matches_golden(case, tmp_path):
    diff = differences(case, tmp_path)
    assert not diff, "\n".join(diff[:20])


def test_recording_an_unchanged_case_rewrites_its_file_byte_for_byte(tmp_path, monkeypatch):
    # the one recorder keeps the mechanics area's record format (argv, exit code, stderr,
    # tolerances and the JSON), from a real run: this case is cheap and bit-stable
    import golden_harness

    case = golden_harness.CASES["inflate-sphere-ds10-pressure"]
    recorded = case.path.read_bytes()
    monkeypatch.setattr(golden_harness, "GOLDEN", tmp_path / "golden")
    (tmp_path / "run").mkdir()
    assert golden_harness.record(case, tmp_path / "run").read_bytes() == recorded


@pytest.mark.parametrize("name", ["analyze-paper-8iab", "schedule-step"])
def test_recorder_writes_each_areas_format_byte_for_byte(name, tmp_path, monkeypatch):
    # the grasp (normalised JSON) and control (normalised, keys sorted) formats: the command's
    # output is the recorded document (its run is compared by test_golden_grasp/_control within
    # tolerance; its last digits depend on the BLAS build), so only normalising and writing
    # are under test here
    import json

    import golden_harness

    case = golden_harness.CASES[name]
    recorded = case.path.read_bytes()
    printed = json.dumps(json.loads(recorded))  # the command would print at least these keys
    monkeypatch.setattr(golden_harness, "run_cli", lambda argv: (case.exit_code, printed, ""))
    monkeypatch.setattr(golden_harness, "GOLDEN", tmp_path / "golden")
    assert golden_harness.record(case, tmp_path).read_bytes() == recorded
