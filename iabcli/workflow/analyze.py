"""``iab analyze`` as one library call on a file: :func:`analyze_layout` loads and validates the
layout (the boundary: file, line and key in every error) and runs the pure
:func:`iabcli.analysis.analyze_mechanism` on it.
"""

from __future__ import annotations

from pathlib import Path

from ..analysis import LayoutAnalysis, analyze_mechanism
from ..mechanism import Mechanism

__all__ = ["analyze_layout"]


def analyze_layout(source: str | Path | Mechanism | None = None) -> LayoutAnalysis:
    """The full analysis of a layout file, a built mechanism, or (``None``) the bundled default.

    Bad input in a file raises :class:`~iabcli.errors.InputError` naming its line.
    """
    if isinstance(source, Mechanism):
        return analyze_mechanism(source)
    from ..bundled import default_layout
    from ..layout import load_layout
    from ..layout.model import build_mechanism

    loaded = load_layout(Path(source) if source is not None else default_layout())
    return analyze_mechanism(build_mechanism(loaded), loaded)
