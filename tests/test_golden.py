"""Behaviour unchanged: the bundled example commands print what tests/golden/ recorded.

Each ``tests/golden/mechanics/<name>.json`` (written by ``scripts/record_golden.py``) holds the argv, the
exit code, stderr and the JSON on stdout of one command. The command runs again here from the
repository root and its JSON must match: same keys, lengths, strings and booleans, numbers
within the recorded ``rtol``/``atol`` (``|a - b| <= atol + rtol |b|``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from iabcli.cli import app

REPO = Path(__file__).resolve().parent.parent
GOLDEN = sorted((REPO / "tests" / "golden" / "mechanics").glob("*.json"))


def mismatches(got, want, rtol: float, atol: float, path: str = "$") -> list[str]:
    """Every difference between two JSON values (empty when they agree within tolerance)."""
    if isinstance(want, bool) or want is None or isinstance(want, str):
        return [] if got == want and type(got) is type(want) else [f"{path}: {got!r} != {want!r}"]
    if isinstance(want, (int, float)):
        if isinstance(got, bool) or not isinstance(got, (int, float)):
            return [f"{path}: {got!r} is not a number (expected {want!r})"]
        if isinstance(want, int) and isinstance(got, int):
            return [] if got == want else [f"{path}: {got} != {want}"]
        ok = math.isclose(got, want, rel_tol=rtol, abs_tol=atol)
        return [] if ok else [f"{path}: {got!r} != {want!r} (rtol {rtol:g}, atol {atol:g})"]
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return [f"{path}: {got!r} != {want!r}"]
        return [
            m
            for i, (g, w) in enumerate(zip(got, want, strict=True))
            for m in mismatches(g, w, rtol, atol, f"{path}[{i}]")
        ]
    if isinstance(want, dict):
        if not isinstance(got, dict) or list(got) != list(want):
            keys = list(got) if isinstance(got, dict) else got
            return [f"{path}: keys {keys!r} != {list(want)!r}"]
        return [m for k in want for m in mismatches(got[k], want[k], rtol, atol, f"{path}.{k}")]
    raise TypeError(f"{path}: unexpected JSON value {want!r}")


def test_comparison_detects_differences():
    assert mismatches({"a": [1.0, "x", None]}, {"a": [1.0 + 1e-12, "x", None]}, 1e-9, 0.0) == []
    assert mismatches({"a": 1.0}, {"a": 1.0 + 1e-6}, 1e-9, 1e-12)
    assert mismatches({"a": 1}, {"b": 1}, 1e-9, 0.0)
    assert mismatches([1, 2], [1, 2, 3], 1e-9, 0.0)
    assert mismatches({"a": True}, {"a": 1}, 1e-9, 0.0)
    assert mismatches({"a": None}, {"a": 0.0}, 1e-9, 0.0)


def test_golden_files_exist():
    assert len(GOLDEN) >= 10


@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_command_output_matches_golden(path, monkeypatch, tmp_path):
    rec = json.loads(path.read_text())
    monkeypatch.chdir(REPO)
    monkeypatch.setenv("IAB_CACHE_DIR", str(tmp_path / "cache"))
    r = CliRunner().invoke(app, rec["argv"])
    assert r.exit_code == rec["exit_code"], r.stderr
    assert r.stderr.strip() == rec["stderr"]
    diff = mismatches(json.loads(r.stdout), rec["json"], rec["rtol"], rec["atol"])
    assert not diff, "\n".join(diff[:20])
