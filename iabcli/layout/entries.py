"""Layout YAML entries written by ``iab calibrate``: an ``iab_types`` + ``materials`` pair from a
bench fit, a ``materials`` entry from a tensile fit.

Both write the fitted constants through one material writer (:func:`material_entry`: six
significant digits, the density, a ``source`` line naming the data and the fit), so an entry
pasted into a layout loads with the schema's ``Material`` and ``IabType``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "SRMD_CITATION",
    "bench_entry_yaml",
    "fitted_parameter_rows",
    "material_entry",
    "tensile_entry_yaml",
]

#: How a tensile entry's ``source`` names the Soft Robotics Materials Database export format.
SRMD_CITATION = (
    "Soft Robotics Materials Database format (Marechal et al., Soft Robotics 2020, "
    "doi 10.1089/soro.2019.0115; ODbL 1.0)"
)


def _g6(x: float) -> float:
    return float(f"{x:.6g}")


def material_entry(
    model: str, params: Mapping[str, Any], density_kg_m3: float, source: str
) -> dict[str, Any]:
    """One ``materials`` entry: the model, each constant to 6 significant digits (Ogden lists
    element-wise), the density and the source line."""
    mat: dict[str, Any] = {"model": model}
    for k, v in params.items():
        mat[k] = [_g6(x) for x in v] if isinstance(v, list) else _g6(v)
    mat["density"] = float(density_kg_m3)
    mat["source"] = source
    return mat


def fitted_parameter_rows(
    params: Mapping[str, Any], std: Mapping[str, Any]
) -> list[tuple[str, float, float]]:
    """``(name, value, standard error)`` per constant, Ogden lists numbered (``mu1``, ``mu2``)."""
    rows = []
    for k, v in params.items():
        if isinstance(v, list):
            for i, (x, e) in enumerate(zip(v, std[k], strict=False), start=1):
                rows.append((f"{k}{i}" if len(v) > 1 else k, x, e))
        else:
            rows.append((k, v, std[k]))
    return rows


def _dump(doc: dict[str, Any]) -> str:
    import yaml

    return str(yaml.safe_dump(doc, sort_keys=False, width=100))


def bench_entry_yaml(rec: Mapping[str, Any], density_kg_m3: float) -> str:
    """The ``iab_types`` and ``materials`` YAML of a bench calibration record
    (:meth:`~iabcli.mechanics.calibration.BenchCalibration.as_record`)."""
    mat_name = f"{rec['type']}-material"
    se = ", ".join(f"{k} +- {v:.3g}" for k, v in rec["std_errors"].items())
    src = (
        f"iab calibrate of {Path(rec['bench_file']).name} (sha256 {rec['bench_sha256'][:16]}), "
        f"{rec['n_height']} height + {rec['n_force']} force rows; standard errors: {se}; "
        f"RMSE height {rec['rmse_height_m']:.3g} m, force {rec['rmse_force_n']:.3g} N"
    )
    doc = {
        "iab_types": {
            rec["type"]: {
                "radius": float(rec["radius_m"]),
                "thickness": float(rec["thickness_m"]),
                "material": mat_name,
                "ring_c4": _g6(rec["ring_c4_pa"]),
            }
        },
        "materials": {mat_name: material_entry(rec["model"], rec["params"], density_kg_m3, src)},
    }
    head = (
        f"# IAB type {rec['type']!r} calibrated by `iab calibrate` from {rec['bench_file']}.\n"
        f"# Copy both sections into a layout (SI units).\n"
    )
    return head + _dump(doc)


def tensile_entry_yaml(
    rec: Mapping[str, Any], density_kg_m3: float, metadata: Mapping[str, str] | None = None
) -> str:
    """The ``materials`` YAML of a tensile-fit record (``source`` names the file and the fit)."""
    a, b = rec["stretch_range"]
    se = ", ".join(
        f"{k} = {v:.6g} +- {e:.2g}"
        for k, v, e in fitted_parameter_rows(rec["params"], rec["std_errors"])
    )
    fmt = SRMD_CITATION if rec["format"] == "srmd" else "plain CSV"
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
    mat = material_entry(rec["model"], rec["params"], density_kg_m3, src)
    head = (
        f"# Material {rec['material']!r} fitted by `iab calibrate --tensile` to "
        f"{rec['tensile_file']}.\n# Copy the section into a layout (SI units).\n"
    )
    return head + _dump({"materials": {rec["material"]: mat}})
