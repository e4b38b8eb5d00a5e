"""Figures of ``iab calibrate``: bench data against the fitted membrane, a tensile curve against
the fitted strain energy. Each returns the encoded image (PNG, PDF or SVG bytes); the caller
writes it (atomically)."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..mechanics.calibration import BenchCalibration, TensileCalibration

__all__ = ["PLOT_FORMATS", "bench_fit_figure", "figure_bytes", "tensile_fit_figure"]

#: Accepted plot file suffixes.
PLOT_FORMATS = (".png", ".pdf", ".svg")


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_bytes(fig: Figure, fmt: str) -> bytes:
    """Encode ``fig`` as ``fmt`` (``png``, ``pdf`` or ``svg``; 120 dpi, tight box) and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt.lower(), dpi=120, bbox_inches="tight")
    _pyplot().close(fig)
    return buf.getvalue()


def bench_fit_figure(cal: BenchCalibration, fmt: str = "png") -> bytes:
    """Free apex height and contact force against pressure: bench points and model lines."""
    plt = _pyplot()
    data, res = cal.data, cal.fit
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    ih = data.is_height
    if ih.any():
        o = np.argsort(data.pressure_pa[ih])
        axes[0].plot(
            data.pressure_pa[ih][o] / 1e3, 1e3 * data.apex_height_m[ih][o], "o", label="bench"
        )
        axes[0].plot(
            data.pressure_pa[ih][o] / 1e3, 1e3 * res.predicted_height_m[ih][o], "-", label="model"
        )
    axes[0].set_xlabel("pressure (kPa)")
    axes[0].set_ylabel("free apex height (mm)")
    axes[0].grid(True, alpha=0.3)
    axes[0].legend()
    jf = data.is_force
    for s in np.unique(data.standoff_m[jf]):
        sel = jf & (data.standoff_m == s)
        o = np.argsort(data.pressure_pa[sel])
        line = axes[1].plot(
            data.pressure_pa[sel][o] / 1e3,
            res.predicted_force_n[sel][o],
            "-",
            label=f"model, s = {1e3 * s:g} mm",
        )[0]
        axes[1].plot(
            data.pressure_pa[sel][o] / 1e3, data.force_n[sel][o], "o", color=line.get_color()
        )
    axes[1].set_xlabel("pressure (kPa)")
    axes[1].set_ylabel("normal force (N)")
    axes[1].grid(True, alpha=0.3)
    if jf.any():
        axes[1].legend()
    fig.suptitle(f"calibration of {cal.type_name}")
    return figure_bytes(fig, fmt)


def tensile_fit_figure(cal: TensileCalibration, fmt: str = "png") -> bytes:
    """Nominal stress against stretch (fitted and unused points, the model) and the residuals."""
    plt = _pyplot()
    fit, lam, y = cal.fit, cal.stretch, cal.nominal_stress_pa
    lo, hi = fit.stretch_range
    used = (lam >= lo) & (lam <= hi)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].plot(lam[used], y[used] / 1e3, ".", ms=3, label=f"fitted data ({fit.n_points})")
    if (~used).any():
        axes[0].plot(lam[~used], y[~used] / 1e3, ".", ms=3, color="0.6", label="not fitted")
    grid = np.linspace(min(1.0, float(lam.min())), float(lam.max()), 400)
    axes[0].plot(grid, fit.nominal_stress_pa(grid) / 1e3, "-", label=f"{fit.model} fit")
    axes[0].axvline(hi, color="0.8", lw=0.8)
    axes[0].set_xlabel("stretch")
    axes[0].set_ylabel("nominal stress (kPa)")
    axes[0].grid(True, alpha=0.3)
    axes[0].legend()
    axes[1].plot(lam[used], (fit.nominal_stress_pa(lam[used]) - y[used]) / 1e3, ".", ms=3)
    axes[1].axhline(0.0, color="0.5", lw=0.8)
    axes[1].set_xlabel("stretch")
    axes[1].set_ylabel("model - data (kPa)")
    axes[1].grid(True, alpha=0.3)
    fig.suptitle(f"{cal.material_name}: R^2 {fit.r2:.5f}, RMSE {fit.rmse_pa / 1e3:.3g} kPa")
    return figure_bytes(fig, fmt)
