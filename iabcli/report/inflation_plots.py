"""Figures of ``iab inflate``: the pressure curve of a sphere or a clamped membrane with the
solved state (encoded image bytes; the caller writes them)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .calibration_plots import _pyplot, figure_bytes

if TYPE_CHECKING:
    from ..mechanics.inflation import MembraneInflation, SphereInflation

__all__ = ["membrane_curve_figure", "sphere_curve_figure"]


def sphere_curve_figure(res: SphereInflation, fmt: str = "png") -> bytes:
    """Pressure against inner stretch, the state and the limit point."""
    plt = _pyplot()
    rec = res.as_record()
    lim = res.limit
    top = max(3.0, 1.5 * (lim.stretch if lim else 1.0), 1.2 * float(res.state.inner_stretch))
    lam = np.linspace(1.0, top, 400)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(lam, res.shell.pressure_pa(lam) / 1e3, label="P(inner stretch)")
    ax.plot([rec["inner_stretch"]], [float(res.state.pressure_pa) / 1e3], "o", label="state")
    if lim is not None:
        ax.plot([lim.stretch], [lim.pressure_pa / 1e3], "s", label="limit point")
    ax.set_xlabel("inner stretch a/A")
    ax.set_ylabel("pressure (kPa)")
    ax.set_title("thick sphere inflation")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return figure_bytes(fig, fmt)


def membrane_curve_figure(res: MembraneInflation, fmt: str = "png") -> bytes:
    """Pressure against free apex height on the stable branch, the state, limit and standoff."""
    plt = _pyplot()
    br = res.membrane.free_branch
    st = res.state
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(1e3 * br.apex_height_m, br.pressure_pa / 1e3, label="free inflation")
    ax.plot([1e3 * st.apex_height_m[0]], [st.pressure_pa[0] / 1e3], "o", label="state")
    if res.limit is not None:
        ax.axhline(res.limit.pressure_pa / 1e3, ls="--", color="gray", label="limit pressure")
    if res.contact is not None:
        ax.axvline(1e3 * res.contact.standoff_m, ls=":", color="k", label="standoff")
    ax.set_xlabel("apex height (mm)")
    ax.set_ylabel("pressure (kPa)")
    ax.set_title("clamped membrane inflation")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return figure_bytes(fig, fmt)
