"""Calibration of an IAB type's material and ring stiffness to bench measurements, and of a
material's strain energy to a uniaxial tensile curve.

Bench data (docs/model/mechanics.md, "Bench CSV"): rows of a gauge pressure with either a free
apex height (free inflation) or a standoff and the normal force on a plate (contact). The model
is the clamped ring-reinforced membrane (:mod:`iabcli.mechanics.membrane`); the parameters are
the matrix constants of one strain-energy model plus the ring stiffness ``C4``, fitted in
log-space (all positive) by ``scipy.optimize.least_squares``. Residuals are normalised per
kind by the RMS of the measured values, so heights and forces weigh alike. Standard errors come
from the Jacobian at the optimum, ``cov = s^2 (J^T J)^-1`` with ``s^2`` the residual variance
per degree of freedom, mapped from log-parameters by the delta method.

Tensile data (docs/model/mechanics.md, "Tensile fits"): :func:`fit_uniaxial` fits the constants
of one strain energy to nominal (engineering) stress against stretch of an incompressible
uniaxial test, in linear parameter space (Mooney-Rivlin ``C01`` and Yeoh ``C30`` may come out
negative), and says whether the fitted set is valid for inflation (:func:`make_energy`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from .energies import ArrayIn, StrainEnergy, StrainEnergyError, make_energy
from .errors import CalibrationError, InflationDomainError, SolverError
from .membrane import _EPS, DEFAULT_RING_CORE_FRACTION, ClampedMembrane
from .numerics import FloatArray

BoolArray = NDArray[np.bool_]

__all__ = [
    "FIT_PARAMETERS",
    "MAX_OGDEN_TERMS",
    "BenchCalibration",
    "BenchData",
    "CalibrationResult",
    "TensileCalibration",
    "UniaxialFit",
    "calibrate_bench",
    "calibrate_tensile",
    "fit_bench",
    "fit_uniaxial",
    "predict_bench",
    "uniaxial_nominal_stress_pa",
    "uniaxial_parameter_names",
]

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

    pressure_pa: FloatArray
    apex_height_m: FloatArray
    standoff_m: FloatArray
    force_n: FloatArray
    line: NDArray[Any] = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def is_height(self) -> BoolArray:
        """Rows that measured a free apex height."""
        out: BoolArray = np.isfinite(self.apex_height_m)
        return out

    @property
    def is_force(self) -> BoolArray:
        """Rows that measured a contact force."""
        out: BoolArray = np.isfinite(self.force_n)
        return out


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
    params: dict[str, Any]
    ring_c4_pa: float
    std_errors: dict[str, float]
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


def _energy(model: str, names: list[str], values: FloatArray) -> StrainEnergy:
    p: dict[str, Any] = dict(zip(names, values, strict=False))
    if model == "ogden":
        p = {"mu": [p["mu"]], "alpha": [p["alpha"]]}
    return make_energy(model, p)


class _Forward:
    """Membrane predictions at the bench rows, warm-started from the previous parameter set."""

    def __init__(
        self,
        data: BenchData,
        radius_m: float,
        thickness_m: float,
        core: float,
        mesh: tuple[int, int],
    ) -> None:
        self.d = data
        self.a, self.h = radius_m, thickness_m
        self.core = core
        self.mesh = mesh
        self.cache_free: tuple[FloatArray, FloatArray] | None = None
        self.cache_contact: tuple[FloatArray, FloatArray, FloatArray] | None = None

    def membrane(self, energy: StrainEnergy, c4: float) -> ClampedMembrane:
        top = float(np.nanmax(self.d.pressure_pa))
        return ClampedMembrane(
            energy.with_fibre(c4),
            self.a,
            self.h,
            ring_core_fraction=self.core,
            n_log=self.mesh[0],
            n_lin=self.mesh[1],
            max_scan_pressure_pa=1.05 * top,
        )

    def predict(self, energy: StrainEnergy, c4: float) -> tuple[FloatArray, FloatArray]:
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

    def _free(self, m: ClampedMembrane, p: FloatArray) -> FloatArray:
        pbar = p / m.pressure_scale_pa
        z = np.zeros(p.size)
        if self.cache_free is not None:
            C, F, nrm = m._collocate(pbar, z, z, *self.cache_free)
            if np.all(nrm <= 1e-9):
                self.cache_free = (C, F)
                out: FloatArray = m._outputs(pbar, z, z, C, F).height * m.radius_m
                return out
        st = m.free_state(pressure_pa=p)  # full continuation (raises above a limit point)
        C, F, _ = m.solve_free(pbar)
        self.cache_free = (C, F)
        return st.apex_height_m

    def _contact(self, m: ClampedMembrane, p: FloatArray, s: FloatArray) -> FloatArray:
        pbar = p / m.pressure_scale_pa
        kh = np.zeros(p.size)
        target = s / m.radius_m
        if self.cache_contact is not None:
            try:
                got = self._contact_secant(m, pbar, kh, target, *self.cache_contact)
            except (SolverError, ValueError):
                got = None
            if got is not None:
                return got
        r = m.contact_state(p, s)
        if not np.all(r.in_contact) or r.warm_start is None:
            raise InflationDomainError("a force row's standoff is above the free apex height")
        w = r.warm_start
        self.cache_contact = (w.contact_fraction, w.nodes_contact, w.nodes_free)
        return r.normal_force_n

    def _contact_secant(
        self,
        m: ClampedMembrane,
        pbar: FloatArray,
        kh: FloatArray,
        target: FloatArray,
        xc: FloatArray,
        C: FloatArray,
        F: FloatArray,
    ) -> FloatArray | None:
        """Forces from the previous parameter set's solutions by a secant iteration on the
        patch fraction (``None`` when it does not converge: the caller solves from scratch)."""
        x0 = xc.copy()
        C0, F0, n0 = m._collocate(pbar, x0, kh, C, F)
        if not np.all(n0 <= 1e-9):
            return None
        f0 = m._outputs(pbar, x0, kh, C0, F0).height - target
        x1 = np.clip(x0 * (1.0 + 1e-3) + 1e-4, _EPS * 10, 0.97)
        for _ in range(12):
            C1, F1, n1 = m._solve_contact_from(m._profile_at(x0, C0, F0), pbar, x1, kh)
            if not np.all(n1 <= 1e-9):
                return None
            out = m._outputs(pbar, x1, kh, C1, F1)
            f1 = out.height - target
            if np.all(np.abs(f1) <= 1e-9):
                self.cache_contact = (x1, C1, F1)
                force: FloatArray = out.force * m.force_scale_n
                return force
            with np.errstate(divide="ignore", invalid="ignore"):
                x2 = np.where(f1 != f0, x1 - f1 * (x1 - x0) / (f1 - f0), x1)
            x2 = np.clip(np.where(np.isfinite(x2), x2, x1), 0.5 * x1, 0.97)
            x0, f0, C0, F0, x1 = x1, f1, C1, F1, x2
        return None


def _quality(meas: FloatArray, pred: FloatArray) -> tuple[float, float]:
    ok = np.isfinite(meas)
    if not np.any(ok):
        return math.nan, math.nan
    e = pred[ok] - meas[ok]
    rmse = float(np.sqrt(np.mean(e**2)))
    ss = float(np.sum((meas[ok] - meas[ok].mean()) ** 2))
    r2 = 1.0 - float(np.sum(e**2)) / ss if ss > 0 else math.nan
    return rmse, r2


def predict_bench(
    data: BenchData,
    energy: StrainEnergy,
    radius_m: float,
    thickness_m: float,
    ring_c4_pa: float,
    *,
    ring_core_fraction: float = DEFAULT_RING_CORE_FRACTION,
    mesh: tuple[int, int] = (24, 96),
) -> tuple[FloatArray, FloatArray]:
    """Model apex heights and forces at the bench rows: ``(height_m, force_n)`` (NaN elsewhere)."""
    return _Forward(data, radius_m, thickness_m, ring_core_fraction, mesh).predict(
        energy, ring_c4_pa
    )


def fit_bench(
    data: BenchData,
    radius_m: float,
    thickness_m: float,
    *,
    model: str = "neo-hookean",
    initial: dict[str, float] | None = None,
    ring_c4_pa: float = 1.0e6,
    fit_ring: bool = True,
    ring_core_fraction: float = DEFAULT_RING_CORE_FRACTION,
    mesh: tuple[int, int] = (24, 96),
    max_nfev: int = 60,
) -> CalibrationResult:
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
        raise CalibrationError(
            f"unknown model {model!r} (expected one of {', '.join(FIT_PARAMETERS)})"
        )
    names = list(FIT_PARAMETERS[model])
    defaults = {
        "mu": 7.2e4 if model == "neo-hookean" else 3.5e4,
        "alpha": 2.8,
        "c10": 3.6e4,
        "c01": 3.0e3,
        "c20": 2.5e2,
        "c30": 2.3e1,
    }
    start = {k: float((initial or {}).get(k, defaults[k])) for k in names}
    if any(not v > 0 for v in start.values()):
        raise CalibrationError("starting constants must be positive (they are fitted in log-space)")
    n_par = len(names) + (1 if fit_ring else 0)
    nh, nf = int(data.is_height.sum()), int(data.is_force.sum())
    if nh + nf < n_par + 1:
        raise CalibrationError(
            f"{nh + nf} measurement rows cannot determine {n_par} parameters "
            f"(expected at least {n_par + 1})"
        )
    fwd = _Forward(data, radius_m, thickness_m, ring_core_fraction, mesh)
    scale_h = float(np.sqrt(np.nanmean(data.apex_height_m**2))) if nh else 1.0
    scale_f = float(np.sqrt(np.nanmean(data.force_n**2))) if nf else 1.0
    theta0 = np.log([start[k] for k in names] + ([ring_c4_pa] if fit_ring else []))
    big = 1e3

    def unpack(theta: FloatArray) -> tuple[StrainEnergy, float]:
        vals = np.exp(theta)
        energy = _energy(model, names, vals[: len(names)])
        c4 = float(vals[-1]) if fit_ring else ring_c4_pa
        return energy, c4

    def residuals(theta: FloatArray) -> FloatArray:
        try:
            energy, c4 = unpack(theta)
            hp, fp = fwd.predict(energy, c4)
        except (ValueError, RuntimeError):
            return np.full(nh + nf, big)
        r = np.concatenate(
            [
                (hp[data.is_height] - data.apex_height_m[data.is_height]) / scale_h,
                (fp[data.is_force] - data.force_n[data.is_force]) / scale_f,
            ]
        )
        return np.where(np.isfinite(r), r, big)

    r0 = residuals(theta0)
    if np.all(r0 == big):
        raise CalibrationError(
            "the model cannot be evaluated at the starting parameters (snap-through "
            "or no contact); give other starting constants"
        )
    sol = optimize.least_squares(
        residuals, theta0, method="trf", x_scale=1.0, diff_step=1e-4, max_nfev=max_nfev
    )
    energy, c4 = unpack(sol.x)
    hp, fp = fwd.predict(energy, c4)
    m = nh + nf
    dof = max(m - n_par, 1)
    s2 = float(np.sum(sol.fun**2)) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        se_log = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        se_log = np.full(n_par, np.inf)
    vals = np.exp(sol.x)
    keys = names + (["ring_c4"] if fit_ring else [])
    std = {k: float(v * e) for k, v, e in zip(keys, vals, se_log, strict=False)}
    params: dict[str, Any] = dict(zip(names, (float(v) for v in vals[: len(names)]), strict=False))
    if model == "ogden":
        params = {"mu": [params["mu"]], "alpha": [params["alpha"]]}
    rh, r2h = _quality(data.apex_height_m, hp)
    rf, r2f = _quality(data.force_n, fp)
    return CalibrationResult(
        model,
        params,
        float(c4),
        std,
        rh,
        rf,
        r2h,
        r2f,
        nh,
        nf,
        int(sol.nfev),
        bool(sol.success),
        str(sol.message),
        hp,
        fp,
        energy,
    )


# ---------------------------------------------------------------------------- uniaxial tensile fits

#: Largest number of Ogden terms :func:`fit_uniaxial` fits.
MAX_OGDEN_TERMS = 3

# Exponent grid for the Ogden starting values: for fixed exponents the moduli enter the stress
# linearly, so every combination is solved exactly and the best one starts the nonlinear fit.
_OGDEN_ALPHA_GRID = (-4.0, -2.0, -1.0, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 8.0)


def uniaxial_parameter_names(model: str, terms: int = 1) -> tuple[str, ...]:
    """Names of the fitted constants, in the order of :attr:`UniaxialFit.covariance`.

    ``("mu",)``, ``("c10", "c01")``, ``("c10", "c20", "c30")`` or, for an ``n``-term Ogden
    energy, ``("mu1", ..., "mun", "alpha1", ..., "alphan")``.
    """
    if model == "ogden":
        return tuple(f"mu{i + 1}" for i in range(terms)) + tuple(
            f"alpha{i + 1}" for i in range(terms)
        )
    return {"neo-hookean": ("mu",), "mooney-rivlin": ("c10", "c01"), "yeoh": ("c10", "c20", "c30")}[
        model
    ]


def _unchecked_energy(model: str, x: NDArray[Any] | list[float]) -> StrainEnergy:
    """The energy of a parameter vector, without :func:`make_energy`'s inflation checks (a
    least-squares iterate or a Mooney-Rivlin set with ``C01 < 0`` must still be evaluated)."""
    v = [float(t) for t in x]
    if model == "neo-hookean":
        return StrainEnergy(model, c1_terms=(v[0] / 2.0, 0.0, 0.0))
    if model == "mooney-rivlin":
        return StrainEnergy(model, c1_terms=(v[0], 0.0, 0.0), c2_terms=v[1])
    if model == "yeoh":
        return StrainEnergy(model, c1_terms=(v[0], v[1], v[2]))
    n = len(v) // 2
    return StrainEnergy(model, ogden_mu=tuple(v[:n]), ogden_alpha=tuple(v[n:]))


def _params_dict(model: str, x: NDArray[Any] | list[float]) -> dict[str, Any]:
    v = [float(t) for t in x]
    if model == "ogden":
        n = len(v) // 2
        return {"mu": v[:n], "alpha": v[n:]}
    return dict(zip(uniaxial_parameter_names(model), v, strict=False))


def uniaxial_nominal_stress_pa(energy: StrainEnergy, stretch: ArrayIn) -> FloatArray:
    """Nominal (engineering) stress of incompressible uniaxial tension (Pa).

    Parameters
    ----------
    energy
        The strain energy (its fibre term, if any, acts too).
    stretch : array_like, shape (...)
        Axial stretch ``lam > 0`` (1 = undeformed).

    Returns
    -------
    ndarray, shape (...)
        ``P = (sigma_1 - sigma_3) / lam`` with the lateral stretches ``lam2 = lam3 = lam^-1/2``
        and the lateral faces traction-free (``sigma_3 = 0`` fixes the hydrostatic pressure).

    Notes
    -----
    Paper eq 24 (``sigma_i = lam_i dW/dlam_i - p``); docs/model/mechanics.md "Tensile fits".
    """
    lam = np.asarray(stretch, dtype=float)
    lat = lam**-0.5
    s1, _, s3 = energy.principal_stress_pa(lam, lat, lat)
    out: FloatArray = (s1 - s3) / lam
    return out


@dataclass(frozen=True)
class UniaxialFit:
    """A strain energy fitted to a uniaxial tensile curve.

    Attributes
    ----------
    model
        Strain-energy model name (``terms`` Ogden terms for ``"ogden"``).
    params
        Fitted constants as :func:`make_energy` keys (Pa; Ogden ``mu`` and ``alpha`` lists, the
        exponents dimensionless).
    std_errors
        Standard error of every constant, same keys and shapes as ``params``; ``inf`` when the
        Jacobian is rank deficient (the curve does not determine the constants).
    parameter_names
        Flat names of the fitted constants (:func:`uniaxial_parameter_names`).
    covariance : ndarray, shape (k, k)
        Covariance of the constants in ``parameter_names`` order (Pa^2, mixed for Ogden).
    rmse_pa
        Root-mean-square stress residual over the fitted points (Pa, unweighted).
    r2
        Coefficient of determination over the fitted points (unweighted).
    n_points
        Number of points fitted (those with ``stretch <= max_stretch``).
    stretch_range
        ``(min, max)`` stretch of the fitted points.
    valid_for_inflation
        Whether :func:`make_energy` accepts the set (positive, increasing equibiaxial and planar
        wall tension up to its check stretch); a uniaxial Mooney-Rivlin fit usually has
        ``C01 < 0`` and is not.
    invalid_reason
        :func:`make_energy`'s message when not valid, else ``None``.
    energy
        The validated :class:`StrainEnergy`, or ``None`` when not valid for inflation.
    terms
        Number of Ogden terms (1 for the other models).
    converged, nfev, message
        ``scipy.optimize.least_squares`` status.
    """

    model: str
    params: dict[str, Any]
    std_errors: dict[str, Any]
    parameter_names: tuple[str, ...]
    covariance: np.ndarray
    rmse_pa: float
    r2: float
    n_points: int
    stretch_range: tuple[float, float]
    valid_for_inflation: bool
    invalid_reason: str | None
    energy: StrainEnergy | None
    terms: int
    converged: bool
    nfev: int
    message: str

    def nominal_stress_pa(self, stretch: ArrayIn) -> FloatArray:
        """The fitted curve at ``stretch`` (shape ``(...)``, Pa), valid for inflation or not."""
        x = (
            [self.params[k] for k in self.parameter_names]
            if self.model != "ogden"
            else list(self.params["mu"]) + list(self.params["alpha"])
        )
        return uniaxial_nominal_stress_pa(_unchecked_energy(self.model, x), stretch)


def _linear_columns(
    model: str, lam: FloatArray, alphas: tuple[float, ...] | None = None
) -> FloatArray:
    """Stress of each unit constant (the stress is linear in the moduli), shape ``(n, k)``."""
    if model == "ogden":
        return np.stack(
            [
                uniaxial_nominal_stress_pa(
                    StrainEnergy("ogden", ogden_mu=(1.0,), ogden_alpha=(a,)), lam
                )
                for a in alphas or ()
            ],
            axis=-1,
        )
    k = len(uniaxial_parameter_names(model))
    return np.stack(
        [uniaxial_nominal_stress_pa(_unchecked_energy(model, np.eye(k)[i]), lam) for i in range(k)],
        axis=-1,
    )


def _ogden_starts(
    lam: FloatArray, y: FloatArray, sw: FloatArray, terms: int, keep: int = 3
) -> list[FloatArray]:
    """The ``keep`` best exponent combinations of the grid, moduli by non-negative least
    squares on ``sign(alpha_p) mu_p`` (every term stable, see :func:`fit_uniaxial`)."""
    import itertools

    found = []
    for alphas in itertools.combinations(_OGDEN_ALPHA_GRID, terms):
        sign = np.sign(alphas)
        A = _linear_columns("ogden", lam, alphas) * sw[:, None] * sign
        c, res = optimize.nnls(A, y * sw)
        # least_squares needs a strictly feasible start: lift moduli that sit on their bound
        c = np.maximum(c, 1e-3 * max(float(c.max()), 1.0))
        found.append((res, tuple(alphas), np.concatenate([sign * c, alphas])))
    found.sort(key=lambda t: (t[0], t[1]))
    return [f[2] for f in found[:keep]]


def _ogden_bounds(x0: FloatArray) -> tuple[FloatArray, FloatArray]:
    n = x0.size // 2
    sign = np.sign(x0[n:])
    lo = np.concatenate([np.where(sign > 0, 0.0, -np.inf), np.where(sign > 0, 1e-3, -40.0)])
    hi = np.concatenate([np.where(sign > 0, np.inf, 0.0), np.where(sign > 0, 40.0, -1e-3)])
    return lo, hi


def fit_uniaxial(
    stretch: ArrayIn,
    nominal_stress_pa: ArrayIn,
    model: str,
    *,
    max_stretch: float | None = None,
    weights: ArrayIn | None = None,
    terms: int = 1,
) -> UniaxialFit:
    """Least-squares fit of a strain energy to an incompressible uniaxial tensile curve.

    Parameters
    ----------
    stretch : array_like, shape (n,)
        Axial stretch ``lam = 1 + engineering strain`` of each point (> 0).
    nominal_stress_pa : array_like, shape (n,)
        Measured nominal (engineering) stress, force over undeformed area (Pa).
    model
        ``"neo-hookean"``, ``"mooney-rivlin"``, ``"yeoh"`` or ``"ogden"``.
    max_stretch
        Fit only the points with ``stretch <= max_stretch`` (default: all).
    weights : array_like, shape (n,), optional
        Non-negative weights ``w_i`` of the squared residuals (default 1).
    terms
        Number of Ogden terms, 1 to :data:`MAX_OGDEN_TERMS` (only for ``"ogden"``).

    Returns
    -------
    UniaxialFit

    Raises
    ------
    ValueError
        Unknown model, bad ``terms``, mismatched or non-finite arrays, a stretch <= 0, negative
        weights, or fewer fitted points than constants + 1.

    Notes
    -----
    Model stress: :func:`uniaxial_nominal_stress_pa` (paper eq 24). Minimises
    ``sum_i w_i (P(lam_i) - P_i)^2`` with ``scipy.optimize.least_squares`` (TRF), started at the
    exact linear least-squares solution (invariant models: the stress is linear in the
    constants) or at the best Ogden exponent combination of a grid. Every Ogden term is kept
    stable, ``mu_p alpha_p > 0`` (bounds on the moduli, the exponents keep the sign they start
    with): unconstrained multi-term fits of one curve otherwise drift into pairs of huge
    cancelling terms that fit the data and mean nothing. Standard errors:
    ``cov = s^2 (J^T W J)^-1``, ``s^2 = sum w r^2 / (n - k)``, ``J`` the Jacobian at the optimum.
    Validity for inflation: :func:`make_energy` on the fitted set.
    """
    if model not in FIT_PARAMETERS:
        raise CalibrationError(
            f"unknown model {model!r} (expected one of {', '.join(FIT_PARAMETERS)})"
        )
    if model == "ogden":
        if not (isinstance(terms, (int, np.integer)) and 1 <= terms <= MAX_OGDEN_TERMS):
            raise CalibrationError(f"ogden terms must be 1 to {MAX_OGDEN_TERMS} (got {terms!r})")
    elif terms != 1:
        raise CalibrationError(f"terms applies to ogden only (got {terms} for {model})")
    lam_all = np.asarray(stretch, dtype=float)
    y_all = np.asarray(nominal_stress_pa, dtype=float)
    if lam_all.ndim != 1 or lam_all.shape != y_all.shape:
        raise CalibrationError(
            f"stretch and stress must be 1-D arrays of one length (got shapes "
            f"{lam_all.shape} and {y_all.shape})"
        )
    if not (np.all(np.isfinite(lam_all)) and np.all(np.isfinite(y_all))):
        raise CalibrationError("stretch and stress must be finite")
    if np.any(lam_all <= 0):
        raise CalibrationError(f"stretch must be positive (got {float(lam_all.min()):.6g})")
    w_all = np.ones_like(lam_all) if weights is None else np.asarray(weights, dtype=float)
    if w_all.shape != lam_all.shape or not np.all(np.isfinite(w_all)) or np.any(w_all < 0):
        raise CalibrationError("weights must be finite, non-negative and one per point")
    sel = np.ones(lam_all.shape, bool) if max_stretch is None else lam_all <= float(max_stretch)
    sel &= w_all > 0
    lam, y, w = lam_all[sel], y_all[sel], w_all[sel]
    names = uniaxial_parameter_names(model, int(terms))
    k = len(names)
    if lam.size < k + 1:
        limit = "" if max_stretch is None else f" up to stretch {float(max_stretch):g}"
        raise CalibrationError(
            f"{lam.size} points{limit} cannot determine {k} constants of {model} "
            f"(expected at least {k + 1})"
        )
    sw = np.sqrt(w)
    if model == "ogden":
        starts = _ogden_starts(lam, y, sw, int(terms), keep=1 if terms == 1 else 3)
    else:
        A = _linear_columns(model, lam) * sw[:, None]
        starts = [np.linalg.lstsq(A, y * sw, rcond=None)[0]]

    def residuals(x: FloatArray) -> FloatArray:
        r = sw * (uniaxial_nominal_stress_pa(_unchecked_energy(model, x), lam) - y)
        return np.where(np.isfinite(r), r, 1e30)

    sol: Any = None
    sol_scale = np.ones(0)
    for x0 in starts:
        # Parameters differ by orders of magnitude (moduli in Pa, exponents ~1): scale them.
        scale = np.where(np.abs(x0) > 0, np.abs(x0), 1.0)
        bounds = _ogden_bounds(x0) if model == "ogden" else (-np.inf, np.inf)
        with np.errstate(over="ignore", invalid="ignore"):
            trial = optimize.least_squares(
                residuals,
                x0,
                jac="3-point",
                x_scale=scale,
                method="trf",
                bounds=bounds,
                xtol=1e-12,
                ftol=1e-12,
                gtol=1e-12,
                max_nfev=2000,
            )
        if sol is None or trial.cost < sol.cost:
            sol, sol_scale = trial, scale
    x = sol.x
    dof = max(lam.size - k, 1)
    s2 = float(np.sum(sol.fun**2)) / dof
    # Invert in the scaled parameters u = x / scale (J_u = J_x diag(scale)): well conditioned.
    # A (numerically) rank-deficient Jacobian means the data do not determine the constants
    # (e.g. two Ogden terms with coincident exponents): their standard errors are infinite.
    Js = sol.jac * sol_scale
    sv = np.linalg.svd(Js, compute_uv=False)
    if sv.size and sv.min() > 1e-9 * sv.max():
        cov = np.linalg.inv(Js.T @ Js) * s2 * np.outer(sol_scale, sol_scale)
    else:
        cov = np.full((k, k), np.inf)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    pred = uniaxial_nominal_stress_pa(_unchecked_energy(model, x), lam)
    rmse, r2 = _quality(y, pred)
    params = _params_dict(model, x)
    std = _params_dict(model, se)
    try:
        energy = make_energy(model, params)
        valid, reason = True, None
    except StrainEnergyError as exc:
        energy, valid, reason = None, False, str(exc)
    return UniaxialFit(
        model,
        params,
        std,
        names,
        cov,
        rmse,
        r2,
        int(lam.size),
        (float(lam.min()), float(lam.max())),
        valid,
        reason,
        energy,
        int(terms),
        bool(sol.success),
        int(sol.nfev),
        str(sol.message),
    )


# ---------------------------------------------------------------------------- workflows
@dataclass(frozen=True)
class BenchCalibration:
    """The result of :func:`calibrate_bench` (the ``iab calibrate BENCH.csv`` workflow).

    Attributes
    ----------
    type_name
        Name of the IAB type the fit describes.
    source_file, source_sha256
        Provenance of the bench data (as given by the caller; recorded, not read).
    radius_m, thickness_m
        The tested IAB's disc radius and wall thickness (m).
    ring_fitted
        Whether the ring stiffness was fitted (else held at its start value).
    fit
        The least-squares result.
    data
        The bench measurements fitted.
    """

    type_name: str
    source_file: str
    source_sha256: str
    radius_m: float
    thickness_m: float
    ring_fitted: bool
    fit: CalibrationResult
    data: BenchData

    def as_record(self, output: str | None = None) -> dict[str, object]:
        """The JSON record of ``iab calibrate`` (``output``: the entry file written, if any)."""
        res = self.fit
        return {
            "type": self.type_name,
            "bench_file": self.source_file,
            "bench_sha256": self.source_sha256,
            "radius_m": self.radius_m,
            "thickness_m": self.thickness_m,
            "model": res.model,
            "params": res.params,
            "ring_c4_pa": res.ring_c4_pa,
            "ring_fitted": self.ring_fitted,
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
            "output": output,
        }


def calibrate_bench(
    data: BenchData,
    type_name: str,
    radius_m: float,
    thickness_m: float,
    *,
    model: str = "ogden",
    ring_c4_pa: float = 1.0e6,
    fit_ring: bool = True,
    source_file: str = "",
    source_sha256: str = "",
) -> BenchCalibration:
    """Fit an IAB type's material and rings to bench data (:func:`fit_bench`) and package it.

    Raises
    ------
    CalibrationError
        Too few rows, an unknown model, or a start the model cannot evaluate.
    SolverError
        The membrane solver fails at the fitted parameters.
    """
    res = fit_bench(
        data, radius_m, thickness_m, model=model, ring_c4_pa=ring_c4_pa, fit_ring=fit_ring
    )
    return BenchCalibration(
        type_name, source_file, source_sha256, radius_m, thickness_m, fit_ring, res, data
    )


@dataclass(frozen=True)
class TensileCalibration:
    """The result of :func:`calibrate_tensile` (the ``iab calibrate --tensile`` workflow).

    Attributes
    ----------
    material_name
        Name of the materials entry the fit describes.
    source_file, source_sha256, source_format, source_columns, n_rows
        Provenance of the curve (as given by the caller; recorded, not read).
    max_strain
        Engineering-strain cap of the fitted points, or ``None`` (all points).
    fit
        The least-squares result.
    stretch, nominal_stress_pa : ndarray, shape (n_rows,)
        The whole curve (fitted and not).
    """

    material_name: str
    source_file: str
    source_sha256: str
    source_format: str
    source_columns: tuple[str, ...]
    n_rows: int
    max_strain: float | None
    fit: UniaxialFit
    stretch: FloatArray
    nominal_stress_pa: FloatArray

    def as_record(self, output: str | None = None) -> dict[str, object]:
        """The JSON record of ``iab calibrate --tensile`` (``output``: the entry written)."""
        fit = self.fit
        return {
            "material": self.material_name,
            "tensile_file": self.source_file,
            "tensile_sha256": self.source_sha256,
            "format": self.source_format,
            "columns": list(self.source_columns),
            "model": fit.model,
            "terms": fit.terms,
            "params": fit.params,
            "std_errors": fit.std_errors,
            "max_strain": self.max_strain,
            "stretch_range": list(fit.stretch_range),
            "n_points": fit.n_points,
            "n_rows": self.n_rows,
            "rmse_pa": fit.rmse_pa,
            "r2": fit.r2,
            "valid_for_inflation": fit.valid_for_inflation,
            "invalid_reason": fit.invalid_reason,
            "evaluations": fit.nfev,
            "converged": fit.converged,
            "message": fit.message,
            "output": output if fit.valid_for_inflation else None,
        }


def calibrate_tensile(
    stretch: FloatArray,
    nominal_stress_pa: FloatArray,
    material_name: str,
    *,
    model: str = "ogden",
    terms: int = 1,
    max_strain: float | None = None,
    source_file: str = "",
    source_sha256: str = "",
    source_format: str = "plain",
    source_columns: tuple[str, ...] = (),
) -> TensileCalibration:
    """Fit a strain energy to a uniaxial curve (:func:`fit_uniaxial`) and package it.

    Raises
    ------
    CalibrationError
        Unknown model, bad ``terms``, or too few points below the strain cap.
    """
    fit = fit_uniaxial(
        stretch,
        nominal_stress_pa,
        model,
        max_stretch=None if max_strain is None else 1.0 + max_strain,
        terms=terms,
    )
    return TensileCalibration(
        material_name,
        source_file,
        source_sha256,
        source_format,
        tuple(source_columns),
        int(np.asarray(stretch).size),
        max_strain,
        fit,
        np.asarray(stretch, dtype=float),
        np.asarray(nominal_stress_pa, dtype=float),
    )
