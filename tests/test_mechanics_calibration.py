"""Calibration: recovering known constants from synthetic bench data."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from iabcli.mechanics.calibration import BenchData, fit_bench, predict_bench
from iabcli.mechanics.energies import make_energy

PSI = 6894.757293168361
warnings.filterwarnings("ignore", category=RuntimeWarning)


def _synthetic():
    p_h = np.array([2.0, 5.0, 9.0]) * PSI
    p_f = np.array([4.0, 9.0]) * PSI
    n_h, n_f = p_h.size, p_f.size
    d = BenchData(
        np.concatenate([p_h, p_f]),
        np.concatenate([np.zeros(n_h), np.full(n_f, np.nan)]),
        np.concatenate([np.full(n_h, np.nan), np.full(n_f, 0.012)]),
        np.concatenate([np.full(n_h, np.nan), np.zeros(n_f)]),
    )
    truth = make_energy("ogden", {"mu": [34767.7], "alpha": [2.8584]})
    h, f = predict_bench(d, truth, 0.0275, 0.0025, 1.0e6)
    return BenchData(
        d.pressure_pa,
        np.where(d.is_height, h, np.nan),
        d.standoff_m,
        np.where(d.is_force, f, np.nan),
    )


def test_noise_free_data_recover_the_constants():
    data = _synthetic()
    res = fit_bench(
        data,
        0.0275,
        0.0025,
        model="ogden",
        initial={"mu": 3.0e4, "alpha": 2.6},
        ring_c4_pa=1.0e6,
        fit_ring=False,
    )
    assert res.success
    assert res.params["mu"][0] == pytest.approx(34767.7, rel=1e-4)
    assert res.params["alpha"][0] == pytest.approx(2.8584, rel=1e-4)
    assert res.rmse_height_m < 1e-7 and res.rmse_force_n < 1e-4
    assert res.r2_height > 0.999999
    assert set(res.std_errors) == {"mu", "alpha"}


def test_too_few_rows_and_bad_model():
    nan = np.full(2, np.nan)
    data = BenchData(np.array([1e4, 2e4]), np.array([0.01, 0.02]), nan, nan)
    one = data
    with pytest.raises(ValueError, match="2 measurement rows cannot determine 3 parameters"):
        fit_bench(one, 0.0275, 0.0025, model="ogden")
    with pytest.raises(ValueError, match="unknown model 'foo'"):
        fit_bench(data, 0.0275, 0.0025, model="foo")


# ---------------------------------------------------------------------------- uniaxial tensile fits
# The real curves: unchanged ODbL extracts of the Soft Robotics Materials Database
# (tests/data/materials/README.md), read with the project's reader.

import importlib.util  # noqa: E402
from pathlib import Path  # noqa: E402

from iabcli.layout.tensile import read_tensile_csv  # noqa: E402
from iabcli.mechanics.calibration import (  # noqa: E402
    UniaxialFit,
    fit_uniaxial,
    uniaxial_nominal_stress_pa,
    uniaxial_parameter_names,
)
from iabcli.mechanics.energies import StrainEnergy  # noqa: E402

DATA = Path(__file__).parent / "data" / "materials"
DS10 = DATA / "dragon-skin-10-medium-tensile.csv"
ECO = DATA / "ecoflex-00-30-tensile.csv"


def _curve(path):
    c = read_tensile_csv(path)
    return c.stretch, c.nominal_stress_pa


def _flat(d):
    return {k: (v[0] if isinstance(v, list) else v) for k, v in d.items()}


# (file, model, max engineering strain) -> measured constants {name: (value, standard error)},
# R^2, points, valid for inflation. Measured with fit_uniaxial (scripts/fit_materials.py).
MEASURED = [
    (
        DS10,
        "ogden",
        3.0,
        {"mu": (34767.72, 528.686), "alpha": (2.8583987, 0.0125111)},
        0.997867,
        131,
        True,
    ),
    (
        DS10,
        "yeoh",
        6.0,
        {"c10": (35186.118, 378.823), "c20": (870.7466, 16.2499), "c30": (-6.947781, 0.206634)},
        0.998286,
        263,
        False,
    ),
    (
        ECO,
        "ogden",
        3.0,
        {"mu": (12277.473, 75.7530), "alpha": (2.3512710, 0.00513225)},
        0.999435,
        130,
        True,
    ),
    (
        ECO,
        "yeoh",
        6.0,
        {
            "c10": (7954.5029, 10.44213),
            "c20": (86.650796, 0.447920),
            "c30": (-0.1780470, 0.00569573),
        },
        0.999963,
        262,
        True,
    ),
]


@pytest.mark.parametrize(
    "path,model,emax,expected,r2,n,valid",
    MEASURED,
    ids=[f"{p.stem[:8]}-{m}" for p, m, *_ in MEASURED],
)
def test_real_tensile_curves_fit_with_measured_constants(path, model, emax, expected, r2, n, valid):
    lam, stress = _curve(path)
    fit = fit_uniaxial(lam, stress, model, max_stretch=1.0 + emax)
    assert isinstance(fit, UniaxialFit) and fit.converged
    assert fit.n_points == n and fit.stretch_range[1] <= 1.0 + emax
    assert fit.r2 > 0.99 and fit.r2 == pytest.approx(r2, abs=2e-6)
    got, se = _flat(fit.params), _flat(fit.std_errors)
    assert set(got) == set(expected)
    for k, (value, err) in expected.items():
        # the fit is deterministic: it must land well inside its own statistical uncertainty
        assert abs(got[k] - value) < 0.01 * err, (k, got[k], value, err)
        assert se[k] == pytest.approx(err, rel=0.01)
    assert fit.valid_for_inflation is valid
    assert (fit.energy is not None) is valid and (fit.invalid_reason is None) is valid
    # the fitted curve is the energy's uniaxial stress
    sel = lam <= 1.0 + emax
    rmse = np.sqrt(np.mean((fit.nominal_stress_pa(lam[sel]) - stress[sel]) ** 2))
    assert rmse == pytest.approx(fit.rmse_pa, rel=1e-12)


def test_dragon_skin_yeoh_to_strain_6_softens_under_inflation_full_curve_does_not():
    lam, stress = _curve(DS10)
    part = fit_uniaxial(lam, stress, "yeoh", max_stretch=7.0)
    assert not part.valid_for_inflation
    assert "equibiaxial wall tension decreases at stretch 5.42" in part.invalid_reason
    full = fit_uniaxial(lam, stress, "yeoh")
    assert full.n_points == 457 and full.r2 > 0.997 and full.valid_for_inflation
    assert full.energy.shear_modulus_pa == pytest.approx(2 * full.params["c10"])


def test_mooney_rivlin_fit_to_dragon_skin_has_negative_c01_and_is_invalid_for_inflation():
    lam, stress = _curve(DS10)
    fit = fit_uniaxial(lam, stress, "mooney-rivlin", max_stretch=4.0)
    assert fit.r2 > 0.99  # fits the curve well ...
    assert fit.params["c01"] < -50 * fit.std_errors["c01"]  # ... with C01 < 0 beyond doubt
    assert fit.params["c01"] == pytest.approx(-83281.85, abs=0.01 * fit.std_errors["c01"])
    assert fit.params["c10"] == pytest.approx(75692.03, abs=0.01 * fit.std_errors["c10"])
    assert not fit.valid_for_inflation and fit.energy is None
    assert fit.invalid_reason.startswith("mooney-rivlin C01 = -8.328e+04 Pa < 0")


def _script():
    spec = importlib.util.spec_from_file_location(
        "fit_materials", Path(__file__).parent.parent / "scripts" / "fit_materials.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bundled_library_constants_are_reproduced_by_fit_uniaxial():
    from iabcli.layout.materials import library_material

    script = _script()
    assert script.check_library(DATA) == []
    assert set(script.BUNDLED_FITS) == {"dragon-skin-10", "dragon-skin-10-ogden", "ecoflex-00-30"}
    for entry, (fname, model, emax) in script.BUNDLED_FITS.items():
        lam, stress = _curve(DATA / fname)
        fit = fit_uniaxial(lam, stress, model, max_stretch=1.0 + emax)
        lib = library_material(entry)
        assert lib.model == model
        have, se = _flat(lib.params()), _flat(fit.std_errors)
        for k, v in _flat(fit.params).items():
            # the library keeps 6 significant digits
            assert have[k] == pytest.approx(v, rel=1e-5, abs=1e-6 * abs(v) + 1e-9)
            assert abs(have[k] - v) < 0.01 * se[k]
        # the entry says which fit produced it
        assert fname in lib.source and f"<= {emax:g}" in lib.source
        assert "fit_materials.py" in lib.source


def test_uniaxial_stress_matches_closed_forms_and_the_energy_derivative():
    lam = np.linspace(0.6, 6.0, 41)
    closed = {
        ("neo-hookean", (7.2e4,)): lambda p: p[0] * (lam - lam**-2),
        ("mooney-rivlin", (3e4, 5e3)): lambda p: 2 * (lam - lam**-2) * (p[0] + p[1] / lam),
        ("yeoh", (3.6e4, 250.0, 23.0)): lambda p: (
            2
            * (lam - lam**-2)
            * (p[0] + 2 * p[1] * (lam**2 + 2 / lam - 3) + 3 * p[2] * (lam**2 + 2 / lam - 3) ** 2)
        ),
        ("ogden", (3.5e4, 1e3, 2.8, -1.5)): lambda p: sum(
            m * (lam ** (a - 1) - lam ** (-a / 2 - 1)) for m, a in ((p[0], p[2]), (p[1], p[3]))
        ),
    }
    for (model, p), ref in closed.items():
        if model == "ogden":
            e = StrainEnergy(model, ogden_mu=p[:2], ogden_alpha=p[2:])
        elif model == "neo-hookean":
            e = StrainEnergy(model, c1_terms=(p[0] / 2, 0.0, 0.0))
        elif model == "mooney-rivlin":
            e = StrainEnergy(model, c1_terms=(p[0], 0.0, 0.0), c2_terms=p[1])
        else:
            e = StrainEnergy(model, c1_terms=p)
        got = uniaxial_nominal_stress_pa(e, lam)
        np.testing.assert_allclose(got, ref(p), rtol=1e-10, atol=1e-6)
        # second method: nominal stress = d/dlam of W along the uniaxial path
        h = 1e-6
        w = lambda x, e=e: e.energy(x, x**-0.5, x**-0.5)  # noqa: E731
        np.testing.assert_allclose(got, (w(lam + h) - w(lam - h)) / (2 * h), rtol=1e-5, atol=1e-3)


SYNTH = [
    ("yeoh", 1, {"c10": 3.6e4, "c20": 250.0, "c30": 23.0}),
    ("ogden", 1, {"mu": [34767.7], "alpha": [2.8584]}),
    ("ogden", 2, {"mu": [30000.0, 150.0], "alpha": [2.0, 6.0]}),
    ("mooney-rivlin", 1, {"c10": 3.0e4, "c01": 5.0e3}),
    ("neo-hookean", 1, {"mu": 7.2e4}),
]


@pytest.mark.parametrize("model,terms,truth", SYNTH, ids=[f"{m}{t}" for m, t, _ in SYNTH])
def test_synthetic_curves_recover_known_constants(model, terms, truth):
    lam = np.linspace(1.02, 5.0, 160)
    clean = uniaxial_nominal_stress_pa(make_energy(model, truth), lam)
    exact = fit_uniaxial(lam, clean, model, terms=terms)
    for k, v in _flat(truth).items():
        assert _flat(exact.params)[k] == pytest.approx(v, rel=1e-6)
    assert exact.r2 > 1 - 1e-12 and exact.valid_for_inflation
    rng = np.random.default_rng(20261212)
    sigma = 0.01 * float(np.max(clean))
    noisy = fit_uniaxial(lam, clean + rng.normal(0.0, sigma, lam.size), model, terms=terms)
    truth_flat, se = [], []
    for k, v in truth.items():
        truth_flat += list(v) if isinstance(v, list) else [v]
        e = noisy.std_errors[k]
        se += list(e) if isinstance(e, list) else [e]
    got = [x for v in noisy.params.values() for x in (v if isinstance(v, list) else [v])]
    z = (np.array(got) - np.array(truth_flat)) / np.array(se)
    assert np.all(np.isfinite(se)) and np.all(np.abs(z) < 3.5), z
    assert noisy.rmse_pa == pytest.approx(sigma, rel=0.15)
    assert noisy.parameter_names == uniaxial_parameter_names(model, terms)
    assert noisy.covariance.shape == (len(se), len(se))


def test_standard_errors_match_the_scatter_of_repeated_fits():
    # independent check of the Jacobian standard errors: refit 60 noisy replicas
    truth = {"mu": [12277.5], "alpha": [2.3513]}
    lam = np.linspace(1.05, 4.0, 120)
    clean = uniaxial_nominal_stress_pa(make_energy("ogden", truth), lam)
    rng = np.random.default_rng(7)
    sigma = 500.0
    fits = [fit_uniaxial(lam, clean + rng.normal(0.0, sigma, lam.size), "ogden") for _ in range(60)]
    est = np.array([[f.params["mu"][0], f.params["alpha"][0]] for f in fits])
    reported = np.array([[f.std_errors["mu"][0], f.std_errors["alpha"][0]] for f in fits])
    scatter = est.std(axis=0, ddof=1)
    # 60 replicas: the sample std is within ~20 % of the true one (2 sigma of its own spread)
    np.testing.assert_allclose(scatter, reported.mean(axis=0), rtol=0.25)


def test_weights_and_max_stretch_select_the_same_points():
    lam, stress = _curve(ECO)
    a = fit_uniaxial(lam, stress, "ogden", max_stretch=4.0)
    b = fit_uniaxial(lam, stress, "ogden", weights=(lam <= 4.0).astype(float))
    c = fit_uniaxial(lam, stress, "ogden", max_stretch=4.0, weights=np.full(lam.size, 9.0))
    for f in (b, c):
        assert f.n_points == a.n_points
        assert f.params["mu"][0] == pytest.approx(a.params["mu"][0], rel=1e-7)
        assert f.params["alpha"][0] == pytest.approx(a.params["alpha"][0], rel=1e-7)
        assert f.std_errors["mu"][0] == pytest.approx(a.std_errors["mu"][0], rel=1e-5)


def test_multi_term_ogden_fits_and_unidentifiable_terms_get_infinite_errors():
    lam, stress = _curve(ECO)
    one = fit_uniaxial(lam, stress, "ogden", max_stretch=4.0)
    two = fit_uniaxial(lam, stress, "ogden", max_stretch=4.0, terms=2)
    assert two.r2 > one.r2 and two.rmse_pa < 0.8 * one.rmse_pa
    assert len(two.params["mu"]) == 2 and all(np.isfinite(two.std_errors["mu"]))
    # Ogden stability of every term: mu_p alpha_p > 0
    assert all(m * a > 0 for m, a in zip(two.params["mu"], two.params["alpha"], strict=False))
    assert two.valid_for_inflation
    # Dragon Skin up to strain 3 holds one term only: the second coincides, errors are infinite
    lam, stress = _curve(DS10)
    ds = fit_uniaxial(lam, stress, "ogden", max_stretch=4.0, terms=2)
    assert np.all(np.isinf(ds.std_errors["mu"]))
    assert ds.rmse_pa == pytest.approx(6044.0, rel=1e-3)


def test_uniaxial_fit_input_errors():
    lam = np.linspace(1.1, 3.0, 10)
    p = 1e4 * (lam - lam**-2)
    with pytest.raises(ValueError, match="unknown model 'gent'"):
        fit_uniaxial(lam, p, "gent")
    with pytest.raises(ValueError, match=r"ogden terms must be 1 to 3 \(got 4\)"):
        fit_uniaxial(lam, p, "ogden", terms=4)
    with pytest.raises(ValueError, match="terms applies to ogden only"):
        fit_uniaxial(lam, p, "yeoh", terms=2)
    with pytest.raises(ValueError, match="one length"):
        fit_uniaxial(lam, p[:-1], "yeoh")
    with pytest.raises(ValueError, match="stretch must be positive"):
        fit_uniaxial(np.r_[0.0, lam], np.r_[0.0, p], "yeoh")
    with pytest.raises(ValueError, match="must be finite"):
        fit_uniaxial(lam, np.r_[p[:-1], np.nan], "yeoh")
    with pytest.raises(ValueError, match="weights must be finite"):
        fit_uniaxial(lam, p, "yeoh", weights=-np.ones(10))
    with pytest.raises(
        ValueError,
        match=r"2 points up to stretch 1.4 cannot determine 3 "
        r"constants of yeoh \(expected at least 4\)",
    ):
        fit_uniaxial(lam, p, "yeoh", max_stretch=1.4)
