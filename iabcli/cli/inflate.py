"""``iab inflate sphere|membrane``: one IAB, pressure <-> deformation (the paper's SOFT IK).

Bare numbers are SI (m, Pa, rad); values may carry units (``"2.75 cm"``, ``"15 psi"``,
``"90 deg"``). The material is a bundled library entry (``--material``) or explicit constants.
The work is :mod:`iabcli.mechanics.inflation`; this module parses, calls and prints.
"""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ..errors import InputError
from . import _material as m
from . import _options as o
from ._app import app, option_quantity, print_json
from ._summaries import membrane_lines, sphere_lines

inflate_app = typer.Typer(
    help="One IAB: pressure <-> deformation (sphere shell or clamped membrane).",
    no_args_is_help=True,
)
app.add_typer(inflate_app, name="inflate")


def _stretch(value: float | None, option: str) -> float | None:
    if value is not None and not (math.isfinite(value) and value >= 1.0):
        raise InputError(f"must be >= 1 (inflation only; got {value:g})", key=option)
    return value


def _gauge(value: str | None, kind: str, option: str, note: str = "") -> float | None:
    v = option_quantity(value, kind, option)
    if v is not None and v < 0.0:
        raise InputError(f"must not be negative (got {value}{note})", key=option)
    return v


@inflate_app.command("sphere")
def sphere(
    inner_radius: str = typer.Option(
        ..., "--inner-radius", help="reference inner radius A (e.g. '2.75 cm')"
    ),
    outer_radius: str = typer.Option(..., "--outer-radius", help="reference outer radius B > A"),
    material: str | None = m.MATERIAL,
    c10: str | None = m.C10,
    c01: str | None = m.C01,
    c20: str | None = m.C20,
    c30: str | None = m.C30,
    c4: str | None = typer.Option(None, "--c4", help="fibre stiffness C4 (Pa), tension only"),
    fibre_angle: str | None = typer.Option(
        None, "--fibre-angle", help="fibre angle from the meridian (rad or '30 deg')"
    ),
    inner_stretch: float | None = typer.Option(None, "--inner-stretch", help="a/A >= 1"),
    pressure: str | None = typer.Option(None, "--pressure", help="gauge pressure (e.g. '1 psi')"),
    plot: Path | None = o.PLOT,
    json_out: bool = o.JSON,
) -> None:
    """Thick (hemi)spherical shell: pressure from inner stretch or stretch from pressure, with the
    limit point (eqs 10, 26, 30, 31 corrected; docs/model.md)."""
    from ..mechanics.errors import InflationDomainError
    from ..mechanics.inflation import inflate_sphere
    from ..report.inflation_plots import sphere_curve_figure

    a = o.positive_quantity(inner_radius, "length", "--inner-radius")
    b = o.positive_quantity(outer_radius, "length", "--outer-radius")
    if b <= a:
        raise InputError(
            f"outer radius must exceed the inner radius (got {outer_radius} <= {inner_radius})",
            key="--outer-radius",
        )
    which = o.one_of({"--inner-stretch": inner_stretch, "--pressure": pressure})
    o.check_outputs(plot=plot)
    energy = m.energy_from_options(material, c10, c01, c20, c30, c4, fibre_angle)
    lam = _stretch(inner_stretch, "--inner-stretch")
    p = _gauge(pressure, "pressure", "--pressure", "; pressures are gauge")
    try:
        res = inflate_sphere(energy, a, b, inner_stretch=lam, pressure_pa=p)
    except InflationDomainError as exc:
        raise InputError(str(exc), key=which) from None
    if plot is not None:
        o.write_plot(plot, sphere_curve_figure, res)
    if json_out:
        print_json(res.as_record())
        return
    typer.echo("\n".join(sphere_lines(res.as_record())))


@inflate_app.command("membrane")
def membrane(
    radius: str = typer.Option(..., "--radius", help="disc radius a (e.g. '2.75 cm')"),
    thickness: str = typer.Option(..., "--thickness", help="wall thickness H (e.g. '2.5 mm')"),
    material: str | None = m.MATERIAL,
    c10: str | None = m.C10,
    c01: str | None = m.C01,
    c20: str | None = m.C20,
    c30: str | None = m.C30,
    ring_c4: str | None = typer.Option(
        None, "--ring-c4", help="hoop ring stiffness C4 (Pa; 0 = none; default 1 MPa)"
    ),
    pole_stretch: float | None = typer.Option(
        None, "--pole-stretch", help="stretch at the pole > 1"
    ),
    pressure: str | None = typer.Option(None, "--pressure", help="gauge pressure (e.g. '5 psi')"),
    apex_height: str | None = typer.Option(None, "--apex-height", help="free apex height"),
    standoff: str | None = typer.Option(
        None, "--standoff", help="plane (head) distance from the base along the axis"
    ),
    plot: Path | None = o.PLOT,
    json_out: bool = o.JSON,
) -> None:
    """Clamped flat disc with hoop rings (the physical IAB): free inflation on the stable branch,
    and with --standoff the contact against a plane (force, stiffness, gain, patch radius)."""
    from ..mechanics.actuator import DEFAULT_RING_C4_PA
    from ..mechanics.errors import InflationDomainError
    from ..mechanics.inflation import inflate_membrane
    from ..report.inflation_plots import membrane_curve_figure

    a, h_wall = o.disc_geometry(radius, thickness)
    which = o.one_of(
        {"--pole-stretch": pole_stretch, "--pressure": pressure, "--apex-height": apex_height}
    )
    s = o.optional_positive(standoff, "length", "--standoff")
    o.check_outputs(plot=plot)
    c4 = _gauge(ring_c4, "pressure", "--ring-c4")
    energy = m.energy_from_options(material, c10, c01, c20, c30, None, None).with_fibre(
        DEFAULT_RING_C4_PA if c4 is None else c4
    )
    lam = _stretch(pole_stretch, "--pole-stretch")
    p = _gauge(pressure, "pressure", "--pressure", "; pressures are gauge")
    h = _gauge(apex_height, "length", "--apex-height")
    try:
        res = inflate_membrane(
            energy, a, h_wall, pole_stretch=lam, pressure_pa=p, apex_height_m=h, standoff_m=s
        )
    except InflationDomainError as exc:
        raise o.located_domain_error(exc, {"standoff": "--standoff"}, which) from None
    if plot is not None:
        o.write_plot(plot, membrane_curve_figure, res)
    if json_out:
        print_json(res.as_record())
        return
    typer.echo("\n".join(membrane_lines(res.as_record())))
