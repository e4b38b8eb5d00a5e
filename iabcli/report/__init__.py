"""Reports and figures: the report folder writer (:mod:`.writer`), the figure and report builders
of each command (``figures``, ``manipulability_report``, ``synthesis_report``,
``control_plots``). Submodules import matplotlib; import them where they are used."""

from __future__ import annotations

__all__ = ["control_plots", "figures", "manipulability_report", "synthesis_report", "writer"]
