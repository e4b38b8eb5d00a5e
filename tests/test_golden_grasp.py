"""Behaviour is unchanged by refactoring: ``iab analyze --json`` on every bundled layout and
``iab synth --json`` on a small candidate set match recorded outputs (issue 11, "How it is
shown"), within float tolerance.

Regenerate (only when a change of the numbers is intended, in its own commit saying why)::

    IAB_CACHE_DIR=$(mktemp -d) python tests/test_golden_grasp.py --update
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden" / "grasp"
LAYOUTS = sorted((ROOT / "mechanisms").glob("*.yaml"))
CANDIDATES = Path(__file__).resolve().parent / "data" / "golden-ten.yaml"
#: keys whose values depend on the run (time, machine, output folder), not on the model
VOLATILE = {"elapsed_s", "executor", "report", "layout_file"}
REL, ABS = 1e-5, 1e-7


def _normalise(value):
    """Drop run-dependent keys; file paths keep their name only."""
    if isinstance(value, dict):
        return {
            k: (Path(v).name if k == "file" and isinstance(v, str) else _normalise(v))
            for k, v in value.items()
            if k not in VOLATILE
        }
    if isinstance(value, list):
        return [_normalise(v) for v in value]
    return value


def _run(args: list[str]) -> dict:
    from iabcli.cli import app

    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    return _normalise(json.loads(res.stdout))


def analyze_output(layout: Path) -> dict:
    return _run(["analyze", str(layout), "--json"])


def synth_output(out_dir: Path) -> dict:
    args = ["synth", str(CANDIDATES), "--json", "-j", "1", "-q", "--size-top", "0"]
    return _run([*args, "-o", str(out_dir)])


def assert_close(got, want, where: str = "$") -> None:
    """Equal structure, equal strings and booleans, numbers within REL/ABS."""
    if isinstance(want, dict):
        assert isinstance(got, dict), where
        assert sorted(got) == sorted(want), f"{where}: keys {sorted(got)} != {sorted(want)}"
        for k in want:
            assert_close(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: length"
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_close(g, w, f"{where}[{i}]")
    elif isinstance(want, bool) or want is None or isinstance(want, str):
        assert got == want, f"{where}: {got!r} != {want!r}"
    else:
        assert isinstance(got, int | float) and not isinstance(got, bool), where
        assert math.isclose(got, want, rel_tol=REL, abs_tol=ABS), f"{where}: {got} != {want}"


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("IAB_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "iab-cache"))


@pytest.mark.parametrize("layout", LAYOUTS, ids=[p.stem for p in LAYOUTS])
def test_analyze_json_unchanged(layout):
    want = json.loads((GOLDEN / f"analyze-{layout.stem}.json").read_text())
    assert_close(analyze_output(layout), want)


def test_synth_json_unchanged(tmp_path):
    want = json.loads((GOLDEN / "synth-golden-ten.json").read_text())
    assert_close(synth_output(tmp_path / "rep"), want)


def test_comparison_detects_a_change():
    rec = {"a": [1.0, {"b": "x", "c": True}]}
    assert_close(rec, json.loads(json.dumps(rec)))
    with pytest.raises(AssertionError):
        assert_close({"a": [1.0001, {"b": "x", "c": True}]}, rec)
    with pytest.raises(AssertionError):
        assert_close({"a": [1.0, {"b": "x", "c": False}]}, rec)


def _update() -> None:
    import tempfile

    GOLDEN.mkdir(exist_ok=True)
    for layout in LAYOUTS:
        rec = analyze_output(layout)
        (GOLDEN / f"analyze-{layout.stem}.json").write_text(json.dumps(rec, indent=1) + "\n")
    with tempfile.TemporaryDirectory() as d:
        rec = synth_output(Path(d) / "rep")
    (GOLDEN / "synth-golden-ten.json").write_text(json.dumps(rec, indent=1) + "\n")


if __name__ == "__main__":
    if "--update" in sys.argv:
        _update()
