"""Recorded outputs of ``iab schedule --json`` and ``iab simulate --json`` on the bundled files.

Behaviour must not change silently: each case runs the real command on the bundled paper-8iab
layout and compares every JSON value with tests/golden/control/<case>.json (floats within a
relative 1e-6 / absolute 1e-9 tolerance; wall-clock timings and temporary paths are left out;
the shared harness: tests/golden_harness.py). A change of behaviour that is meant regenerates
the files in a commit of its own, saying why:

    python tests/golden_harness.py control   # or: IAB_REGEN_GOLDEN=1 python -m pytest <this file>
"""

from __future__ import annotations

import os

import pytest
from golden_harness import cases, differences, record

CASES = cases("control")


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("IAB_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "iab-cache"))


@pytest.mark.parametrize(
    "case",
    [pytest.param(c, marks=pytest.mark.slow) if c.slow else c for c in CASES],
    ids=[c.name for c in CASES],
)
def test_golden(case, tmp_path):
    if os.environ.get("IAB_REGEN_GOLDEN") == "1":
        record(case, tmp_path)
    diff = differences(case, tmp_path)
    assert not diff, "\n".join(diff[:20])
