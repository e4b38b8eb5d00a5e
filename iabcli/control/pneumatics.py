"""The pneumatic chain of one valve channel: regulator, tubing, bladder gas (docs/pneumatics.md).

Per channel, from the valve to the dome:

* **Regulator**: its output pressure ``p_r`` follows the command (clamped to
  ``[0, supply]``) as a first-order lag ``τ`` (the layout's ``pressure.time_constant``), its rate
  limited by the flow it can deliver: ``|ṗ_r| ≤ n P_atm Q_max / V_down`` (``Q_max`` the
  regulator's standard volume flow, ``V_down`` the gas volume it fills: line plus bladder).
* **Tubing** of length ``ℓ`` and bore ``d``: a lumped approximation (``N`` series R–L sections,
  each followed by a shunt capacitance) of the distributed line with per-length resistance
  ``R'``, inertance ``L' = ρ/A`` and capacitance ``C' = A/(n P_abs)``. ``R'`` is the laminar
  line's resistance at its first resonance (the real part of Nichols' viscous impedance there),
  so the lumped line has the damping of the dissipative line where it matters; with
  ``resistance="steady"`` it is Poiseuille's ``8μ/(π r⁴)``. The N-section ladder converges to the
  distributed line ``[P_in; Q_in] = [[cosh Γℓ, Z_c sinh Γℓ], [sinh Γℓ / Z_c, cosh Γℓ]] [P; Q]``
  with ``Γ = √(Z Y)``, ``Z_c = √(Z/Y)`` (Brown 1962; Nichols 1962), which
  :func:`line_response` evaluates analytically (tests compare them).
* **Bladder gas**: a polytropic gas volume ``V`` (from the membrane model) whose pressure also
  changes with the dome's own volume: ``C_b Ṗ = Q_in − A ṡ`` with
  ``C_b = V/(n P_abs) + ∂V/∂P`` and ``A = ∂V/∂s`` (= the force gain ``∂F/∂P`` by Maxwell's
  reciprocity of the membrane's energy). A closed valve therefore adds the trapped-gas
  stiffness ``A² / C_b`` (= ``n P_abs A² / V`` for a rigid-walled volume) to the contact.

SI units; pressures are gauge unless named ``_abs``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "AIR_DENSITY_KG_M3",
    "ATMOSPHERE_PA",
    "PneumaticLine",
    "PneumaticParameters",
    "TissueCompliantActuator",
    "ladder_response",
    "line_response",
    "trapped_gas_stiffness_n_per_m",
]

#: Standard atmosphere [Pa].
ATMOSPHERE_PA = 101_325.0
#: Air at 20 °C: specific gas constant [J/(kg K)], dynamic viscosity [Pa s], Prandtl number,
#: ratio of specific heats (handbook values).
AIR_GAS_CONSTANT = 287.05
AIR_VISCOSITY_PA_S = 1.81e-5
AIR_PRANDTL = 0.71
AIR_GAMMA = 1.4
ROOM_TEMPERATURE_K = 293.15
#: Density of air at 1 atm, 20 °C [kg/m³].
AIR_DENSITY_KG_M3 = ATMOSPHERE_PA / (AIR_GAS_CONSTANT * ROOM_TEMPERATURE_K)


@dataclass(frozen=True)
class PneumaticParameters:
    """The ``pneumatics:`` block of a layout (defaults: docs/pneumatics.md, with sources).

    Attributes
    ----------
    line_length_m : tubing length valve → dome [m] (default 5 m: valves outside an MR-linac bore)
    line_bore_m : inner diameter [m] (default 4 mm)
    supply_pa : regulator supply, gauge [Pa] (default 200 kPa)
    regulator_flow_m3_s : regulator's largest standard (ANR) volume flow [m³/s] (20 L/min)
    polytropic_index : n of the gas in line and bladder (1.4: adiabatic)
    gas_stiffness : the bladder's gas volume follows the dome's motion (False: the pressure is
        imposed, the plant of a stiff pressure source)
    segments : lumped sections of the line model
    resistance : "nichols" (resistance of the dissipative line at its first resonance) or
        "steady" (Poiseuille)
    tissue_stiffness_n_per_m : scalp tissue in series with every contact [N/m] (None: rigid)
    """

    line_length_m: float = 5.0
    line_bore_m: float = 4e-3
    supply_pa: float = 200e3
    regulator_flow_m3_s: float = 20e-3 / 60.0
    polytropic_index: float = AIR_GAMMA
    gas_stiffness: bool = True
    segments: int = 4
    resistance: str = "nichols"
    tissue_stiffness_n_per_m: float | None = None

    @classmethod
    def first_order(cls) -> PneumaticParameters:
        """No line and no gas dynamics: the plant of a first-order valve lag alone."""
        return cls(line_length_m=0.0, gas_stiffness=False, regulator_flow_m3_s=np.inf)


def _bessel_ratio(x):
    """``2 J1(x) / (x J0(x))`` for complex x (→ 1 as x → 0)."""
    from scipy.special import jv

    x = np.asarray(x, dtype=complex)
    small = np.abs(x) < 1e-6
    xs = np.where(small, 1.0, x)
    return np.where(small, 1.0 + 0j, 2.0 * jv(1, xs) / (xs * jv(0, xs)))


def _series_impedance(omega, radius_m, density, model: str, r_per_m: float | None = None):
    """Per-length series impedance Z(jω) of the line [Pa s/m⁴] (volume flow)."""
    area = np.pi * radius_m**2
    s = 1j * np.asarray(omega, float)
    if model == "nichols":
        nu = AIR_VISCOSITY_PA_S / density
        kappa = radius_m * np.sqrt(-s / nu + 0j)  # i^{3/2} r √(ω/ν)
        return density * s / area / (1.0 - _bessel_ratio(kappa))
    r = 8.0 * AIR_VISCOSITY_PA_S / (np.pi * radius_m**4) if r_per_m is None else r_per_m
    return r + density * s / area


def _shunt_admittance(omega, radius_m, p_abs, density, n, model: str):
    """Per-length shunt admittance Y(jω) of the line [m⁴/(Pa s)]."""
    area = np.pi * radius_m**2
    s = 1j * np.asarray(omega, float)
    if model == "nichols":
        nu = AIR_VISCOSITY_PA_S / density
        kappa = radius_m * np.sqrt(-s * AIR_PRANDTL / nu + 0j)
        return area * s / (AIR_GAMMA * p_abs) * (1.0 + (AIR_GAMMA - 1.0) * _bessel_ratio(kappa))
    return area * s / (n * p_abs)


def line_response(
    frequency_hz,
    params: PneumaticParameters,
    p_abs_pa: float,
    terminal_compliance_m3_pa: float,
    model: str = "linear",
):
    """Analytic ``P_out/P_in`` of a distributed line closed by a compliance (complex, (F,)).

    Parameters
    ----------
    frequency_hz : (F,) frequencies [Hz] (> 0)
    params : PneumaticParameters (length, bore, n)
    p_abs_pa : mean absolute pressure [Pa]
    terminal_compliance_m3_pa : the dome's gas compliance ``C_b`` [m³/Pa]
    model : "linear" (constant per-length R', L', C' — the limit the lumped ladder converges to,
        with ``R'`` as :class:`PneumaticLine` chooses it) or "nichols" (frequency-dependent
        viscous and thermal losses)

    Notes
    -----
    ``P_out/P_in = 1 / (cosh Γℓ + Z_c sinh(Γℓ) jω C_b)``, ``Γ = √(ZY)``, ``Z_c = √(Z/Y)``.
    """
    omega = 2 * np.pi * np.asarray(frequency_hz, float)
    line = PneumaticLine(params, p_abs_pa, terminal_compliance_m3_pa)
    r = line.radius_m
    if model == "nichols":
        z = _series_impedance(omega, r, line.density, "nichols")
        y = _shunt_admittance(omega, r, p_abs_pa, line.density, params.polytropic_index, "nichols")
    else:
        z = line.r_per_m + 1j * omega * line.l_per_m
        y = 1j * omega * line.c_per_m
    gl = np.sqrt(z * y) * params.line_length_m
    zc = np.sqrt(z / y)
    return 1.0 / (np.cosh(gl) + zc * np.sinh(gl) * 1j * omega * terminal_compliance_m3_pa)


class PneumaticLine:
    """The lumped line of one channel, closed by the bladder (module docs).

    States ``(q_1 … q_N, p_1 … p_N)``: section volume flows [m³/s] and node gauge pressures [Pa];
    ``p_N`` is the bladder's pressure. Inputs: the regulator pressure ``p_r`` and the dome's
    volume rate ``A ṡ``.

    Parameters
    ----------
    params : PneumaticParameters
    p_abs_pa : mean absolute pressure of the linearisation [Pa]
    bladder_compliance_m3_pa : ``C_b`` [m³/Pa]
    """

    def __init__(self, params: PneumaticParameters, p_abs_pa: float, bladder_compliance_m3_pa):
        self.params = params
        self.radius_m = 0.5 * params.line_bore_m
        self.area_m2 = np.pi * self.radius_m**2
        self.density = p_abs_pa / (AIR_GAS_CONSTANT * ROOM_TEMPERATURE_K)
        self.p_abs = float(p_abs_pa)
        n = params.polytropic_index
        self.sound_speed_m_s = float(np.sqrt(n * p_abs_pa / self.density))
        self.l_per_m = self.density / self.area_m2
        self.c_per_m = self.area_m2 / (n * p_abs_pa)
        self.bladder_compliance = float(bladder_compliance_m3_pa)
        steady = 8.0 * AIR_VISCOSITY_PA_S / (np.pi * self.radius_m**4)
        self.r_per_m = float(steady)
        if params.resistance == "nichols" and params.line_length_m > 0:
            # the dissipative line's Z and Y at the first resonance of the line + bladder:
            # R' = Re Z, L' = Im Z / ω, C' = Im Y / ω (viscous and thermal effects there)
            for _ in range(3):  # the resonance moves with L' and C'
                w1 = self.first_resonance_rad_s()
                z1 = _series_impedance(w1, self.radius_m, self.density, "nichols")
                y1 = _shunt_admittance(w1, self.radius_m, p_abs_pa, self.density, n, "nichols")
                self.r_per_m = float(max(np.real(z1), steady))
                self.l_per_m = float(np.imag(z1) / w1)
                self.c_per_m = float(np.imag(y1) / w1)
                self.sound_speed_m_s = float(1.0 / np.sqrt(self.l_per_m * self.c_per_m))

    def first_resonance_rad_s(self) -> float:
        """Lowest resonance of the lossless line closed by ``C_b``: ``ωℓ/c · tan(ωℓ/c) = C_l/C_b``."""
        from scipy.optimize import brentq

        ell = self.params.line_length_m
        ratio = self.c_per_m * ell / max(self.bladder_compliance, 1e-300)
        x = brentq(lambda x: x * np.tan(x) - ratio, 1e-9, np.pi / 2 - 1e-9)
        return float(x * self.sound_speed_m_s / ell)

    def state_space(self):
        """``(A, B)`` of ``ẋ = A x + B (p_r, A ṡ)`` for the N-section ladder (module docs)."""
        nseg = self.params.segments
        # π sections: each section's capacitance is split half to each end; the inlet half sits
        # on the regulator (a pressure source) and drops out
        dx = self.params.line_length_m / nseg
        r, ind, cap = self.r_per_m * dx, self.l_per_m * dx, self.c_per_m * dx
        a = np.zeros((2 * nseg, 2 * nseg))
        b = np.zeros((2 * nseg, 2))
        for j in range(nseg):
            qj, pj = j, nseg + j
            # L q̇_j = p_{j-1} − p_j − R q_j   (p_0 = p_r)
            a[qj, qj] = -r / ind
            a[qj, pj] = -1.0 / ind
            if j == 0:
                b[qj, 0] = 1.0 / ind
            else:
                a[qj, nseg + j - 1] = 1.0 / ind
            # C_j ṗ_j = q_j − q_{j+1}   (the last node also holds the bladder, which the dome
            # empties at the rate A ṡ)
            cj = cap if j + 1 < nseg else 0.5 * cap + self.bladder_compliance
            a[pj, qj] = 1.0 / cj
            if j + 1 < nseg:
                a[pj, j + 1] = -1.0 / cj
            else:
                b[pj, 1] = -1.0 / cj
        return a, b


def ladder_response(frequency_hz, line: PneumaticLine):
    """``P_bladder/p_r`` of the lumped ladder (complex, (F,)) from its state space."""
    a, b = line.state_space()
    nseg = line.params.segments
    out = []
    for f in np.atleast_1d(np.asarray(frequency_hz, float)):
        x = np.linalg.solve(2j * np.pi * f * np.eye(a.shape[0]) - a, b[:, 0])
        out.append(x[2 * nseg - 1])
    return np.array(out)


def trapped_gas_stiffness_n_per_m(
    gain_m2, volume_m3, dvdp_m3_pa, p_abs_pa, polytropic_index: float = AIR_GAMMA
):
    """Contact stiffness a closed valve adds: ``A² / (V/(n P_abs) + ∂V/∂P)`` [N/m] (broadcasts).

    ``A`` is the dome's force gain ``∂F/∂P`` [m²] (= ``∂V/∂s``), ``V`` its gas volume; with a
    rigid-walled volume (``∂V/∂P = 0``) this is ``n P_abs A² / V``.
    """
    c_b = np.asarray(volume_m3, float) / (polytropic_index * np.asarray(p_abs_pa, float))
    return np.asarray(gain_m2, float) ** 2 / (c_b + np.asarray(dvdp_m3_pa, float))


@dataclass(frozen=True)
class TissueCompliantActuator:
    """An actuator model pressing through scalp tissue of stiffness ``k`` in series.

    The tissue compresses by ``δ = F/k``, so the dome meets the skin at the standoff ``s + δ``
    and ``F = F_dome(P, s + F/k)``, solved by Newton's method (``∂F_dome/∂s = −k_n``). Its
    stiffness is the series ``k_n k/(k_n + k)`` and its force gain ``(∂F/∂P) k/(k_n + k)``.

    Attributes
    ----------
    base : the dome's actuator model
    tissue_stiffness_n_per_m : k [N/m]
    """

    base: object
    tissue_stiffness_n_per_m: float

    def _solve(self, pressure_pa, standoff_m):
        p = np.asarray(pressure_pa, float)
        s = np.asarray(standoff_m, float)
        k = self.tissue_stiffness_n_per_m
        base = self.base
        f = np.asarray(base.normal_force_n(p, s), float)
        for _ in range(8):
            s_dome = s + np.maximum(f, 0.0) / k
            g = f - np.asarray(base.normal_force_n(p, s_dome), float)
            kn = np.asarray(base.normal_stiffness_n_per_m(p, s_dome), float)
            f = f - g / (1.0 + kn / k)
            if np.all(np.abs(g) <= 1e-10 * np.maximum(np.abs(f), 1.0)):
                break
        s_dome = s + np.maximum(f, 0.0) / k
        return np.maximum(f, 0.0), s_dome

    def normal_force_n(self, pressure_pa, standoff_m):
        return self._solve(pressure_pa, standoff_m)[0]

    def _in_series(self, x, kn):
        """``x k/(k_n + k)``: the dome's stiffness or gain ``x`` through the tissue in series."""
        k = self.tissue_stiffness_n_per_m
        return x * k / (kn + k)

    def normal_stiffness_n_per_m(self, pressure_pa, standoff_m):
        _, s_dome = self._solve(pressure_pa, standoff_m)
        kn = np.asarray(self.base.normal_stiffness_n_per_m(pressure_pa, s_dome), float)
        return self._in_series(kn, kn)

    def force_gain_n_per_pa(self, pressure_pa, standoff_m):
        _, s_dome = self._solve(pressure_pa, standoff_m)
        kn = np.asarray(self.base.normal_stiffness_n_per_m(pressure_pa, s_dome), float)
        g = np.asarray(self.base.force_gain_n_per_pa(pressure_pa, s_dome), float)
        return self._in_series(g, kn)

    def force_stiffness_gain(self, pressure_pa, standoff_m):
        """The three methods' values from one series solve (and the base model's combined
        evaluation at the dome's standoff)."""
        from ..grasp.actuators import force_stiffness_gain

        f, s_dome = self._solve(pressure_pa, standoff_m)
        _f_dome, kn, g = force_stiffness_gain(self.base, pressure_pa, s_dome)
        kn, g = np.asarray(kn, float), np.asarray(g, float)
        return f, self._in_series(kn, kn), self._in_series(g, kn)

    def contact_radius_m(self, pressure_pa, standoff_m):
        _, s_dome = self._solve(pressure_pa, standoff_m)
        return self.base.contact_radius_m(pressure_pa, s_dome)
