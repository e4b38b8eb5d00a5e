"""Human-readable summaries of the mechanics commands (``iab inflate``, ``iab calibrate``):
each turns the command's JSON record into the lines it prints (mm, kPa and psi for people)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from ..units import PSI_PA
from ._app import print_json

__all__ = ["bench_lines", "emit_entry", "membrane_lines", "sphere_lines", "tensile_lines"]


def _psi(pa: float) -> str:
    return f"{pa / 1e3:.5g} kPa ({pa / PSI_PA:.4g} psi)"


def sphere_lines(rec: dict[str, Any]) -> list[str]:
    """The human-readable summary of ``iab inflate sphere``."""
    lines: list[str] = []
    a, b = rec["inner_radius_m"], rec["outer_radius_m"]
    lines.append(f"sphere A = {1e3 * a:.4g} mm, B = {1e3 * b:.4g} mm, {rec['material']}")
    lines.append(f"  pressure      {_psi(rec['pressure_pa'])}")
    lines.append(
        f"  inner stretch {rec['inner_stretch']:.6g}   outer stretch {rec['outer_stretch']:.6g}"
    )
    lines.append(f"  apex rise     {1e3 * rec['apex_rise_m']:.4g} mm")
    if rec["limit_pressure_pa"] is not None:
        lines.append(
            f"  limit point   {_psi(rec['limit_pressure_pa'])} at inner stretch "
            f"{rec['limit_inner_stretch']:.5g}: snap-through above it"
        )
    else:
        lines.append("  limit point   none (pressure rises monotonically)")
    return lines


def membrane_lines(rec: dict[str, Any]) -> list[str]:
    """The human-readable summary of ``iab inflate membrane``."""
    lines: list[str] = []
    lines.append(
        f"membrane a = {1e3 * rec['radius_m']:.4g} mm, H = {1e3 * rec['thickness_m']:.4g} mm, "
        f"{rec['material']}"
    )
    lines.append(f"  pressure     {_psi(rec['pressure_pa'])}")
    lines.append(
        f"  pole stretch {rec['pole_stretch']:.6g}   apex height {1e3 * rec['apex_height_m']:.4g} mm"
        f"   volume {1e6 * rec['volume_m3']:.4g} cm^3"
    )
    if rec["limit_pressure_pa"] is not None:
        lines.append(f"  limit point  {_psi(rec['limit_pressure_pa'])}: snap-through above it")
    else:
        lines.append("  limit point  none in the solved range")
    if "standoff_m" not in rec:
        return lines
    s = rec["standoff_m"]
    if rec["in_contact"]:
        lines.append(
            f"  contact at standoff {1e3 * s:.4g} mm: force {rec['normal_force_n']:.4g} N, "
            f"patch radius {1e3 * rec['contact_radius_m']:.4g} mm"
        )
        lines.append(
            f"    stiffness {rec['normal_stiffness_n_per_m']:.4g} N/m, gain "
            f"{1e3 * rec['force_gain_n_per_pa']:.4g} N/kPa"
        )
    else:
        tp = rec["touch_pressure_pa"]
        lines.append(
            f"  no contact at standoff {1e3 * s:.4g} mm (touches at "
            + (f"{tp / 1e3:.4g} kPa)" if tp is not None else "no pressure in range)")
        )
    return lines


def bench_lines(rec: dict[str, Any], bench: Path) -> list[str]:
    """The human-readable summary of ``iab calibrate BENCH.csv``."""
    std = rec["std_errors"]
    lines = [
        f"calibrated IAB type {rec['type']!r} from {bench} ({rec['n_height']} height rows, "
        f"{rec['n_force']} force rows; model {rec['model']}, ring "
        f"{'fitted' if rec['ring_fitted'] else 'fixed'})"
    ]
    for k, v in rec["params"].items():
        v0 = v[0] if isinstance(v, list) else v
        unit = "" if k == "alpha" else " Pa"
        lines.append(f"  {k:<8}{v0:12.6g}{unit}  +- {std.get(k, float('nan')):.3g}")
    lines.append(
        f"  ring_c4 {rec['ring_c4_pa']:12.6g} Pa  "
        + (f"+- {std['ring_c4']:.3g}" if "ring_c4" in std else "(fixed)")
    )
    if rec["n_height"]:
        lines.append(
            f"  apex height: RMSE {1e3 * rec['rmse_height_m']:.3g} mm, R^2 {rec['r2_height']:.5f}"
        )
    if rec["n_force"]:
        lines.append(f"  force:       RMSE {rec['rmse_force_n']:.3g} N, R^2 {rec['r2_force']:.5f}")
    if not rec["converged"]:
        lines.append(f"  warning: the fit did not converge ({rec['message']})")
    return lines


def tensile_lines(rec: dict[str, Any]) -> list[str]:
    """The human-readable summary of ``iab calibrate --tensile``."""
    from ..layout.entries import fitted_parameter_rows

    a, b = rec["stretch_range"]
    many = "" if rec["terms"] == 1 else f" ({rec['terms']} terms)"
    lines = [
        f"fitted {rec['model']}{many} to {rec['tensile_file']} ({rec['n_points']} of "
        f"{rec['n_rows']} points, stretch {a:.4g} to {b:.4g})"
    ]
    for k, v, e in fitted_parameter_rows(rec["params"], rec["std_errors"]):
        unit = "" if k.startswith("alpha") else " Pa"
        lines.append(f"  {k:<8}{v:14.6g}{unit}  +- {e:.3g}")
    lines.append(f"  nominal stress: RMSE {rec['rmse_pa'] / 1e3:.4g} kPa, R^2 {rec['r2']:.5f}")
    if not rec["converged"]:
        lines.append(f"  warning: the fit did not converge ({rec['message']})")
    lines.append(f"  valid for inflation: {'yes' if rec['valid_for_inflation'] else 'no'}")
    return lines


def emit_entry(
    rec: dict[str, Any],
    yaml_text: str | None,
    out: Path | None,
    json_out: bool,
    lines: list[str],
) -> None:
    """Write the YAML entry (when there is one and ``out`` is given), then print the JSON
    record or the summary lines followed by the entry (or where it was written)."""
    from ..fileio import atomic_write_text

    if out is not None and yaml_text is not None:
        atomic_write_text(out, yaml_text)
    if json_out:
        print_json(rec)
        return
    for line in lines:
        typer.echo(line)
    if yaml_text is None:
        return
    if out is not None:
        typer.echo(f"wrote {out}")
    else:
        typer.echo("")
        typer.echo(yaml_text.rstrip())
