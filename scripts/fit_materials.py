"""Fit hyperelastic constants to the uniaxial tensile curves of the Soft Robotics Materials Database.

Reproduces the fitted constants of ``iabcli/data/materials.yaml``::

    python scripts/fit_materials.py /work/shared/data/materials

Data: Marechal et al., Soft Robotics 2020 (doi 10.1089/soro.2019.0115), repository
LucMarechal/Soft-Robotics-Materials-Database at commit 8ff66c3, Tensile-Tests-Data/ (ODbL 1.0 /
DbCL 1.0). Columns used: Engineering Strain, Engineering Stress (MPa).

Uniaxial incompressible nominal stress: ``P = dW/dlam`` along ``(lam, lam^-1/2, lam^-1/2)``.
Least squares on the stress (scipy), up to a maximum engineering strain; standard errors from the
Jacobian. Mooney-Rivlin is fitted only to show C01 < 0 (refused for inflation).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

FILES = {"dragon-skin-10": "dragon-skin-10-medium-tensile.csv",
         "ecoflex-00-30": "ecoflex-00-30-tensile.csv"}


def read_curve(path: Path):
    lines = path.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Time (s)"))
    rows = [line.split(";") for line in lines[start + 1:] if line.strip() and line.split(";")[0]]
    data = np.array([[float(v) for v in r[:5]] for r in rows])
    return 1.0 + data[:, 3], data[:, 4] * 1e6  # stretch, nominal stress (Pa)


def models():
    def yeoh(p, lam):
        c10, c20, c30 = p
        x = lam ** 2 + 2.0 / lam - 3.0
        return 2.0 * (lam - lam ** -2) * (c10 + 2.0 * c20 * x + 3.0 * c30 * x ** 2)

    def ogden1(p, lam):
        mu, alpha = p
        return mu * (lam ** (alpha - 1.0) - lam ** (-alpha / 2.0 - 1.0))

    def mooney(p, lam):
        c10, c01 = p
        return 2.0 * (lam - lam ** -2) * (c10 + c01 / lam)

    return {"yeoh": (yeoh, [3e4, 1e2, 1.0]), "ogden": (ogden1, [3e4, 2.5]),
            "mooney-rivlin": (mooney, [3e4, 1e3])}


def fit(lam, stress, model, max_strain):
    fn, p0 = models()[model]
    sel = lam - 1.0 <= max_strain
    res = least_squares(lambda p: fn(p, lam[sel]) - stress[sel], p0, x_scale=np.abs(p0))
    dof = int(sel.sum()) - len(p0)
    s2 = float(np.sum(res.fun ** 2)) / dof
    se = np.sqrt(np.diag(np.linalg.inv(res.jac.T @ res.jac)) * s2)
    rmse = float(np.sqrt(np.mean(res.fun ** 2)))
    r2 = 1.0 - float(np.sum(res.fun ** 2)) / float(np.sum((stress[sel] - stress[sel].mean()) ** 2))
    return res.x, se, rmse, r2, int(sel.sum())


def main(folder: str) -> None:
    for name, fname in FILES.items():
        lam, stress = read_curve(Path(folder) / fname)
        for model, emax in (("ogden", 3.0), ("yeoh", 6.0), ("mooney-rivlin", 3.0)):
            x, se, rmse, r2, n = fit(lam, stress, model, emax)
            vals = ", ".join(f"{v:.6g} +- {e:.2g}" for v, e in zip(x, se))
            print(f"{name:15s} {model:13s} strain<={emax:g} n={n:3d}  [{vals}]  "
                  f"RMSE {rmse / 1e3:.2f} kPa  R2 {r2:.5f}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/data/materials")
