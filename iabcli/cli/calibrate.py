"""``iab calibrate BENCH.csv --type NAME``: fit an IAB type's material and rings to bench data;
``iab calibrate --tensile CURVE.csv --model M``: fit a material to a uniaxial tensile curve.

The bench CSV format is :mod:`iabcli.layout.bench_csv`, the tensile formats
:mod:`iabcli.layout.tensile`; the fits are :func:`iabcli.mechanics.calibration.calibrate_bench`
and :func:`~iabcli.mechanics.calibration.calibrate_tensile`, the YAML entries
:mod:`iabcli.layout.entries` and the plots :mod:`iabcli.report.calibration_plots`.
"""

from __future__ import annotations

import re
from pathlib import Path

import typer

from ..errors import InputError
from . import _options as o
from ._app import app, option_quantity
from ._summaries import bench_lines, emit_entry, tensile_lines

_BENCH = typer.Argument(None, help="bench measurements CSV (bench mode)")
_TYPE_NAME = typer.Option(None, "--type", help="name of the IAB type entry to write (bench mode)")
_OUT = typer.Option(None, "-o", "--output", help="write the iab_types / materials entry (YAML)")
_RADIUS = typer.Option("2.75 cm", "--radius", help="disc radius of the tested IAB")
_THICKNESS = typer.Option("2.5 mm", "--thickness", help="wall thickness of the tested IAB")
_MODEL = typer.Option(
    "ogden", "--model", help="matrix model to fit: neo-hookean | mooney-rivlin | yeoh | ogden"
)
_RING_C4 = typer.Option("1 MPa", "--ring-c4", help="ring stiffness: start value (or fixed)")
_FIX_RING = typer.Option(False, "--fix-ring", help="keep --ring-c4 fixed (fit the matrix only)")
_DENSITY = typer.Option("1070 kg/m^3", "--density", help="elastomer density for the entry")
_TENSILE = typer.Option(
    None,
    "--tensile",
    help="tensile mode: fit --model to this uniaxial curve (Soft Robotics "
    "Materials Database export or stretch,nominal_stress_kpa CSV)",
)
_MAX_STRAIN = typer.Option(
    None,
    "--max-strain",
    help="tensile mode: fit points up to this engineering strain (default: all)",
)
_TERMS = typer.Option(None, "--terms", help="tensile mode: number of Ogden terms, 1-3 [default: 1]")
_NAME = typer.Option(None, "--name", help="tensile mode: material entry name [default: FILE-MODEL]")
_PLOT = typer.Option(None, "--plot", help="data against model (PNG/PDF/SVG)")


@app.command()
def calibrate(
    bench: Path | None = _BENCH,
    type_name: str | None = _TYPE_NAME,
    out: Path | None = _OUT,
    radius: str = _RADIUS,
    thickness: str = _THICKNESS,
    model: str = _MODEL,
    ring_c4: str = _RING_C4,
    fix_ring: bool = _FIX_RING,
    density: str = _DENSITY,
    tensile: Path | None = _TENSILE,
    max_strain: str | None = _MAX_STRAIN,
    terms: int | None = _TERMS,
    name: str | None = _NAME,
    plot: Path | None = _PLOT,
    json_out: bool = o.JSON,
) -> None:
    """Fit the membrane model (matrix constants and ring stiffness) to bench measurements by least
    squares, or (``--tensile``) a strain energy to a uniaxial tensile curve; report RMSE, R^2 and
    standard errors; write an ``iab_types`` (bench) or ``materials`` (tensile) entry."""
    if tensile is not None:
        if bench is not None:
            raise InputError(
                "give either a bench CSV argument or --tensile FILE, not both", key="--tensile"
            )
        for val, opt in ((type_name, "--type"), (fix_ring or None, "--fix-ring")):
            if val is not None:
                raise InputError(
                    "only with a bench CSV (tensile mode fits the matrix alone; "
                    "name its entry with --name)",
                    key=opt,
                )
        _tensile(tensile, model, max_strain, terms, name, density, out, plot, json_out)
        return
    if bench is None:
        raise InputError(
            "missing a bench CSV argument (or --tensile FILE for a tensile curve)", key="BENCH"
        )
    for val, opt in ((max_strain, "--max-strain"), (terms, "--terms"), (name, "--name")):
        if val is not None:
            raise InputError("only with --tensile FILE", key=opt)
    if type_name is None:
        raise InputError("required with a bench CSV (the IAB type entry to write)", key="--type")
    _bench(
        bench, type_name, out, radius, thickness, model, ring_c4, fix_ring, density, plot, json_out
    )


