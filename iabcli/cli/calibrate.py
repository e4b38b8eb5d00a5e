"""``iab calibrate BENCH.csv --type NAME``: fit an IAB type's material and rings to bench data.

Bench CSV (docs/model/mechanics.md, "Bench CSV"): ``#`` comment lines, then a header naming the
columns with their units, then one measurement per row::

    pressure_kpa,apex_height_mm,standoff_mm,force_n
    20.684,32.93,,          <- free inflation: pressure and apex height
    41.369,,10.0,55.87      <- contact: pressure, plate standoff and normal force

Accepted columns: ``pressure_kpa | pressure_pa | pressure_psi`` (required), ``apex_height_mm |
apex_height_m``, ``standoff_mm | standoff_m``, ``force_n``. Empty cell = not measured.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from ..errors import InputError
from ._app import app, option_quantity, print_json

PSI_PA = 6894.757293168361

_COLUMNS = {
    "pressure_kpa": ("pressure", 1e3), "pressure_pa": ("pressure", 1.0),
    "pressure_psi": ("pressure", PSI_PA),
    "apex_height_mm": ("height", 1e-3), "apex_height_m": ("height", 1.0),
    "standoff_mm": ("standoff", 1e-3), "standoff_m": ("standoff", 1.0),
    "force_n": ("force", 1.0),
}


def read_bench_csv(path: Path):
    """Parse and validate a bench CSV into :class:`~iabcli.mechanics.calibration.BenchData`.

    Raises
    ------
    InputError
        ``FILE:LINE: column: what is wrong`` for the first problem found.
    """
    from ..mechanics.calibration import BenchData

    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", file=file) from None
    except (IsADirectoryError, UnicodeDecodeError, PermissionError) as exc:
        raise InputError(f"cannot read the bench file ({type(exc).__name__})", file=file) from None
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
                    raise InputError(f"unknown column (expected some of: {', '.join(_COLUMNS)})",
                                     file=file, line=no, key=c or "(empty)")
                kind = _COLUMNS[c][0]
                if kind in seen:
                    raise InputError(f"a second {kind} column (first: {seen[kind]})", file=file,
                                     line=no, key=c)
                seen[kind] = c
            if "pressure" not in seen:
                raise InputError("missing a pressure column (expected pressure_kpa, pressure_pa "
                                 "or pressure_psi)", file=file, line=no, key="header")
            if ("standoff" in seen) != ("force" in seen):
                missing = "force_n" if "standoff" in seen else "standoff_mm"
                raise InputError(f"missing column {missing} (standoff and force come together)",
                                 file=file, line=no, key="header")
            if "height" not in seen and "force" not in seen:
                raise InputError("no measurement column (expected apex_height_mm and/or "
                                 "standoff_mm with force_n)", file=file, line=no, key="header")
            continue
        if len(cells) != len(header):
            raise InputError(f"expected {len(header)} cells (got {len(cells)})", file=file,
                             line=no, key="row")
        vals = {}
        for name, cell in zip(header, cells):
            cell = cell.strip()
            kind, scale = _COLUMNS[name]
            if cell == "":
                vals[kind] = math.nan
                continue
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"not a number (got {cell!r})", file=file, line=no,
                                 key=name) from None
            if not math.isfinite(v):
                raise InputError(f"must be finite (got {cell!r})", file=file, line=no, key=name)
            if kind == "pressure" and not v > 0:
                raise InputError(f"must be positive (got {cell}; gauge pressure of the test)",
                                 file=file, line=no, key=name)
            if kind in ("height", "standoff") and not v > 0:
                raise InputError(f"must be positive (got {cell})", file=file, line=no, key=name)
            if kind == "force" and v < 0:
                raise InputError(f"must not be negative (got {cell})", file=file, line=no,
                                 key=name)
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
            raise InputError(f"a row holds either an apex height or a standoff and force, not "
                             f"both", file=file, line=no, key=hcol)
        if has_s != has_f:
            raise InputError("missing (a contact row needs both a standoff and a force)",
                             file=file, line=no, key=fcol if has_s else scol)
        if not (has_h or has_s):
            raise InputError(f"no measurement in this row (expected {hcol} or {scol} with {fcol})",
                             file=file, line=no, key="row")
        rows.append((vals["pressure"], h, s, f, no))
    if header_line is None:
        raise InputError("no header line (expected e.g. pressure_kpa,apex_height_mm,standoff_mm,"
                         "force_n)", file=file, line=1, key="header")
    if not rows:
        raise InputError("no measurement rows after the header", file=file, line=header_line,
                         key="header")
    a = np.array([r[:4] for r in rows], dtype=float)
    return BenchData(a[:, 0], a[:, 1], a[:, 2], a[:, 3], np.array([r[4] for r in rows]))


@app.command()
def calibrate(
    bench: Path = typer.Argument(..., help="bench measurements CSV"),
    type_name: str = typer.Option(..., "--type", help="name of the IAB type entry to write"),
    out: Optional[Path] = typer.Option(None, "-o", "--output", help="write the iab_types entry (YAML)"),
    radius: str = typer.Option("2.75 cm", "--radius", help="disc radius of the tested IAB"),
    thickness: str = typer.Option("2.5 mm", "--thickness", help="wall thickness of the tested IAB"),
    model: str = typer.Option("ogden", "--model",
                              help="matrix model to fit: neo-hookean | mooney-rivlin | yeoh | ogden"),
    ring_c4: str = typer.Option("1 MPa", "--ring-c4", help="ring stiffness: start value (or fixed)"),
    fix_ring: bool = typer.Option(False, "--fix-ring", help="keep --ring-c4 fixed (fit the matrix only)"),
    density: str = typer.Option("1070 kg/m^3", "--density", help="elastomer density for the entry"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="data against model (PNG/PDF/SVG)"),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
) -> None:
    """Fit the membrane model (matrix constants and ring stiffness) to bench measurements by least
    squares; report RMSE, R^2 and standard errors; write an ``iab_types`` entry."""
    from ..fileio import atomic_write_text
    from ..layout.schema import NAME_PATTERN
    from ..mechanics.calibration import FIT_PARAMETERS, fit_bench

    import re

    if not re.match(NAME_PATTERN, type_name):
        raise InputError(f"not a valid type name (got {type_name!r}, expected letters, digits, "
                         f"'_.+-')", key="--type")
    if model not in FIT_PARAMETERS:
        raise InputError(f"unknown model {model!r} (expected one of {', '.join(FIT_PARAMETERS)})",
                         key="--model")
    a = option_quantity(radius, "length", "--radius")
    h = option_quantity(thickness, "length", "--thickness")
    c4 = option_quantity(ring_c4, "pressure", "--ring-c4")
    rho = option_quantity(density, "density", "--density")
    for val, opt, text in ((a, "--radius", radius), (h, "--thickness", thickness),
                           (rho, "--density", density)):
        if not val > 0:
            raise InputError(f"must be positive (got {text})", key=opt)
    if h >= a:
        raise InputError(f"wall as thick as the disc is wide (got {thickness}, expected < radius "
                         f"{radius})", key="--thickness")
    if not c4 > 0 and not fix_ring:
        raise InputError(f"the start value must be positive to fit it (got {ring_c4}; use "
                         f"--fix-ring for an unreinforced IAB)", key="--ring-c4")
    if c4 < 0:
        raise InputError(f"must not be negative (got {ring_c4})", key="--ring-c4")
    for p, opt in ((out, "--output"), (plot, "--plot")):
        if p is not None and p.exists() and p.is_dir():
            raise InputError("is a directory (expected a file path)", key=opt)
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"unsupported plot format {plot.suffix!r} (expected .png, .pdf or .svg)",
                         key="--plot")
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
    typer.echo(f"calibrated IAB type {type_name!r} from {bench} ({res.n_height} height rows, "
               f"{res.n_force} force rows; model {model}, ring {'fitted' if not fix_ring else 'fixed'})")
    for k, v in res.params.items():
        v0 = v[0] if isinstance(v, list) else v
        unit = "" if k == "alpha" else " Pa"
        typer.echo(f"  {k:<8}{v0:12.6g}{unit}  +- {res.std_errors.get(k, float('nan')):.3g}")
    typer.echo(f"  ring_c4 {res.ring_c4_pa:12.6g} Pa  "
               + (f"+- {res.std_errors['ring_c4']:.3g}" if "ring_c4" in res.std_errors else "(fixed)"))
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
    src = (f"iab calibrate of {Path(rec['bench_file']).name} (sha256 {rec['bench_sha256'][:16]}), "
           f"{rec['n_height']} height + {rec['n_force']} force rows; standard errors: {se}; "
           f"RMSE height {rec['rmse_height_m']:.3g} m, force {rec['rmse_force_n']:.3g} N")
    mat = {"model": rec["model"]}
    for k, v in rec["params"].items():
        mat[k] = [float(f"{x:.6g}") for x in v] if isinstance(v, list) else float(f"{v:.6g}")
    mat["density"] = float(density)
    mat["source"] = src
    doc = {
        "iab_types": {rec["type"]: {"radius": float(rec["radius_m"]),
                                    "thickness": float(rec["thickness_m"]),
                                    "material": mat_name,
                                    "ring_c4": float(f"{rec['ring_c4_pa']:.6g}")}},
        "materials": {mat_name: mat},
    }
    head = (f"# IAB type {rec['type']!r} calibrated by `iab calibrate` from {rec['bench_file']}.\n"
            f"# Copy both sections into a layout (SI units).\n")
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
        axes[0].plot(data.pressure_pa[ih][o] / 1e3, 1e3 * data.apex_height_m[ih][o], "o", label="bench")
        axes[0].plot(data.pressure_pa[ih][o] / 1e3, 1e3 * res.predicted_height_m[ih][o], "-",
                     label="model")
    axes[0].set_xlabel("pressure (kPa)")
    axes[0].set_ylabel("free apex height (mm)")
    axes[0].grid(True, alpha=0.3)
    axes[0].legend()
    jf = data.is_force
    for s in np.unique(data.standoff_m[jf]):
        sel = jf & (data.standoff_m == s)
        o = np.argsort(data.pressure_pa[sel])
        line = axes[1].plot(data.pressure_pa[sel][o] / 1e3, res.predicted_force_n[sel][o], "-",
                            label=f"model, s = {1e3 * s:g} mm")[0]
        axes[1].plot(data.pressure_pa[sel][o] / 1e3, data.force_n[sel][o], "o",
                     color=line.get_color())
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
