"""The pneumatic chain's line model against the distributed line's analytic frequency response,
and the trapped-gas stiffness against the polytropic gas law."""

from __future__ import annotations

import numpy as np
import pytest

from iabcli.control.pneumatics import (
    ATMOSPHERE_PA,
    PneumaticLine,
    PneumaticParameters,
    ladder_response,
    line_response,
    trapped_gas_stiffness_n_per_m,
)

P_ABS = ATMOSPHERE_PA + 60e3
#: a bundled dome's gas: 22.6 cm³, adiabatic
C_B = 22.6e-6 / (1.4 * P_ABS)


def _error(segments, resistance="nichols", length=5.0):
    par = PneumaticParameters(segments=segments, resistance=resistance, line_length_m=length)
    line = PneumaticLine(par, P_ABS, C_B)
    f1 = line.first_resonance_rad_s() / (2 * np.pi)
    f = np.linspace(0.05, 1.5 * f1, 400)
    exact = line_response(f, par, P_ABS, C_B, "linear")
    return np.max(np.abs(ladder_response(f, line) - exact) / np.abs(exact)), line, f, par


@pytest.mark.parametrize("resistance", ["nichols", "steady"])
def test_ladder_converges_to_the_distributed_line_at_second_order(resistance):
    """The π-section ladder's P_bladder/p_r against cosh/sinh of the same R', L', C' line, up
    to 1.5 times the first resonance: a few per cent at 4 sections, 4 times less per doubling."""
    e4 = _error(4, resistance)[0]
    e8 = _error(8, resistance)[0]
    e16 = _error(16, resistance)[0]
    assert e4 < 0.05
    assert 3.0 < e4 / e8 < 5.0 and 3.0 < e8 / e16 < 5.0


def test_ladder_matches_the_dissipative_nichols_line_near_its_resonance():
    """With R', L', C' taken from Nichols' Z and Y at the resonance, the lumped line peaks where
    the dissipative line does (within 2 %), as high within 20 %, and passes DC exactly."""
    _, line, f, par = _error(8)
    nich = line_response(f, par, P_ABS, C_B, "nichols")
    lad = ladder_response(f, line)
    assert f[np.argmax(np.abs(lad))] == pytest.approx(f[np.argmax(np.abs(nich))], rel=0.02)
    assert np.abs(lad).max() == pytest.approx(np.abs(nich).max(), rel=0.2)
    assert abs(ladder_response([1e-4], line)[0]) == pytest.approx(1.0, abs=1e-6)


def test_first_resonance_solves_the_lossless_line_equation():
    """x tan x = C_line/C_b with x = ωℓ/c; a short line tends to the Helmholtz resonator
    ω² = 1/(L'ℓ C_b)."""
    par = PneumaticParameters(resistance="steady", line_length_m=0.05)
    line = PneumaticLine(par, P_ABS, C_B)
    helmholtz = 1.0 / np.sqrt(line.l_per_m * 0.05 * C_B)
    assert line.first_resonance_rad_s() == pytest.approx(helmholtz, rel=0.01)


def test_sound_travel_time_of_the_default_line():
    """5 m at the speed of sound: about 15 ms (docs/references.md)."""
    line = PneumaticLine(PneumaticParameters(resistance="steady"), P_ABS, C_B)
    assert 5.0 / line.sound_speed_m_s == pytest.approx(5.0 / 343.0, rel=0.03)


def test_trapped_gas_stiffness_is_the_polytropic_piston_law():
    """A piston of area A on a closed gas volume V: F = A P, P V^n = const; its stiffness by
    central differences of that law is n P_abs A² / V."""
    area, vol, n = 2.3e-3, 22.6e-6, 1.4
    p_of = lambda ds: P_ABS * (vol / (vol - area * ds)) ** n  # noqa: E731
    ds = 1e-7
    k_fd = area * (p_of(ds) - p_of(-ds)) / (2 * ds)
    assert trapped_gas_stiffness_n_per_m(area, vol, 0.0, P_ABS, n) == pytest.approx(k_fd, rel=1e-6)
    # a compliant wall (∂V/∂P > 0) softens it: the gas's and the wall's compliances add
    soft = trapped_gas_stiffness_n_per_m(area, vol, vol / (n * P_ABS), P_ABS, n)
    assert soft == pytest.approx(0.5 * k_fd, rel=1e-6)


def test_series_tissue_solves_the_implicit_contact_and_softens_it_in_series():
    """F = F_dome(P, s + F/k): the solved force satisfies it, and the tissue-compliant contact's
    stiffness and force gain (central differences) are the series values k_n k/(k_n + k) and
    (∂F/∂P) k/(k_n + k)."""
    from iabcli.control.pneumatics import TissueCompliantActuator
    from iabcli.grasp.actuators import AnalyticDomeActuator

    dome = AnalyticDomeActuator()
    k = 8e3
    act = TissueCompliantActuator(dome, k)
    p, s = np.array([60e3]), np.array([0.012])
    f = act.normal_force_n(p, s)
    assert f[0] > 0
    assert f == pytest.approx(dome.normal_force_n(p, s + f / k), rel=1e-9)
    ds, dp = 1e-7, 1.0
    k_fd = -(act.normal_force_n(p, s + ds) - act.normal_force_n(p, s - ds)) / (2 * ds)
    g_fd = (act.normal_force_n(p + dp, s) - act.normal_force_n(p - dp, s)) / (2 * dp)
    kn = dome.normal_stiffness_n_per_m(p, s + f / k)
    assert act.normal_stiffness_n_per_m(p, s) == pytest.approx(kn * k / (kn + k), rel=1e-6)
    assert act.normal_stiffness_n_per_m(p, s) == pytest.approx(k_fd, rel=1e-4)
    assert act.force_gain_n_per_pa(p, s) == pytest.approx(g_fd, rel=1e-4)


def test_series_tissue_combined_evaluation_is_its_three_methods_bit_for_bit():
    from iabcli.control.pneumatics import TissueCompliantActuator
    from iabcli.grasp.actuators import AnalyticDomeActuator

    act = TissueCompliantActuator(AnalyticDomeActuator(), 8e3)
    p, s = np.array([30e3, 60e3, 90e3]), np.array([0.012, 0.016, 0.03])
    f, k, g = act.force_stiffness_gain(p, s)
    for got, want in (
        (f, act.normal_force_n(p, s)),
        (k, act.normal_stiffness_n_per_m(p, s)),
        (g, act.force_gain_n_per_pa(p, s)),
    ):
        assert got.shape == want.shape and got.tobytes() == want.tobytes()
