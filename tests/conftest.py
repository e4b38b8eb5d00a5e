"""Shared test set-up: headless plotting, one actuator-table cache per run, bundled paths."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")

# One fresh actuator-table cache for the whole run (pytest-xdist workers and the `iab`
# subprocesses the tests start inherit it): tables are solved once per run, never read from a
# developer's own cache, and removed by the process that made the folder.
if "IAB_CACHE_DIR" not in os.environ:
    _cache = tempfile.mkdtemp(prefix="iab-test-cache-")
    os.environ["IAB_CACHE_DIR"] = _cache
    atexit.register(shutil.rmtree, _cache, True)

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
MECHANISMS = REPO / "mechanisms"


@pytest.fixture
def repo() -> Path:
    return REPO


@pytest.fixture
def mechanisms() -> Path:
    return MECHANISMS
