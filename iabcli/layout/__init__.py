"""Input files at the boundary: schema, YAML with line numbers, units, validation."""

from .loader import LoadedLayout, file_sha256, load_layout
from .schema import Layout, layout_json_schema

__all__ = ["Layout", "LoadedLayout", "file_sha256", "layout_json_schema", "load_layout"]
