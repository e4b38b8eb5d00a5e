"""``iab inflate sphere|membrane``: one IAB, pressure <-> deformation (the paper's SOFT IK).

Bare numbers are SI (m, Pa, rad); values may carry units (``"2.75 cm"``, ``"15 psi"``,
``"90 deg"``). The material is a bundled library entry (``--material``) or explicit constants.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import typer

from ..errors import InputError
from ._app import app, option_quantity, print_json

PSI_PA = 6894.757293168361

inflate_app = typer.Typer(
    help="One IAB: pressure <-> deformation (sphere shell or clamped membrane).",
    no_args_is_help=True,
)
app.add_typer(inflate_app, name="inflate")


# ------------------------------------------------------------------------------- shared helpers
def _positive(value: str | None, kind: str, option: str, *, required: bool = True):
    out = option_quantity(value, kind, option)
    if out is None:
        if required:
            raise InputError("missing (expected a value)", key=option)
        return None
    if not out > 0.0:
        raise InputError(f"must be positive (got {value})", key=option)
    return out


def energy_from_options(
    material: str | None,
    c10: str | None,
    c01: str | None,
    c20: str | None,
    c30: str | None,
    c4: str | None,
    fibre_angle: str | None,
):
    """The strain energy from ``--material`` or the explicit constants (InputError if invalid)."""
    from ..layout.materials import library_material
    from ..mechanics.energies import make_energy

    explicit = [
        o
        for o, v in (("--c10", c10), ("--c01", c01), ("--c20", c20), ("--c30", c30))
        if v is not None
    ]
    c4_pa = option_quantity(c4, "pressure", "--c4") if c4 is not None else 0.0
    if c4_pa < 0.0:
        raise InputError(f"must not be negative (got {c4})", key="--c4")
    angle = math.pi / 2
    if fibre_angle is not None:
        angle = option_quantity(fibre_angle, "angle", "--fibre-angle")
        if not 0.0 <= angle <= math.pi:
            raise InputError(
                f"fibre angle {fibre_angle} is outside [0, pi] rad (bare numbers are "
                f"radians; write e.g. '90 deg')",
                key="--fibre-angle",
            )
    if material is not None:
        if explicit:
            raise InputError(
                f"give either --material or constants, not both (got {explicit[0]})",
                key="--material",
            )
        try:
            mat = library_material(material)
        except InputError as exc:
            raise exc.located(key="--material") from None
        try:
            return make_energy(mat.model, mat.params(), c4_pa=c4_pa, fibre_angle_rad=angle)
        except ValueError as exc:
            raise InputError(str(exc), key="--material") from None
    if c10 is None:
        raise InputError(
            "give --material NAME or the constants --c10 [--c01 | --c20 --c30]",
            key="--c10" if explicit else "--material",
        )
    vals = {
        k: option_quantity(v, "pressure", f"--{k}")
        for k, v in (("c10", c10), ("c01", c01), ("c20", c20), ("c30", c30))
        if v is not None
    }
    if ("c20" in vals or "c30" in vals) and "c01" in vals:
        raise InputError(
            "--c01 (Mooney-Rivlin) and --c20/--c30 (Yeoh) cannot be combined", key="--c01"
        )
    model = "yeoh" if ("c20" in vals or "c30" in vals) else "mooney-rivlin"
    try:
        return make_energy(model, vals, c4_pa=c4_pa, fibre_angle_rad=angle)
    except ValueError as exc:
        msg = str(exc)
        key = next(
            (f"--{k}" for k in ("c01", "c20", "c30") if k.upper() in msg and k in vals), "--c10"
        )
        raise InputError(msg, key=key) from None


def _one_of(options: dict[str, object]) -> str:
    given = [k for k, v in options.items() if v is not None]
    if len(given) != 1:
        names = " | ".join(options)
        raise InputError(
            f"give exactly one of {names} (got {', '.join(given) or 'none'})",
            key=given[1] if len(given) > 1 else next(iter(options)),
        )
    return given[0]


def _save_plot(fig, path: Path) -> None:
    from ..fileio import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", dpi=120, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def _check_plot_path(plot: Path | None) -> None:
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(
            f"unsupported plot format {plot.suffix!r} (expected .png, .pdf or .svg)", key="--plot"
        )


_MAT_HELP = "bundled material name (e.g. dragon-skin-10)"


# ------------------------------------------------------------------------------- sphere
@inflate_app.command("sphere")
def sphere(
    inner_radius: str = typer.Option(
        ..., "--inner-radius", help="reference inner radius A (e.g. '2.75 cm')"
    ),
    outer_radius: str = typer.Option(..., "--outer-radius", help="reference outer radius B > A"),
    material: str | None = typer.Option(None, "--material", help=_MAT_HELP),
    c10: str | None = typer.Option(None, "--c10", help="C10 (Pa); with --c01: Mooney-Rivlin"),
    c01: str | None = typer.Option(None, "--c01", help="Mooney-Rivlin C01 >= 0 (Pa)"),
    c20: str | None = typer.Option(None, "--c20", help="Yeoh C20 (Pa)"),
    c30: str | None = typer.Option(None, "--c30", help="Yeoh C30 (Pa)"),
    c4: str | None = typer.Option(None, "--c4", help="fibre stiffness C4 (Pa), tension only"),
    fibre_angle: str | None = typer.Option(
        None, "--fibre-angle", help="fibre angle from the meridian (rad or '30 deg')"
    ),
    inner_stretch: float | None = typer.Option(None, "--inner-stretch", help="a/A >= 1"),
    pressure: str | None = typer.Option(None, "--pressure", help="gauge pressure (e.g. '1 psi')"),
    plot: Path | None = typer.Option(None, "--plot", help="write the pressure curve (PNG/PDF/SVG)"),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
) -> None:
    """Thick (hemi)spherical shell: pressure from inner stretch or stretch from pressure, with the
    limit point (eqs 10, 26, 30, 31 corrected; docs/model.md)."""
    from ..mechanics.sphere import InflationDomainError, SphereShell

    a = _positive(inner_radius, "length", "--inner-radius")
    b = _positive(outer_radius, "length", "--outer-radius")
    if b <= a:
        raise InputError(
            f"outer radius must exceed the inner radius (got {outer_radius} <= {inner_radius})",
            key="--outer-radius",
        )
    which = _one_of({"--inner-stretch": inner_stretch, "--pressure": pressure})
    _check_plot_path(plot)
    energy = energy_from_options(material, c10, c01, c20, c30, c4, fibre_angle)
    shell = SphereShell(energy, a, b)
    try:
        if which == "--inner-stretch":
            if not (math.isfinite(inner_stretch) and inner_stretch >= 1.0):
                raise InputError(
                    f"must be >= 1 (inflation only; got {inner_stretch:g})", key="--inner-stretch"
                )
            st = shell.state(inner_stretch=inner_stretch)
        else:
            p = option_quantity(pressure, "pressure", "--pressure")
            if p < 0.0:
                raise InputError(
                    f"must not be negative (got {pressure}; pressures are gauge)", key="--pressure"
                )
            st = shell.state(pressure_pa=p)
    except InflationDomainError as exc:
        raise InputError(str(exc), key=which) from None
    lim = shell.limit_point
    rec = {
        "model": "sphere",
        "material": energy.describe(),
        "inner_radius_m": a,
        "outer_radius_m": b,
        "pressure_pa": float(st.pressure_pa),
        "inner_stretch": float(st.inner_stretch),
        "outer_stretch": float(st.outer_stretch),
        "apex_rise_m": float(st.apex_rise_m),
        "limit_pressure_pa": lim.pressure_pa if lim else None,
        "limit_inner_stretch": lim.stretch if lim else None,
    }
    if plot is not None:
        _plot_sphere(shell, rec, plot)
    if json_out:
        print_json(rec)
        return
    typer.echo(f"sphere A = {1e3 * a:.4g} mm, B = {1e3 * b:.4g} mm, {rec['material']}")
    typer.echo(
        f"  pressure      {rec['pressure_pa'] / 1e3:.5g} kPa ({rec['pressure_pa'] / PSI_PA:.4g} psi)"
    )
    typer.echo(
        f"  inner stretch {rec['inner_stretch']:.6g}   outer stretch {rec['outer_stretch']:.6g}"
    )
    typer.echo(f"  apex rise     {1e3 * rec['apex_rise_m']:.4g} mm")
    if lim:
        typer.echo(
            f"  limit point   {lim.pressure_pa / 1e3:.5g} kPa ({lim.pressure_pa / PSI_PA:.4g} psi) "
            f"at inner stretch {lim.stretch:.5g}: snap-through above it"
        )
    else:
        typer.echo("  limit point   none (pressure rises monotonically)")


def _plot_sphere(shell, rec, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    top = max(3.0, 1.5 * (rec["limit_inner_stretch"] or 1.0), 1.2 * rec["inner_stretch"])
    lam = np.linspace(1.0, top, 400)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(lam, shell.pressure_pa(lam) / 1e3, label="P(inner stretch)")
    ax.plot([rec["inner_stretch"]], [rec["pressure_pa"] / 1e3], "o", label="state")
    if rec["limit_pressure_pa"] is not None:
        ax.plot(
            [rec["limit_inner_stretch"]], [rec["limit_pressure_pa"] / 1e3], "s", label="limit point"
        )
    ax.set_xlabel("inner stretch a/A")
    ax.set_ylabel("pressure (kPa)")
    ax.set_title("thick sphere inflation")
    ax.grid(True, alpha=0.3)
    ax.legend()
    _save_plot(fig, path)
    plt.close(fig)


# ------------------------------------------------------------------------------- membrane
@inflate_app.command("membrane")
def membrane(
    radius: str = typer.Option(..., "--radius", help="disc radius a (e.g. '2.75 cm')"),
    thickness: str = typer.Option(..., "--thickness", help="wall thickness H (e.g. '2.5 mm')"),
    material: str | None = typer.Option(None, "--material", help=_MAT_HELP),
    c10: str | None = typer.Option(None, "--c10", help="C10 (Pa); with --c01: Mooney-Rivlin"),
    c01: str | None = typer.Option(None, "--c01", help="Mooney-Rivlin C01 >= 0 (Pa)"),
    c20: str | None = typer.Option(None, "--c20", help="Yeoh C20 (Pa)"),
    c30: str | None = typer.Option(None, "--c30", help="Yeoh C30 (Pa)"),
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
    plot: Path | None = typer.Option(None, "--plot", help="write the pressure curve (PNG/PDF/SVG)"),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
) -> None:
    """Clamped flat disc with hoop rings (the physical IAB): free inflation on the stable branch,
    and with --standoff the contact against a plane (force, stiffness, gain, patch radius)."""
    import numpy as np

    from ..mechanics.actuator import DEFAULT_RING_C4_PA
    from ..mechanics.errors import InflationDomainError
    from ..mechanics.membrane import ClampedMembrane

    a = _positive(radius, "length", "--radius")
    h_wall = _positive(thickness, "length", "--thickness")
    if h_wall >= a:
        raise InputError(
            f"wall as thick as the disc is wide (got {thickness}, expected < radius {radius})",
            key="--thickness",
        )
    which = _one_of(
        {"--pole-stretch": pole_stretch, "--pressure": pressure, "--apex-height": apex_height}
    )
    s = _positive(standoff, "length", "--standoff", required=False)
    _check_plot_path(plot)
    c4 = (
        DEFAULT_RING_C4_PA if ring_c4 is None else option_quantity(ring_c4, "pressure", "--ring-c4")
    )
    if c4 < 0.0:
        raise InputError(f"must not be negative (got {ring_c4})", key="--ring-c4")
    energy = energy_from_options(material, c10, c01, c20, c30, None, None).with_fibre(c4)
    mem = ClampedMembrane(energy, a, h_wall)
    try:
        if which == "--pole-stretch":
            if not (math.isfinite(pole_stretch) and pole_stretch >= 1.0):
                raise InputError(
                    f"must be >= 1 (inflation only; got {pole_stretch:g})", key="--pole-stretch"
                )
            st = mem.free_state(pole_stretch=np.array([pole_stretch]))
        elif which == "--pressure":
            p = option_quantity(pressure, "pressure", "--pressure")
            if p < 0.0:
                raise InputError(
                    f"must not be negative (got {pressure}; pressures are gauge)", key="--pressure"
                )
            st = mem.free_state(pressure_pa=np.array([p]))
        else:
            hgt = option_quantity(apex_height, "length", "--apex-height")
            if hgt < 0.0:
                raise InputError(f"must not be negative (got {apex_height})", key="--apex-height")
            st = mem.free_state(apex_height_m=np.array([hgt]))
    except InflationDomainError as exc:
        raise InputError(str(exc), key=which) from None
    lim = mem.limit_point
    p_pa = float(st.pressure_pa[0])
    rec = {
        "model": "membrane",
        "material": energy.describe(),
        "radius_m": a,
        "thickness_m": h_wall,
        "ring_c4_pa": c4,
        "pressure_pa": p_pa,
        "pole_stretch": float(st.pole_stretch[0]),
        "apex_height_m": float(st.apex_height_m[0]),
        "volume_m3": float(st.volume_m3[0]),
        "limit_pressure_pa": lim.pressure_pa if lim else None,
    }
    if s is not None:
        if p_pa <= 0.0:
            raise InputError("a contact needs a positive pressure", key=which)
        dp, ds = 1e-4 * p_pa, 1e-4 * s
        pts_p = np.array([p_pa, p_pa + dp, p_pa - dp, p_pa, p_pa])
        pts_s = np.array([s, s, s, s + ds, s - ds])
        try:
            cs = mem.contact_state(pts_p, pts_s)
        except InflationDomainError as exc:
            raise InputError(str(exc), key="--standoff") from None
        f = cs.normal_force_n
        rec.update(
            {
                "standoff_m": s,
                "in_contact": bool(cs.in_contact[0]),
                "contact_radius_m": float(cs.contact_radius_m[0]),
                "normal_force_n": float(f[0]),
                "normal_stiffness_n_per_m": (
                    float(-(f[3] - f[4]) / (2 * ds))
                    if cs.in_contact[3] and cs.in_contact[4]
                    else 0.0
                ),
                "force_gain_n_per_pa": float((f[1] - f[2]) / (2 * dp))
                if cs.in_contact[0]
                else 0.0,
                "touch_pressure_pa": _touch(mem, s),
            }
        )
    if plot is not None:
        _plot_membrane(mem, rec, plot)
    if json_out:
        print_json(rec)
        return
    typer.echo(f"membrane a = {1e3 * a:.4g} mm, H = {1e3 * h_wall:.4g} mm, {rec['material']}")
    typer.echo(f"  pressure     {p_pa / 1e3:.5g} kPa ({p_pa / PSI_PA:.4g} psi)")
    typer.echo(
        f"  pole stretch {rec['pole_stretch']:.6g}   apex height {1e3 * rec['apex_height_m']:.4g} mm"
        f"   volume {1e6 * rec['volume_m3']:.4g} cm^3"
    )
    if lim:
        typer.echo(
            f"  limit point  {lim.pressure_pa / 1e3:.5g} kPa ({lim.pressure_pa / PSI_PA:.4g} psi): "
            f"snap-through above it"
        )
    else:
        typer.echo("  limit point  none in the solved range")
    if s is not None:
        if rec["in_contact"]:
            typer.echo(
                f"  contact at standoff {1e3 * s:.4g} mm: force {rec['normal_force_n']:.4g} N, "
                f"patch radius {1e3 * rec['contact_radius_m']:.4g} mm"
            )
            typer.echo(
                f"    stiffness {rec['normal_stiffness_n_per_m']:.4g} N/m, gain "
                f"{1e3 * rec['force_gain_n_per_pa']:.4g} N/kPa"
            )
        else:
            tp = rec["touch_pressure_pa"]
            typer.echo(
                f"  no contact at standoff {1e3 * s:.4g} mm (touches at "
                + (f"{tp / 1e3:.4g} kPa)" if tp is not None else "no pressure in range)")
            )


def _touch(mem, s: float):
    import numpy as np

    from ..mechanics.errors import InflationDomainError

    try:
        return float(mem.free_state(apex_height_m=np.array([s])).pressure_pa[0])
    except InflationDomainError:
        return None


def _plot_membrane(mem, rec, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    br = mem.free_branch
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(1e3 * br.apex_height_m, br.pressure_pa / 1e3, label="free inflation")
    ax.plot([1e3 * rec["apex_height_m"]], [rec["pressure_pa"] / 1e3], "o", label="state")
    if rec["limit_pressure_pa"] is not None:
        ax.axhline(rec["limit_pressure_pa"] / 1e3, ls="--", color="gray", label="limit pressure")
    if "standoff_m" in rec:
        ax.axvline(1e3 * rec["standoff_m"], ls=":", color="k", label="standoff")
    ax.set_xlabel("apex height (mm)")
    ax.set_ylabel("pressure (kPa)")
    ax.set_title("clamped membrane inflation")
    ax.grid(True, alpha=0.3)
    ax.legend()
    _save_plot(fig, path)
    plt.close(fig)
