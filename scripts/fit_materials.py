"""Fit hyperelastic constants to the uniaxial tensile curves of the Soft Robotics Materials Database.

Reproduces (and with ``--check`` verifies) the fitted constants of ``iabcli/data/materials.yaml``::

    python scripts/fit_materials.py                 # the repo copy, tests/data/materials/
    python scripts/fit_materials.py --check DIR

Data: Marechal et al., Soft Robotics 2020 (doi 10.1089/soro.2019.0115), repository
LucMarechal/Soft-Robotics-Materials-Database at commit 8ff66c3, Tensile-Tests-Data/ (ODbL 1.0 /
DbCL 1.0; unchanged copies and attribution in tests/data/materials/). Columns used: Engineering
Strain, Engineering Stress (MPa), read by :func:`iabcli.layout.tensile.read_tensile_csv`.

The fits are :func:`iabcli.mechanics.calibration.fit_uniaxial` (least squares on the nominal
stress, standard errors from the Jacobian); ``iab calibrate --tensile FILE --model M
--max-strain E`` runs the same fit. Mooney-Rivlin is fitted only to show C01 < 0 (invalid for
inflation, so not bundled).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from iabcli.layout.tensile import read_tensile_csv  # noqa: E402
from iabcli.mechanics.calibration import fit_uniaxial  # noqa: E402

FILES = {
    "dragon-skin-10": "dragon-skin-10-medium-tensile.csv",
    "ecoflex-00-30": "ecoflex-00-30-tensile.csv",
}

#: The fits behind the bundled library entries: entry -> (data file, model, max engineering strain).
BUNDLED_FITS = {
    "dragon-skin-10": ("dragon-skin-10-medium-tensile.csv", "ogden", 3.0),
    "dragon-skin-10-ogden": ("dragon-skin-10-medium-tensile.csv", "ogden", 3.0),
    "ecoflex-00-30": ("ecoflex-00-30-tensile.csv", "yeoh", 6.0),
}

#: Every fit printed: (model, max engineering strain).
REPORTED_FITS = (("ogden", 3.0), ("yeoh", 6.0), ("mooney-rivlin", 3.0))


def fit_file(path: Path, model: str, max_strain: float):
    """``fit_uniaxial`` of one database file up to an engineering strain."""
    curve = read_tensile_csv(path)
    return fit_uniaxial(curve.stretch, curve.nominal_stress_pa, model, max_stretch=1.0 + max_strain)


def _flat(params: dict) -> dict:
    return {k: (v[0] if isinstance(v, list) else v) for k, v in params.items()}


def check_library(folder: Path, rel: float = 1e-4) -> list[str]:
    """Differences between the bundled constants and a re-fit (empty when they agree)."""
    from iabcli.layout.materials import library_material

    problems = []
    for entry, (fname, model, emax) in BUNDLED_FITS.items():
        fit = fit_file(folder / fname, model, emax)
        lib = library_material(entry)
        if lib.model != model:
            problems.append(f"{entry}: library model {lib.model}, fit {model}")
            continue
        have = _flat(lib.params())
        for k, v in _flat(fit.params).items():
            if not math.isclose(have.get(k, math.nan), v, rel_tol=rel):
                problems.append(f"{entry}: {k} = {have.get(k)} in the library, {v:.6g} fitted")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", default=str(REPO / "tests" / "data" / "materials"))
    ap.add_argument(
        "--check", action="store_true", help="exit 1 unless the bundled constants are reproduced"
    )
    args = ap.parse_args(argv)
    folder = Path(args.folder)
    for name, fname in FILES.items():
        for model, emax in REPORTED_FITS:
            fit = fit_file(folder / fname, model, emax)
            se = _flat(fit.std_errors)
            vals = ", ".join(f"{k} = {v:.6g} +- {se[k]:.2g}" for k, v in _flat(fit.params).items())
            valid = "valid" if fit.valid_for_inflation else "INVALID for inflation"
            print(
                f"{name:15s} {model:13s} strain<={emax:g} n={fit.n_points:3d}  [{vals}]  "
                f"RMSE {fit.rmse_pa / 1e3:.2f} kPa  R2 {fit.r2:.5f}  {valid}"
            )
    if args.check:
        problems = check_library(folder)
        for p in problems:
            print(f"mismatch: {p}", file=sys.stderr)
        print("bundled constants reproduced" if not problems else "bundled constants differ")
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
