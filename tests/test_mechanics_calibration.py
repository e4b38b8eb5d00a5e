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
    d = BenchData(np.concatenate([p_h, p_f]),
                  np.concatenate([np.zeros(n_h), np.full(n_f, np.nan)]),
                  np.concatenate([np.full(n_h, np.nan), np.full(n_f, 0.012)]),
                  np.concatenate([np.full(n_h, np.nan), np.zeros(n_f)]))
    truth = make_energy("ogden", {"mu": [34767.7], "alpha": [2.8584]})
    h, f = predict_bench(d, truth, 0.0275, 0.0025, 1.0e6)
    return BenchData(d.pressure_pa, np.where(d.is_height, h, np.nan), d.standoff_m,
                     np.where(d.is_force, f, np.nan))


def test_noise_free_data_recover_the_constants():
    data = _synthetic()
    res = fit_bench(data, 0.0275, 0.0025, model="ogden", initial={"mu": 3.0e4, "alpha": 2.6},
                    ring_c4_pa=1.0e6, fit_ring=False)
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
