"""The workflow layer: one library call per command that reads files (the boundary), on top of the
pure numeric core. The CLI parses options, makes one of these calls and prints; every call
returns a frozen result with ``as_record()``.

- :func:`analyze_layout` — ``iab analyze`` / ``iab manipulability report``
- :func:`synthesize_candidates` — ``iab synth``

The other commands' calls live beside their concepts where they take loaded objects only
(``iabcli.control.runs``, ``iabcli.mechanics.inflation``, ``iabcli.mechanics.calibration``,
``iabcli.rig.runner``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .analyze import analyze_layout
    from .synthesize import SynthesisRun, problem_from_candidates, synthesize_candidates

# The names load on first use (PEP 562): ``iab analyze`` must not pay for the synthesis code.
_EXPORTS = {
    "analyze_layout": "analyze",
    "SynthesisRun": "synthesize",
    "problem_from_candidates": "synthesize",
    "synthesize_candidates": "synthesize",
}

__all__ = ["SynthesisRun", "analyze_layout", "problem_from_candidates", "synthesize_candidates"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
