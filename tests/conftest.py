"""Shared test set-up: headless plotting, paths to the bundled files, a valid layout text."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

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
