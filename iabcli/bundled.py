"""Paths of the bundled files (mechanisms, material library), installed or in a checkout."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

DEFAULT_LAYOUT = "paper-8iab.yaml"
DEFAULT_CANDIDATES = "candidates/head-24.yaml"


def data_dir() -> Path:
    return Path(str(resources.files("iabcli") / "data"))


def mechanisms_dir() -> Path:
    """``mechanisms/`` of the checkout, or its copy installed inside the package."""
    return data_dir() / "mechanisms"


def bundled(name: str) -> Path:
    """A bundled mechanism file, e.g. ``bundled("paper-8iab.yaml")``."""
    return mechanisms_dir() / name


def default_layout() -> Path:
    return bundled(DEFAULT_LAYOUT)


def default_candidates() -> Path:
    return bundled(DEFAULT_CANDIDATES)
