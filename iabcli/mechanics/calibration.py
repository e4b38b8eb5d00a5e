"""Calibration of an IAB type's material and ring stiffness to bench measurements.

Bench data (docs/model/mechanics.md, "Bench CSV"): rows of a gauge pressure with either a free
apex height (free inflation) or a standoff and the normal force on a plate (contact). The model
is the clamped ring-reinforced membrane (:mod:`iabcli.mechanics.membrane`); the parameters are
the matrix constants of one strain-energy model plus the ring stiffness ``C4``, fitted in
log-space (all positive) by ``scipy.optimize.least_squares``. Residuals are normalised per
kind by the RMS of the measured values, so heights and forces weigh alike. Standard errors come
from the Jacobian at the optimum, ``cov = s^2 (J^T J)^-1`` with ``s^2`` the residual variance
per degree of freedom, mapped from log-parameters by the delta method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from .energies import StrainEnergy, make_energy
from .membrane import ClampedMembrane, DEFAULT_RING_CORE_FRACTION, _EPS
from .sphere import InflationDomainError

__all__ = ["BenchData", "CalibrationResult", "fit_bench", "FIT_PARAMETERS", "predict_bench"]

#: Fitted constants per model (the Yeoh and Ogden sets are identifiable from rich data only).
FIT_PARAMETERS = {
    "neo-hookean": ("mu",),
    "mooney-rivlin": ("c10", "c01"),
    "yeoh": ("c10", "c20", "c30"),
    "ogden": ("mu", "alpha"),
}


@dataclass(frozen=True)
class BenchData:
    """Bench measurements (all arrays of length n; NaN where a row has no such value).

    Attributes
    ----------
    pressure_pa
        Gauge pressure of each row (Pa).
    apex_height_m
        Free apex height (m) for free-inflation rows.
    standoff_m, force_n
        Plate standoff (m) and measured normal force (N) for contact rows.
    line
        Source line of each row (for messages), or 0.
    """

    pressure_pa: np.ndarray
    apex_height_m: np.ndarray
    standoff_m: np.ndarray
    force_n: np.ndarray
    line: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def is_height(self) -> np.ndarray:
        return np.isfinite(self.apex_height_m)

    @property
    def is_force(self) -> np.ndarray:
        return np.isfinite(self.force_n)


@dataclass(frozen=True)
class CalibrationResult:
    """The fitted IAB type and the fit's quality.

    Attributes
    ----------
    model
        Strain-energy model name.
    params
        Fitted matrix constants (Pa; Ogden ``alpha`` dimensionless) as :func:`make_energy` keys
        (Ogden values are one-element lists).
    ring_c4_pa
        Fitted (or fixed) ring stiffness (Pa).
    std_errors
        Standard error of every fitted quantity (same keys, plus ``ring_c4`` when fitted).
    rmse_height_m, rmse_force_n, r2_height, r2_force
        Fit quality per kind (NaN where the kind is absent).
    predicted_height_m, predicted_force_n
        Model values at the rows (NaN where not applicable).
    """

    model: str
    params: dict
    ring_c4_pa: float
    std_errors: dict
    rmse_height_m: float
    rmse_force_n: float
    r2_height: float
    r2_force: float
    n_height: int
    n_force: int
    nfev: int
    success: bool
    message: str
    predicted_height_m: np.ndarray
    predicted_force_n: np.ndarray
    energy: StrainEnergy


def _energy(model: str, names, values) -> StrainEnergy:
    p = dict(zip(names, values))
    if model == "ogden":
        p = {"mu": [p["mu"]], "alpha": [p["alpha"]]}
    return make_energy(model, p)


class _Forward:
    """Membrane predictions at the bench rows, warm-started from the previous parameter set."""

    def __init__(self, data: BenchData, radius_m, thickness_m, core, mesh):
        self.d = data
        self.a, self.h = radius_m, thickness_m
        self.core = core
        self.mesh = mesh
        self.cache_free = None
        self.cache_contact = None

    def membrane(self, energy, c4):
        top = float(np.nanmax(self.d.pressure_pa))
        return ClampedMembrane(energy.with_fibre(c4), self.a, self.h, ring_core_fraction=self.core,
                               n_log=self.mesh[0], n_lin=self.mesh[1],
                               max_scan_pressure_pa=1.05 * top)

    def predict(self, energy, c4):
        d = self.d
        m = self.membrane(energy, c4)
        hp = np.full(d.pressure_pa.size, np.nan)
        fp = np.full(d.pressure_pa.size, np.nan)
        ih = np.nonzero(d.is_height)[0]
        if ih.size:
            hp[ih] = self._free(m, d.pressure_pa[ih])
        jf = np.nonzero(d.is_force)[0]
        if jf.size:
            fp[jf] = self._contact(m, d.pressure_pa[jf], d.standoff_m[jf])
        return hp, fp

    def _free(self, m, p):
        pbar = p / m.pressure_scale_pa
        z = np.zeros(p.size)
        if self.cache_free is not None:
            C, F, nrm = m._collocate(pbar, z, z, *self.cache_free)
            if np.all(nrm <= 1e-9):
                self.cache_free = (C, F)
                return m._collocation_outputs(pbar, z, z, C, F)["height"] * m.radius_m
        st = m.free_state(pressure_pa=p)  # full continuation (raises above a limit point)
        C, F, _ = m._solve_free_at(pbar)
        self.cache_free = (C, F)
        return st.apex_height_m

    def _contact(self, m, p, s):
        pbar = p / m.pressure_scale_pa
        kh = np.zeros(p.size)
        target = s / m.radius_m
        if self.cache_contact is not None:
            xc, C, F = self.cache_contact
            try:
                x0 = xc.copy()
                C0, F0, n0 = m._collocate(pbar, x0, kh, C, F)
                if np.all(n0 <= 1e-9):
                    f0 = m._collocation_outputs(pbar, x0, kh, C0, F0)["height"] - target
                    x1 = np.clip(x0 * (1.0 + 1e-3) + 1e-4, _EPS * 10, 0.97)
                    for _ in range(12):
                        contact, xk, xf = m._meshes(x0)
                        prof = m._profile_of(xk, xf, C0, F0, contact)
                        Cg, Fg = m._transfer(prof, x1, kh)
                        C1, F1, n1 = m._collocate(pbar, x1, kh, Cg, Fg)
                        if np.any(n1 > 1e-9):
                            raise RuntimeError
                        out = m._collocation_outputs(pbar, x1, kh, C1, F1)
                        f1 = out["height"] - target
                        if np.all(np.abs(f1) <= 1e-9):
                            self.cache_contact = (x1, C1, F1)
                            return out["force"] * m.force_scale_n
                        with np.errstate(divide="ignore", invalid="ignore"):
                            x2 = np.where(f1 != f0, x1 - f1 * (x1 - x0) / (f1 - f0), x1)
                        x2 = np.clip(np.where(np.isfinite(x2), x2, x1), 0.5 * x1, 0.97)
                        x0, f0, C0, F0, x1 = x1, f1, C1, F1, x2
            except (RuntimeError, ValueError):
                pass
        r = m.contact_state(p, s, return_solution=True)
        if not np.all(r["in_contact"]):
            raise InflationDomainError("a force row's standoff is above the free apex height")
        idx, xc, C, F = r["_solution"]
        self.cache_contact = (xc, C, F)
        return r["normal_force_n"]


def _quality(meas, pred):
    ok = np.isfinite(meas)
    if not np.any(ok):
        return math.nan, math.nan
    e = pred[ok] - meas[ok]
    rmse = float(np.sqrt(np.mean(e ** 2)))
    ss = float(np.sum((meas[ok] - meas[ok].mean()) ** 2))
    r2 = 1.0 - float(np.sum(e ** 2)) / ss if ss > 0 else math.nan
    return rmse, r2


def predict_bench(data: BenchData, energy: StrainEnergy, radius_m: float, thickness_m: float,
                  ring_c4_pa: float, *, ring_core_fraction: float = DEFAULT_RING_CORE_FRACTION,
                  mesh=(24, 96)):
    """Model apex heights and forces at the bench rows: ``(height_m, force_n)`` (NaN elsewhere)."""
    return _Forward(data, radius_m, thickness_m, ring_core_fraction, mesh).predict(energy,
                                                                                   ring_c4_pa)


def fit_bench(data: BenchData, radius_m: float, thickness_m: float, *, model: str = "neo-hookean",
              initial: dict | None = None, ring_c4_pa: float = 1.0e6, fit_ring: bool = True,
              ring_core_fraction: float = DEFAULT_RING_CORE_FRACTION, mesh=(24, 96),
              max_nfev: int = 60) -> CalibrationResult:
    """Least-squares fit of the membrane model to bench data.

    Parameters
    ----------
    data
        The measurements (at least as many rows as fitted parameters + 1).
    radius_m, thickness_m
        The IAB type's disc radius and wall thickness (m), not fitted.
    model
        Strain-energy model; its :data:`FIT_PARAMETERS` are fitted.
    initial
        Starting constants (Pa; defaults: a Dragon-Skin-10-like set).
    ring_c4_pa, fit_ring
        Starting (or, with ``fit_ring=False``, fixed) ring stiffness (Pa).
    mesh
        ``(n_log, n_lin)`` of the membrane solver used while fitting.

    Raises
    ------
    ValueError
        Unknown model, too few rows, or a starting set the model cannot evaluate.
    """
    if model not in FIT_PARAMETERS:
        raise ValueError(f"unknown model {model!r} (expected one of {', '.join(FIT_PARAMETERS)})")
    names = list(FIT_PARAMETERS[model])
    defaults = {"mu": 7.2e4 if model == "neo-hookean" else 3.5e4, "alpha": 2.8, "c10": 3.6e4,
                "c01": 3.0e3, "c20": 2.5e2, "c30": 2.3e1}
    start = {k: float((initial or {}).get(k, defaults[k])) for k in names}
    if any(not v > 0 for v in start.values()):
        raise ValueError("starting constants must be positive (they are fitted in log-space)")
    n_par = len(names) + (1 if fit_ring else 0)
    nh, nf = int(data.is_height.sum()), int(data.is_force.sum())
    if nh + nf < n_par + 1:
        raise ValueError(f"{nh + nf} measurement rows cannot determine {n_par} parameters "
                         f"(expected at least {n_par + 1})")
    fwd = _Forward(data, radius_m, thickness_m, ring_core_fraction, mesh)
    scale_h = float(np.sqrt(np.nanmean(data.apex_height_m ** 2))) if nh else 1.0
    scale_f = float(np.sqrt(np.nanmean(data.force_n ** 2))) if nf else 1.0
    theta0 = np.log([start[k] for k in names] + ([ring_c4_pa] if fit_ring else []))
    big = 1e3

    def unpack(theta):
        vals = np.exp(theta)
        energy = _energy(model, names, vals[:len(names)])
        c4 = float(vals[-1]) if fit_ring else ring_c4_pa
        return energy, c4

    def residuals(theta):
        try:
            energy, c4 = unpack(theta)
            hp, fp = fwd.predict(energy, c4)
        except (ValueError, RuntimeError):
            return np.full(nh + nf, big)
        r = np.concatenate([(hp[data.is_height] - data.apex_height_m[data.is_height]) / scale_h,
                            (fp[data.is_force] - data.force_n[data.is_force]) / scale_f])
        return np.where(np.isfinite(r), r, big)

    r0 = residuals(theta0)
    if np.all(r0 == big):
        raise ValueError("the model cannot be evaluated at the starting parameters (snap-through "
                         "or no contact); give other starting constants")
    sol = optimize.least_squares(residuals, theta0, method="trf", x_scale=1.0, diff_step=1e-4,
                                 max_nfev=max_nfev)
    energy, c4 = unpack(sol.x)
    hp, fp = fwd.predict(energy, c4)
    m = nh + nf
    dof = max(m - n_par, 1)
    s2 = float(np.sum(sol.fun ** 2)) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        se_log = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        se_log = np.full(n_par, np.inf)
    vals = np.exp(sol.x)
    keys = names + (["ring_c4"] if fit_ring else [])
    std = {k: float(v * e) for k, v, e in zip(keys, vals, se_log)}
    params = dict(zip(names, (float(v) for v in vals[:len(names)])))
    if model == "ogden":
        params = {"mu": [params["mu"]], "alpha": [params["alpha"]]}
    rh, r2h = _quality(data.apex_height_m, hp)
    rf, r2f = _quality(data.force_n, fp)
    return CalibrationResult(model, params, float(c4), std, rh, rf, r2h, r2f, nh, nf,
                             int(sol.nfev), bool(sol.success), str(sol.message), hp, fp, energy)
