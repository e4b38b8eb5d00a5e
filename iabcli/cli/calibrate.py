"""``iab calibrate BENCH.csv --type NAME``: fit an IAB type's material and rings to bench data;
``iab calibrate --tensile CURVE.csv --model M``: fit a material to a uniaxial tensile curve.

Bench CSV (docs/model/mechanics.md, "Bench CSV"): ``#`` comment lines, then a header naming the
columns with their units, then one measurement per row::

    pressure_kpa,apex_height_mm,standoff_mm,force_n
    20.684,32.93,,          <- free inflation: pressure and apex height
    41.369,,10.0,55.87      <- contact: pressure, plate standoff and normal force

Accepted columns: ``pressure_kpa | pressure_pa | pressure_psi`` (required), ``apex_height_mm |
apex_height_m``, ``standoff_mm | standoff_m``, ``force_n``. Empty cell = not measured.

Tensile curves: the Soft Robotics Materials Database export or a plain ``stretch,
nominal_stress_kpa`` CSV (:mod:`iabcli.layout.tensile`); the fit is
:func:`iabcli.mechanics.calibration.fit_uniaxial` and the output a ``materials`` entry.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..layout.textfile import read_text_file
from ._app import app, option_quantity, print_json

PSI_PA = 6894.757293168361

_COLUMNS = {
    "pressure_kpa": ("pressure", 1e3),
    "pressure_pa": ("pressure", 1.0),
    "pressure_psi": ("pressure", PSI_PA),
    "apex_height_mm": ("height", 1e-3),
    "apex_height_m": ("height", 1.0),
    "standoff_mm": ("standoff", 1e-3),
    "standoff_m": ("standoff", 1.0),
    "force_n": ("force", 1.0),
}


def _check_outputs(out, plot) -> None:
    """Refuse output paths that cannot be written, before any work is done."""
    for p, opt in ((out, "--output"), (plot, "--plot")):
        if p is not None and p.exists() and p.is_dir():
            raise InputError("is a directory (expected a file path)", key=opt)
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(
            f"unsupported plot format {plot.suffix!r} (expected .png, .pdf or .svg)", key="--plot"
        )


def read_bench_csv(path: Path):
    """Parse and validate a bench CSV into :class:`~iabcli.mechanics.calibration.BenchData`.

    Raises
    ------
    InputError
        ``FILE:LINE: column: what is wrong`` for the first problem found.
    """
    from ..mechanics.calibration import BenchData

    file = str(path)
    text = read_text_file(path, "a bench CSV")
    lines = text.splitlines()
    header_line = None
    header: list[str] = []
    rows = []
    for no, raw in enumerate(lines, start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = next(csv.reader([raw]))
        if header_line is None:
            header_line = no
            header = [c.strip().lower() for c in cells]
            seen = {}
            for c in header:
                if c not in _COLUMNS:
                    raise InputError(
                        f"unknown column (expected some of: {', '.join(_COLUMNS)})",
                        file=file,
                        line=no,
                        key=c or "(empty)",
                    )
                kind = _COLUMNS[c][0]
                if kind in seen:
                    raise InputError(
                        f"a second {kind} column (first: {seen[kind]})", file=file, line=no, key=c
                    )
                seen[kind] = c
            if "pressure" not in seen:
                raise InputError(
                    "missing a pressure column (expected pressure_kpa, pressure_pa "
                    "or pressure_psi)",
                    file=file,
                    line=no,
                    key="header",
                )
            if ("standoff" in seen) != ("force" in seen):
                missing = "force_n" if "standoff" in seen else "standoff_mm"
                raise InputError(
                    f"missing column {missing} (standoff and force come together)",
                    file=file,
                    line=no,
                    key="header",
                )
            if "height" not in seen and "force" not in seen:
                raise InputError(
                    "no measurement column (expected apex_height_mm and/or "
                    "standoff_mm with force_n)",
                    file=file,
                    line=no,
                    key="header",
                )
            continue
        if len(cells) != len(header):
            raise InputError(
                f"expected {len(header)} cells (got {len(cells)})", file=file, line=no, key="row"
            )
        vals = {}
        for name, cell in zip(header, cells, strict=False):
            cell = cell.strip()
            kind, scale = _COLUMNS[name]
            if cell == "":
                vals[kind] = math.nan
                continue
            try:
                v = float(cell)
            except ValueError:
                raise InputError(
                    f"not a number (got {cell!r})", file=file, line=no, key=name
                ) from None
            if not math.isfinite(v):
                raise InputError(f"must be finite (got {cell!r})", file=file, line=no, key=name)
            if kind == "pressure" and not v > 0:
                raise InputError(
                    f"must be positive (got {cell}; gauge pressure of the test)",
                    file=file,
                    line=no,
                    key=name,
                )
            if kind in ("height", "standoff") and not v > 0:
                raise InputError(f"must be positive (got {cell})", file=file, line=no, key=name)
            if kind == "force" and v < 0:
                raise InputError(f"must not be negative (got {cell})", file=file, line=no, key=name)
            vals[kind] = v * scale
        pcol = next(c for c in header if _COLUMNS[c][0] == "pressure")
        if math.isnan(vals["pressure"]):
            raise InputError("missing (every row needs a pressure)", file=file, line=no, key=pcol)
        h = vals.get("height", math.nan)
        s = vals.get("standoff", math.nan)
        f = vals.get("force", math.nan)
        hcol = next((c for c in header if _COLUMNS[c][0] == "height"), "apex_height_mm")
        scol = next((c for c in header if _COLUMNS[c][0] == "standoff"), "standoff_mm")
        fcol = next((c for c in header if _COLUMNS[c][0] == "force"), "force_n")
        has_h, has_s, has_f = (not math.isnan(v) for v in (h, s, f))
        if has_h and (has_s or has_f):
            raise InputError(
                "a row holds either an apex height or a standoff and force, not both",
                file=file,
                line=no,
                key=hcol,
            )
        if has_s != has_f:
            raise InputError(
                "missing (a contact row needs both a standoff and a force)",
                file=file,
                line=no,
                key=fcol if has_s else scol,
            )
        if not (has_h or has_s):
            raise InputError(
                f"no measurement in this row (expected {hcol} or {scol} with {fcol})",
                file=file,
                line=no,
                key="row",
            )
        rows.append((vals["pressure"], h, s, f, no))
    if header_line is None:
        raise InputError(
            "no header line (expected e.g. pressure_kpa,apex_height_mm,standoff_mm,force_n)",
            file=file,
            line=1,
            key="header",
        )
    if not rows:
        raise InputError(
            "no measurement rows after the header", file=file, line=header_line, key="header"
        )
    a = np.array([r[:4] for r in rows], dtype=float)
    return BenchData(a[:, 0], a[:, 1], a[:, 2], a[:, 3], np.array([r[4] for r in rows]))


@app.command()
def calibrate(
    bench: Path | None = typer.Argument(None, help="bench measurements CSV (bench mode)"),
    type_name: str | None = typer.Option(
        None, "--type", help="name of the IAB type entry to write (bench mode)"
    ),
    out: Path | None = typer.Option(
        None, "-o", "--output", help="write the iab_types / materials entry (YAML)"
    ),
    radius: str = typer.Option("2.75 cm", "--radius", help="disc radius of the tested IAB"),
    thickness: str = typer.Option("2.5 mm", "--thickness", help="wall thickness of the tested IAB"),
    model: str = typer.Option(
        "ogden", "--model", help="matrix model to fit: neo-hookean | mooney-rivlin | yeoh | ogden"
    ),
    ring_c4: str = typer.Option(
        "1 MPa", "--ring-c4", help="ring stiffness: start value (or fixed)"
    ),
    fix_ring: bool = typer.Option(
        False, "--fix-ring", help="keep --ring-c4 fixed (fit the matrix only)"
    ),
    density: str = typer.Option("1070 kg/m^3", "--density", help="elastomer density for the entry"),
    tensile: Path | None = typer.Option(
        None,
        "--tensile",
        help="tensile mode: fit --model to this uniaxial curve (Soft Robotics "
        "Materials Database export or stretch,nominal_stress_kpa CSV)",
    ),
    max_strain: str | None = typer.Option(
        None,
        "--max-strain",
        help="tensile mode: fit points up to this engineering strain (default: all)",
    ),
    terms: int | None = typer.Option(
        None, "--terms", help="tensile mode: number of Ogden terms, 1-3 [default: 1]"
    ),
    name: str | None = typer.Option(
        None, "--name", help="tensile mode: material entry name [default: FILE-MODEL]"
    ),
    plot: Path | None = typer.Option(None, "--plot", help="data against model (PNG/PDF/SVG)"),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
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
        _calibrate_tensile(tensile, model, max_strain, terms, name, density, out, plot, json_out)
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
    _calibrate_bench(
        bench, type_name, out, radius, thickness, model, ring_c4, fix_ring, density, plot, json_out
    )


def _calibrate_bench(
    bench, type_name, out, radius, thickness, model, ring_c4, fix_ring, density, plot, json_out
) -> None:
    import re

    from ..fileio import atomic_write_text
    from ..layout.schema import NAME_PATTERN
    from ..mechanics.calibration import FIT_PARAMETERS, fit_bench

    if not re.match(NAME_PATTERN, type_name):
        raise InputError(
            f"not a valid type name (got {type_name!r}, expected letters, digits, '_.+-')",
            key="--type",
        )
    if model not in FIT_PARAMETERS:
        raise InputError(
            f"unknown model {model!r} (expected one of {', '.join(FIT_PARAMETERS)})", key="--model"
        )
    a = option_quantity(radius, "length", "--radius")
    h = option_quantity(thickness, "length", "--thickness")
    c4 = option_quantity(ring_c4, "pressure", "--ring-c4")
    rho = option_quantity(density, "density", "--density")
    for val, opt, text in (
        (a, "--radius", radius),
        (h, "--thickness", thickness),
        (rho, "--density", density),
    ):
        if not val > 0:
            raise InputError(f"must be positive (got {text})", key=opt)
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
    _check_outputs(out, plot)
    data = read_bench_csv(bench)
    try:
        res = fit_bench(data, a, h, model=model, ring_c4_pa=c4, fit_ring=not fix_ring)
    except ValueError as exc:
        raise InputError(str(exc), file=str(bench)) from None
    digest = hashlib.sha256(Path(bench).read_bytes()).hexdigest()
    rec = {
        "type": type_name,
        "bench_file": str(bench),
        "bench_sha256": digest,
        "radius_m": a,
        "thickness_m": h,
        "model": model,
        "params": res.params,
        "ring_c4_pa": res.ring_c4_pa,
        "ring_fitted": not fix_ring,
        "std_errors": res.std_errors,
        "n_height": res.n_height,
        "n_force": res.n_force,
        "rmse_height_m": res.rmse_height_m,
        "rmse_force_n": res.rmse_force_n,
        "r2_height": res.r2_height,
        "r2_force": res.r2_force,
        "evaluations": res.nfev,
        "converged": res.success,
        "message": res.message,
        "output": str(out) if out is not None else None,
    }
    yaml_text = entry_yaml(rec, rho)
    if out is not None:
        atomic_write_text(out, yaml_text)
    if plot is not None:
        _plot(data, res, plot, type_name)
    if json_out:
        print_json(rec)
        return
    typer.echo(
        f"calibrated IAB type {type_name!r} from {bench} ({res.n_height} height rows, "
        f"{res.n_force} force rows; model {model}, ring {'fitted' if not fix_ring else 'fixed'})"
    )
    for k, v in res.params.items():
        v0 = v[0] if isinstance(v, list) else v
        unit = "" if k == "alpha" else " Pa"
        typer.echo(f"  {k:<8}{v0:12.6g}{unit}  +- {res.std_errors.get(k, float('nan')):.3g}")
    typer.echo(
        f"  ring_c4 {res.ring_c4_pa:12.6g} Pa  "
        + (f"+- {res.std_errors['ring_c4']:.3g}" if "ring_c4" in res.std_errors else "(fixed)")
    )
    if res.n_height:
        typer.echo(f"  apex height: RMSE {1e3 * res.rmse_height_m:.3g} mm, R^2 {res.r2_height:.5f}")
    if res.n_force:
        typer.echo(f"  force:       RMSE {res.rmse_force_n:.3g} N, R^2 {res.r2_force:.5f}")
    if not res.success:
        typer.echo(f"  warning: the fit did not converge ({res.message})")
    if out is not None:
        typer.echo(f"wrote {out}")
    else:
        typer.echo("")
        typer.echo(yaml_text.rstrip())


def entry_yaml(rec: dict, density: float) -> str:
    """The ``iab_types`` (and ``materials``) YAML of a calibration record."""
    import yaml

    mat_name = f"{rec['type']}-material"
    q = rec["std_errors"]
    se = ", ".join(f"{k} +- {v:.3g}" for k, v in q.items())
    src = (
        f"iab calibrate of {Path(rec['bench_file']).name} (sha256 {rec['bench_sha256'][:16]}), "
        f"{rec['n_height']} height + {rec['n_force']} force rows; standard errors: {se}; "
        f"RMSE height {rec['rmse_height_m']:.3g} m, force {rec['rmse_force_n']:.3g} N"
    )
    mat = {"model": rec["model"]}
    for k, v in rec["params"].items():
        mat[k] = [float(f"{x:.6g}") for x in v] if isinstance(v, list) else float(f"{v:.6g}")
    mat["density"] = float(density)
    mat["source"] = src
    doc = {
        "iab_types": {
            rec["type"]: {
                "radius": float(rec["radius_m"]),
                "thickness": float(rec["thickness_m"]),
                "material": mat_name,
                "ring_c4": float(f"{rec['ring_c4_pa']:.6g}"),
            }
        },
        "materials": {mat_name: mat},
    }
    head = (
        f"# IAB type {rec['type']!r} calibrated by `iab calibrate` from {rec['bench_file']}.\n"
        f"# Copy both sections into a layout (SI units).\n"
    )
    return head + yaml.safe_dump(doc, sort_keys=False, width=100)


def _plot(data, res, path: Path, name: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..fileio import atomic_write_bytes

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
    fig.suptitle(f"calibration of {name}")
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".").lower(), dpi=120, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


# ---------------------------------------------------------------------------- tensile mode

_SRMD_CITATION = (
    "Soft Robotics Materials Database format (Marechal et al., Soft Robotics 2020, "
    "doi 10.1089/soro.2019.0115; ODbL 1.0)"
)


def _default_name(path: Path, model: str, terms: int) -> str:
    import re

    stem = re.sub(r"[^A-Za-z0-9_.+-]+", "-", Path(path).stem).strip("-_.+") or "material"
    return f"{stem}-{model}" + (f"{terms}" if model == "ogden" and terms > 1 else "")


def _calibrate_tensile(
    path: Path, model, max_strain, terms, name, density, out, plot, json_out
) -> None:
    import re

    from ..fileio import atomic_write_text
    from ..layout.schema import NAME_PATTERN
    from ..layout.tensile import read_tensile_csv
    from ..mechanics.calibration import FIT_PARAMETERS, MAX_OGDEN_TERMS, fit_uniaxial

    if model not in FIT_PARAMETERS:
        raise InputError(
            f"unknown model {model!r} (expected one of {', '.join(FIT_PARAMETERS)})", key="--model"
        )
    if terms is not None and model != "ogden":
        raise InputError(f"only for --model ogden (got --model {model})", key="--terms")
    n_terms = 1 if terms is None else terms
    if not 1 <= n_terms <= MAX_OGDEN_TERMS:
        raise InputError(f"must be 1 to {MAX_OGDEN_TERMS} (got {n_terms})", key="--terms")
    strain_cap = option_quantity(max_strain, "dimensionless", "--max-strain")
    if strain_cap is not None and not strain_cap > 0:
        raise InputError(f"must be positive (got {max_strain})", key="--max-strain")
    entry = name if name is not None else _default_name(path, model, n_terms)
    if not re.match(NAME_PATTERN, entry):
        raise InputError(
            f"not a valid material name (got {entry!r}, expected letters, digits, '_.+-')",
            key="--name",
        )
    rho = option_quantity(density, "density", "--density")
    if not rho > 0:
        raise InputError(f"must be positive (got {density})", key="--density")
    _check_outputs(out, plot)
    curve = read_tensile_csv(path)
    max_stretch = None if strain_cap is None else 1.0 + strain_cap
    try:
        fit = fit_uniaxial(
            curve.stretch, curve.nominal_stress_pa, model, max_stretch=max_stretch, terms=n_terms
        )
    except ValueError as exc:
        raise InputError(str(exc), file=str(path)) from None
    rec = {
        "material": entry,
        "tensile_file": str(path),
        "tensile_sha256": curve.sha256,
        "format": curve.format,
        "columns": list(curve.columns),
        "model": model,
        "terms": fit.terms,
        "params": fit.params,
        "std_errors": fit.std_errors,
        "max_strain": strain_cap,
        "stretch_range": list(fit.stretch_range),
        "n_points": fit.n_points,
        "n_rows": int(curve.stretch.size),
        "rmse_pa": fit.rmse_pa,
        "r2": fit.r2,
        "valid_for_inflation": fit.valid_for_inflation,
        "invalid_reason": fit.invalid_reason,
        "evaluations": fit.nfev,
        "converged": fit.converged,
        "message": fit.message,
        "output": str(out) if (out is not None and fit.valid_for_inflation) else None,
    }
    yaml_text = tensile_entry_yaml(rec, rho, curve.metadata) if fit.valid_for_inflation else None
    if fit.valid_for_inflation:
        if out is not None:
            atomic_write_text(out, yaml_text)
        if plot is not None:
            _plot_tensile(curve, fit, plot, entry)
    if json_out:
        print_json(rec)
    else:
        _print_tensile(rec, fit, out, yaml_text)
    if not fit.valid_for_inflation:
        raise InputError(
            f"the {model} fit is invalid for inflation, no entry written: {fit.invalid_reason}",
            file=str(path),
            key="--model",
        )


def _fmt_params(params: dict, std: dict) -> list[tuple[str, float, float]]:
    rows = []
    for k, v in params.items():
        if isinstance(v, list):
            for i, (x, e) in enumerate(zip(v, std[k], strict=False), start=1):
                rows.append((f"{k}{i}" if len(v) > 1 else k, x, e))
        else:
            rows.append((k, v, std[k]))
    return rows


def _print_tensile(rec, fit, out, yaml_text) -> None:
    a, b = rec["stretch_range"]
    many = "" if rec["terms"] == 1 else f" ({rec['terms']} terms)"
    typer.echo(
        f"fitted {rec['model']}{many} "
        f"to {rec['tensile_file']} ({rec['n_points']} of {rec['n_rows']} points, stretch "
        f"{a:.4g} to {b:.4g})"
    )
    for k, v, e in _fmt_params(rec["params"], rec["std_errors"]):
        unit = "" if k.startswith("alpha") else " Pa"
        typer.echo(f"  {k:<8}{v:14.6g}{unit}  +- {e:.3g}")
    typer.echo(f"  nominal stress: RMSE {rec['rmse_pa'] / 1e3:.4g} kPa, R^2 {rec['r2']:.5f}")
    if not rec["converged"]:
        typer.echo(f"  warning: the fit did not converge ({rec['message']})")
    if not rec["valid_for_inflation"]:
        typer.echo("  valid for inflation: no")
        return
    typer.echo("  valid for inflation: yes")
    if out is not None:
        typer.echo(f"wrote {out}")
    else:
        typer.echo("")
        typer.echo(yaml_text.rstrip())


def tensile_entry_yaml(rec: dict, density: float, metadata: dict | None = None) -> str:
    """The ``materials`` YAML of a tensile-fit record (``source`` names the file and the fit)."""
    import yaml

    a, b = rec["stretch_range"]
    se = ", ".join(
        f"{k} = {v:.6g} +- {e:.2g}" for k, v, e in _fmt_params(rec["params"], rec["std_errors"])
    )
    fmt = _SRMD_CITATION if rec["format"] == "srmd" else "plain CSV"
    material = (metadata or {}).get("Material")
    cap = "" if rec["max_strain"] is None else f", engineering strain <= {rec['max_strain']:g}"
    terms = f" {rec['terms']}-term" if rec["model"] == "ogden" else ""
    src = (
        f"iab calibrate --tensile:{terms} {rec['model']} least-squares fit (fit_uniaxial) to "
        f"the uniaxial curve {Path(rec['tensile_file']).name} (sha256 "
        f"{rec['tensile_sha256'][:16]}; {fmt}"
        + (f"; material {material}" if material else "")
        + f"), stretch {a:.4g} to {b:.4g}{cap} ({rec['n_points']} points): {se} (Pa; alpha "
        f"dimensionless); RMSE {rec['rmse_pa'] / 1e3:.3g} kPa, R2 {rec['r2']:.5f}"
    )
    mat = {"model": rec["model"]}
    for k, v in rec["params"].items():
        mat[k] = [float(f"{x:.6g}") for x in v] if isinstance(v, list) else float(f"{v:.6g}")
    mat["density"] = float(density)
    mat["source"] = src
    head = (
        f"# Material {rec['material']!r} fitted by `iab calibrate --tensile` to "
        f"{rec['tensile_file']}.\n# Copy the section into a layout (SI units).\n"
    )
    return head + yaml.safe_dump({"materials": {rec["material"]: mat}}, sort_keys=False, width=100)


def _plot_tensile(curve, fit, path: Path, name: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..fileio import atomic_write_bytes

    lam, y = curve.stretch, curve.nominal_stress_pa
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
    fig.suptitle(f"{name}: R^2 {fit.r2:.5f}, RMSE {fit.rmse_pa / 1e3:.3g} kPa")
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".").lower(), dpi=120, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
