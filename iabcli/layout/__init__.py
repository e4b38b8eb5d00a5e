"""Input files at the boundary: the bounded reader, schema, YAML with line numbers, units,
validation, and the file kinds (layouts, candidate sets, trajectories, schedules, tensile CSVs).

The names below load on first use (PEP 562), so importing one submodule, such as the bounded
reader, does not pull in pydantic and pint.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .loader import LoadedLayout, file_sha256, load_layout
    from .schema import Layout, layout_json_schema

_EXPORTS = {
    "Layout": "schema",
    "LoadedLayout": "loader",
    "file_sha256": "loader",
    "layout_json_schema": "schema",
    "load_layout": "loader",
}

__all__ = ["Layout", "LoadedLayout", "file_sha256", "layout_json_schema", "load_layout"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
