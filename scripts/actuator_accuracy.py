"""Accuracy of the tabulated membrane actuator against the full ClampedMembrane solution.

For each bundled IAB type (mechanisms/*.yaml ``iab_types``: radius, thickness, ring_c4) and each
Dragon Skin 10 set (the default measured-curve fit and the former SOROTOKI set; Ecoflex 00-30 discs
with rings cannot be tabulated to 16 psi and are reported as such), build the table (timed,
no disk cache) and compare force, stiffness ``-dF/ds``, gain ``dF/dP`` and patch radius with
:class:`MembraneActuator` on a (pressure x standoff-ratio) sample covering the whole documented
domain, from the deepest tabulated indentation ``u_min`` to 0.1 % before first touch.

Errors are relative to the full solution's value, except where it is small: force and patch
radius near first touch are reported relative to their value at ``u = 0.97`` of the same
pressure (``F -> 0`` at touch), and stiffness relative to at least a tenth of the pressure's
largest stiffness (it vanishes where the force peaks, at the deep end). Run: ``python scripts/actuator_accuracy.py [MATERIAL ...]``.
"""

from __future__ import annotations

import sys
import time
import warnings

import numpy as np

from iabcli.layout.materials import material_energy
from iabcli.mechanics.actuator import (
    ActuatorDomainError,
    MembraneActuator,
    TabulatedActuator,
)
from iabcli.units import PSI_PA as PSI

warnings.filterwarnings("ignore", category=RuntimeWarning)

#: (radius m, thickness m, ring C4 Pa) of the bundled IAB types
IAB_TYPES = ((0.0275, 0.0025, 1.0e6), (0.030, 0.0025, 1.0e6))
MATERIALS = ("dragon-skin-10", "dragon-skin-10-sorotoki", "ecoflex-00-30")
P_PSI = np.array([0.5, 2.2, 6.0, 15.0, 16.0])
#: standoff ratio offsets above u_min (deep end) and fixed ratios up to just before touch
U_REL = np.array([0.0, 0.003, 0.01, 0.03])
U_ABS = np.array([0.05, 0.1, 0.3, 0.6, 0.9, 0.97, 0.99])
FLOOR_U = 0.97


def measure(energy, a, t, c4):
    t0 = time.perf_counter()
    table = TabulatedActuator.build(energy, a, t, c4)
    t_build = time.perf_counter() - t0
    full = MembraneActuator(energy, a, t, c4)
    pp = P_PSI * PSI
    u = np.concatenate([table.u_min + U_REL, U_ABS])
    u = np.sort(u[u > table.u_min * (1 - 1e-12)])
    # the table's own u_min is honoured exactly: the deepest sample sits just inside it
    u[0] = table.u_min * (1 + 1e-9)
    p = np.repeat(pp[:, None], u.size, axis=1)
    h = table.apex_height_m(pp)[:, None]
    s = u[None, :] * h
    # one batch of full solves: the points and their central-difference neighbours (relative
    # steps 1e-4, as MembraneActuator.force_gain_n_per_pa / normal_stiffness_n_per_m)
    dp, ds = 1e-4 * p, 1e-4 * s
    ref = full.solve(np.stack([p, p + dp, p - dp, p, p]), np.stack([s, s, s, s + ds, s - ds]))
    fb, crad = ref.normal_force_n, ref.contact_radius_m[0]
    f_ref, g_ref, k_ref = fb[0], (fb[1] - fb[2]) / (2 * dp), -(fb[3] - fb[4]) / (2 * ds)
    f_tab = table.normal_force_n(p, s)
    k_tab = table.normal_stiffness_n_per_m(p, s)
    g_tab = table.force_gain_n_per_pa(p, s)
    c_tab = table.contact_radius_m(p, s)
    jf = int(np.argmin(np.abs(u - FLOOR_U)))
    f_floor = np.maximum(np.abs(f_ref), np.abs(f_ref[:, jf : jf + 1]))
    c_floor = np.maximum(crad, crad[:, jf : jf + 1])
    # the stiffness vanishes where a row's force peaks (the deep end of the domain)
    k_floor = np.maximum(np.abs(k_ref), 0.1 * np.max(np.abs(k_ref), axis=1, keepdims=True))
    err = {
        "force": np.abs(f_tab - f_ref) / f_floor,
        "stiffness": np.abs(k_tab - k_ref) / k_floor,
        "gain": np.abs(g_tab - g_ref) / np.abs(g_ref),
        "patch": np.abs(c_tab - crad) / c_floor,
    }
    return table, t_build, u, err


def main() -> int:
    print(
        "max relative error of the tabulated actuator vs the full solution over "
        f"P = {', '.join(f'{v:g}' for v in P_PSI)} psi and u = s/h from u_min to 0.99"
    )
    print(
        f"{'material':26s} {'a mm':>5s} {'u_min':>6s} {'build s':>7s} {'force':>8s} "
        f"{'stiff.':>8s} {'gain':>8s} {'patch':>8s}  worst stiffness at"
    )
    for name in sys.argv[1:] or MATERIALS:
        energy = material_energy(name)
        for a, t, c4 in IAB_TYPES:
            try:
                table, tb, u, err = measure(energy, a, t, c4)
            except ActuatorDomainError as exc:
                print(f"{name:26s} {a * 1e3:5.1f}  not tabulated: {str(exc)[:70]}")
                continue
            e = {k: float(np.max(v)) for k, v in err.items()}
            i, j = np.unravel_index(np.argmax(err["stiffness"]), err["stiffness"].shape)
            print(
                f"{name:26s} {a * 1e3:5.1f} {table.u_min:6.4f} {tb:7.2f} {e['force']:8.2e} "
                f"{e['stiffness']:8.2e} {e['gain']:8.2e} {e['patch']:8.2e}  "
                f"{P_PSI[i]:g} psi, u={u[j]:.4f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
