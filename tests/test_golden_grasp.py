"""Behaviour is unchanged by refactoring: ``iab analyze --json`` on every bundled layout and
``iab synth --json`` on a small candidate set match recorded outputs (issue 11, "How it is
shown"), within float tolerance (the shared harness: tests/golden_harness.py).

Regenerate (only when a change of the numbers is intended, in its own commit saying why)::

    python tests/golden_harness.py grasp      # or: python tests/test_golden_grasp.py --update
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run as a script: --update

from golden_harness import LAYOUTS, cases, differences, mismatches, record_all

CASES = cases("grasp")


def test_every_bundled_layout_is_a_case():
    names = {c.name for c in CASES}
    assert {f"analyze-{p.stem}" for p in LAYOUTS} <= names and len(LAYOUTS) >= 4


def test_comparison_detects_a_change():
    rec = {"a": [1.0, {"b": "x", "c": True}]}
    assert mismatches(rec, {"a": [1.0, {"c": True, "b": "x"}]}, 1e-5, 1e-7) == []
    assert mismatches({"a": [1.0001, {"b": "x", "c": True}]}, rec, 1e-5, 1e-7)
    assert mismatches({"a": [1.0, {"b": "x", "c": False}]}, rec, 1e-5, 1e-7)


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("IAB_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "iab-cache"))


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_json_unchanged(case, tmp_path):
    diff = differences(case, tmp_path)
    assert not diff, "\n".join(diff[:20])


if __name__ == "__main__":
    if "--update" in sys.argv:
        record_all(["grasp"])
