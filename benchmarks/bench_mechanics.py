"""Benchmark of the mechanics hot paths against straightforward scalar loops (same run).

1. 100,000 sphere pressure -> inner-stretch inversions (paper's IAB shell, Dragon Skin 10):
   vectorised Newton on the Gauss-Legendre integral vs a per-item loop of ``brentq`` on the
   adaptive ``quad`` integral.
2. 100,000 tabulated actuator force evaluations at random (P, s): one vectorised call vs a
   per-item loop over the same table.
3. The actuator table of the paper's IAB: loaded from the on-disk cache (a fresh temporary
   store, :mod:`iabcli.cache`) vs solved, with the largest difference of the
   two tables' forces (0 expected: the cache is exact).

Each baseline is timed on a subsample and extrapolated per item. Run:
``python benchmarks/bench_mechanics.py``.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy import optimize

from iabcli.layout.materials import material_energy
from iabcli.mechanics.actuator import DEFAULT_RING_C4_PA, tabulated_actuator
from iabcli.mechanics.sphere import SphereShell, sphere_pressure_quad
from iabcli.units import PSI_PA as PSI

warnings.filterwarnings("ignore", category=RuntimeWarning)
N = 100_000


def bench_sphere(rng):
    e = material_energy("dragon-skin-10")
    shell = SphereShell(e, 0.0275, 0.030)
    p_lim = shell.limit_point.pressure_pa
    p = rng.uniform(0.01, 0.99, N) * p_lim
    shell.inner_stretch(p[:10])  # warm the cached scan
    t0 = time.perf_counter()
    lam = shell.inner_stretch(p)
    t_vec = time.perf_counter() - t0
    sub = p[:200]
    t0 = time.perf_counter()
    ref = np.array(
        [
            optimize.brentq(
                lambda v, q=q: sphere_pressure_quad(e, 0.0275, 0.03, v) - q,
                1.0,
                shell.limit_point.stretch,
                xtol=1e-14,
                rtol=1e-13,
            )
            for q in sub
        ]
    )
    t_loop = (time.perf_counter() - t0) / sub.size * N
    err = float(np.max(np.abs(lam[: sub.size] - ref) / ref))
    return t_vec, t_loop, err


def bench_actuator(rng):
    e = material_energy("dragon-skin-10")
    t0 = time.perf_counter()
    table = tabulated_actuator(e, 0.0275, 0.0025, DEFAULT_RING_C4_PA)
    t_build = time.perf_counter() - t0
    p = rng.uniform(3.0, 15.0, N) * PSI
    h = table.apex_height_m(p)
    s = rng.uniform(0.1, 1.1, N) * h
    s = np.maximum(s, 1.001 * table.u_min * h)
    t0 = time.perf_counter()
    f = table.normal_force_n(p, s)
    t_vec = time.perf_counter() - t0
    m = 2000
    t0 = time.perf_counter()
    ref = np.array([float(table.normal_force_n(p[i], s[i])) for i in range(m)])
    t_loop = (time.perf_counter() - t0) / m * N
    err = float(np.max(np.abs(f[:m] - ref)))
    return t_build, t_vec, t_loop, err, float(np.mean(f > 0))


def bench_table_cache(rng):
    import tempfile

    from iabcli.cache import DiskTableStore
    from iabcli.mechanics.actuator import TabulatedActuator

    e = material_energy("dragon-skin-10")
    with tempfile.TemporaryDirectory() as tmp:
        store = DiskTableStore(tmp)
        t0 = time.perf_counter()
        solved = TabulatedActuator.build(e, 0.0275, 0.0025, DEFAULT_RING_C4_PA, store=store)
        t_solve = time.perf_counter() - t0
        t0 = time.perf_counter()
        loaded = TabulatedActuator.build(e, 0.0275, 0.0025, DEFAULT_RING_C4_PA, store=store)
        t_load = time.perf_counter() - t0
    p = rng.uniform(3.0, 15.0, 10_000) * PSI
    s = rng.uniform(0.5, 1.1, p.size) * solved.apex_height_m(p)
    diff = float(np.max(np.abs(solved.normal_force_n(p, s) - loaded.normal_force_n(p, s))))
    return t_solve, t_load, diff


def main() -> None:
    rng = np.random.default_rng(12345)
    t_vec, t_loop, err = bench_sphere(rng)
    print(
        f"sphere P->stretch, {N} inversions: vectorised {t_vec:.3f} s, scalar brentq+quad loop "
        f"{t_loop:.1f} s (extrapolated from 200), ratio {t_loop / t_vec:.0f}x, "
        f"max rel. difference {err:.1e}"
    )
    t_build, t_vec, t_loop, err, frac = bench_actuator(rng)
    print(
        f"tabulated actuator, {N} force evaluations ({100 * frac:.0f}% in contact): vectorised "
        f"{t_vec:.3f} s, scalar loop {t_loop:.1f} s (extrapolated from 2000), ratio "
        f"{t_loop / t_vec:.0f}x, max difference {err:.1e} N; table built in {t_build:.1f} s"
    )
    t_solve, t_load, diff = bench_table_cache(rng)
    print(
        f"actuator table: loaded from the disk cache in {t_load:.3f} s, solved in {t_solve:.2f} s, "
        f"ratio {t_solve / t_load:.0f}x, max force difference {diff:.1e} N"
    )


if __name__ == "__main__":
    main()