def _bench(
    bench, type_name, out, radius, thickness, model, ring_c4, fix_ring, density, plot, json_out
):
    import hashlib

    from ..layout.bench_csv import read_bench_csv
    from ..layout.entries import bench_entry_yaml
    from ..mechanics.calibration import calibrate_bench
    from ..mechanics.errors import CalibrationError
    from ..report.calibration_plots import bench_fit_figure

    o.name_ok(type_name, "type", "--type")
    o.model_ok(model)
    a = o.positive_quantity(radius, "length", "--radius")
    h = o.positive_quantity(thickness, "length", "--thickness")
    c4 = option_quantity(ring_c4, "pressure", "--ring-c4")
    rho = o.positive_quantity(density, "density", "--density")
    if h >= a:
        raise InputError(
            f"wall as thick as the disc is wide (got {thickness}, expected < radius {radius})",
            key="--thickness",
        )
    if not c4 > 0 and not fix_ring:
        raise InputError(
            f"the start value must be positive to fit it (got {ring_c4}; use "
            f"--fix-ring for an unreinforced IAB)",
            key="--ring-c4",
        )
    if c4 < 0:
        raise InputError(f"must not be negative (got {ring_c4})", key="--ring-c4")
    o.check_outputs(out, plot)
    data = read_bench_csv(bench)
    digest = hashlib.sha256(Path(bench).read_bytes()).hexdigest()
    try:
        cal = calibrate_bench(
            data,
            type_name,
            a,
            h,
            model=model,
            ring_c4_pa=c4,
            fit_ring=not fix_ring,
            source_file=str(bench),
            source_sha256=digest,
        )
    except CalibrationError as exc:
        raise InputError(str(exc), file=str(bench)) from None
    rec = cal.as_record(str(out) if out is not None else None)
    if plot is not None:
        o.write_plot(plot, bench_fit_figure, cal)
    emit_entry(rec, bench_entry_yaml(rec, rho), out, json_out, bench_lines(rec, bench))


def _tensile(path: Path, model, max_strain, terms, name, density, out, plot, json_out) -> None:
    from ..layout.entries import tensile_entry_yaml
    from ..layout.tensile import read_tensile_csv
    from ..mechanics.calibration import MAX_OGDEN_TERMS, calibrate_tensile
    from ..mechanics.errors import CalibrationError
    from ..report.calibration_plots import tensile_fit_figure

    o.model_ok(model)
    if terms is not None and model != "ogden":
        raise InputError(f"only for --model ogden (got --model {model})", key="--terms")
    n_terms = 1 if terms is None else terms
    if not 1 <= n_terms <= MAX_OGDEN_TERMS:
        raise InputError(f"must be 1 to {MAX_OGDEN_TERMS} (got {n_terms})", key="--terms")
    cap = o.positive_quantity(max_strain, "dimensionless", "--max-strain", required=False)
    stem = re.sub(r"[^A-Za-z0-9_.+-]+", "-", Path(path).stem).strip("-_.+") or "material"
    many = f"{n_terms}" if model == "ogden" and n_terms > 1 else ""
    entry = name if name is not None else f"{stem}-{model}{many}"
    o.name_ok(entry, "material", "--name")
    rho = o.positive_quantity(density, "density", "--density")
    o.check_outputs(out, plot)
    curve = read_tensile_csv(path)
    try:
        cal = calibrate_tensile(
            curve.stretch,
            curve.nominal_stress_pa,
            entry,
            model=model,
            terms=n_terms,
            max_strain=cap,
            source_file=str(path),
            source_sha256=curve.sha256,
            source_format=curve.format,
            source_columns=tuple(curve.columns),
        )
    except CalibrationError as exc:
        raise InputError(str(exc), file=str(path)) from None
    fit, rec = cal.fit, cal.as_record(str(out) if out is not None else None)
    yaml_text = tensile_entry_yaml(rec, rho, curve.metadata) if fit.valid_for_inflation else None
    if plot is not None and fit.valid_for_inflation:
        o.write_plot(plot, tensile_fit_figure, cal)
    emit_entry(rec, yaml_text, out, json_out, tensile_lines(rec))
    if not fit.valid_for_inflation:
        raise InputError(
            f"the {model} fit is invalid for inflation, no entry written: {fit.invalid_reason}",
            file=str(path),
            key="--model",
        )
