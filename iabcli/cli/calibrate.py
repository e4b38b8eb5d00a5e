"""``iab calibrate BENCH.csv --type NAME`` (material and rings from bench data) and ``iab
calibrate --tensile CURVE.csv`` (a material from a tensile curve): parse, call
:func:`~iabcli.mechanics.calibration.calibrate_bench` / ``calibrate_tensile``, write the entry
(:mod:`iabcli.layout.entries`) and plot (:mod:`iabcli.report.calibration_plots`), print."""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import InputError
from . import _options as o
from ._app import app
from ._summaries import bench_lines, emit_entry, tensile_lines


@app.command()
def calibrate(
    bench: Path | None = o.CAL_BENCH,
    type_name: str | None = o.CAL_TYPE_NAME,
    out: Path | None = o.CAL_OUT,
    radius: str = o.CAL_RADIUS,
    thickness: str = o.CAL_THICKNESS,
    model: str = o.CAL_MODEL,
    ring_c4: str = o.CAL_RING_C4,
    fix_ring: bool = o.CAL_FIX_RING,
    density: str = o.CAL_DENSITY,
    tensile: Path | None = o.CAL_TENSILE,
    max_strain: str | None = o.CAL_MAX_STRAIN,
    terms: int | None = o.CAL_TERMS,
    name: str | None = o.CAL_NAME,
    plot: Path | None = o.CAL_PLOT,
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
    for given, opt in ((max_strain, "--max-strain"), (terms, "--terms"), (name, "--name")):
        if given is not None:
            raise InputError("only with --tensile FILE", key=opt)
    if type_name is None:
        raise InputError("required with a bench CSV (the IAB type entry to write)", key="--type")
    _bench(
        bench, type_name, out, radius, thickness, model, ring_c4, fix_ring, density, plot, json_out
    )


def _bench(
    bench: Path,
    type_name: str,
    out: Path | None,
    radius: str,
    thickness: str,
    model: str,
    ring_c4: str,
    fix_ring: bool,
    density: str,
    plot: Path | None,
    json_out: bool,
) -> None:
    import hashlib

    from ..layout.bench_csv import read_bench_csv
    from ..layout.entries import bench_entry_yaml
    from ..mechanics.calibration import calibrate_bench
    from ..mechanics.errors import CalibrationError
    from ..report.calibration_plots import bench_fit_figure

    o.name_ok(type_name, "type", "--type")
    o.model_ok(model)
    a, h = o.disc_geometry(radius, thickness)
    c4 = o.quantity(ring_c4, "pressure", "--ring-c4")
    rho = o.positive_quantity(density, "density", "--density")
    if not c4 > 0 and not fix_ring:
        raise InputError(
            f"the start value must be positive to fit it (got {ring_c4}; use "
            f"--fix-ring for an unreinforced IAB)",
            key="--ring-c4",
        )
    if c4 < 0:
        raise InputError(f"must not be negative (got {ring_c4})", key="--ring-c4")
    o.check_outputs(out, plot, (bench,))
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


def _tensile(
    path: Path,
    model: str,
    max_strain: str | None,
    terms: int | None,
    name: str | None,
    density: str,
    out: Path | None,
    plot: Path | None,
    json_out: bool,
) -> None:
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
    cap = o.optional_positive(max_strain, "dimensionless", "--max-strain")
    stem = re.sub(r"[^A-Za-z0-9_.+-]+", "-", Path(path).stem).strip("-_.+") or "material"
    many = f"{n_terms}" if model == "ogden" and n_terms > 1 else ""
    entry = name if name is not None else f"{stem}-{model}{many}"
    o.name_ok(entry, "material", "--name")
    rho = o.positive_quantity(density, "density", "--density")
    o.check_outputs(out, plot, (path,))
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
