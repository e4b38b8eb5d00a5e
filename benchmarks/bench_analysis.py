"""Benchmark the grasp analysis.

1. The full analysis (:func:`iabcli.grasp.analyze_contacts`) of one 8-IAB paper-like layout,
   and the closure, wrench-capacity and gravity-hold SOCPs re-solved from one built problem:
   the direct Clarabel program (what the library runs) against the same problem stated in
   cvxpy (Parameters, DPP), CPU time in the same process, results compared bit for bit.
2. Batched manipulability of 10,000 random 8-IAB layouts (G, K, S, M, ellipsoids, kinematic
   measures in one numpy call per stage) against a per-layout Python loop over the same
   functions, in the same run; the results are compared and the speed-up printed.

Run:  python benchmarks/bench_analysis.py [--layouts N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from iabcli.grasp import analyze_contacts
from iabcli.grasp.actuators import AnalyticDomeActuator
from iabcli.grasp.closure import ClosureProblem
from iabcli.grasp.linear_model import contact_stiffness, manipulation_map_from_gains
from iabcli.grasp.manipulability import kinematic_manipulability, manipulability
from iabcli.grasp.matrix import characteristic_length_m, grasp_matrix, plucker_lines

PSI = 6894.757
SEMI_AXES = np.array([0.075, 0.10, 0.09])
PAPER_LIKE = np.array(
    [
        [0.35, 0.25, -0.90],
        [-0.35, 0.25, -0.90],
        [0.55, -0.60, -0.55],
        [-0.55, -0.60, -0.55],
        [0.30, 0.55, 0.78],
        [-0.30, 0.55, 0.78],
        [0.80, -0.45, 0.40],
        [-0.80, -0.45, 0.40],
    ]
)


def ellipsoid_contacts(directions):
    """Points and inward-normal frames on the ellipsoid head, batched (..., n, 3)."""
    d = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    pts = d / np.sqrt(np.sum((d / SEMI_AXES) ** 2, axis=-1, keepdims=True))
    nrm = -pts / SEMI_AXES**2
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    helper = np.where(np.abs(nrm[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = np.cross(helper, nrm)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    return pts, np.stack([x, np.cross(nrm, x), nrm], axis=-1)


def batched(pts, frames, kn, gain, rad, scale):
    g = grasp_matrix(pts, frames, "soft-finger")
    length = characteristic_length_m(pts)
    m = manipulation_map_from_gains(
        g, contact_stiffness(kn, rad, "soft-finger"), gain, "soft-finger", length
    )
    man = manipulability(m, scale, length)
    kin = kinematic_manipulability(plucker_lines(pts, frames[..., 2]), length)
    return man, kin


def actuator(kind: str):
    """The tabulated membrane actuator (Dragon Skin 10, 2.75 cm disc) or the analytic stand-in.

    Returns (actuator, standoff_m, pressure band for the batch [Pa], label).
    """
    if kind == "tabulated":
        try:
            from iabcli.mechanics.actuator import tabulated_actuator
            from iabcli.mechanics.energies import make_energy
        except ImportError:
            kind = "analytic"
        else:
            # Yeoh set for Dragon Skin 10 published with SOROTOKI (docs/model/mechanics.md, materials).
            energy = make_energy("yeoh", {"c10": 0.036e6, "c20": 2.5e2, "c30": 2.3e1})
            t0 = time.perf_counter()
            act = tabulated_actuator(energy, 0.0275, 0.0025)
            label = f"tabulated membrane actuator (table built in {time.perf_counter() - t0:.1f} s)"
            return act, 0.03, (8 * PSI, 15 * PSI), label
    return AnalyticDomeActuator(), 0.012, (3 * PSI, 15 * PSI), "analytic dome actuator"


def _per_solve_cpu(solve, via: bool, reps: int):
    """CPU seconds per call of ``solve(via)`` (after one warm-up call) and its last result."""
    out = solve(via)
    t0 = time.process_time()
    for _ in range(reps):
        out = solve(via)
    return (time.process_time() - t0) / reps, out


def conic_programs(g, reps: int = 200) -> None:
    """The closure, wrench-capacity and gravity-hold programs of the 8 soft fingers re-solved
    from one built problem: the direct Clarabel program (:mod:`iabcli.grasp.conic`, what the
    library runs) against the same problem stated in cvxpy (its reference), in one process;
    the results must be equal bit for bit."""
    from iabcli.grasp.operating import gravity_wrench
    from iabcli.grasp.wrench import WrenchCapacityProblem
    from iabcli.synthesis.hold_socp import CvxpyHoldProblem, HoldProblem

    wg = gravity_wrench(5.0)
    lo, hi, d = np.full(8, 2.0), np.full(8, 60.0), np.eye(6)[2]
    hold = (g, wg, lo, hi, np.full(8, 20.0), np.full(8, 0.5), np.full(8, 0.01), 49.0)
    vias = (False, True)
    closure = {via: ClosureProblem(8, "soft-finger", via_cvxpy=via) for via in vias}
    wrench = {via: WrenchCapacityProblem(g, "soft-finger", via_cvxpy=via) for via in vias}
    holds = {False: HoldProblem(8, "soft-finger"), True: CvxpyHoldProblem(8, "soft-finger")}

    def closure_solve(via):
        r = closure[via].solve(g, 0.5, 0.01)
        return r.status, r.internal_force

    cases = {  # each: (status, solution) for the direct (False) or the cvxpy (True) path
        "closure SOCP": closure_solve,
        "wrench capacity SOCP (+z)": lambda via: wrench[via].solve(d, wg, lo, hi, 0.5, 0.01)[::-1],
        "gravity-hold SOCP": lambda via: holds[via].solve(*hold),
    }
    print("conic programs (8 soft fingers), CPU per re-solve of a built problem:")
    for name, solve in cases.items():
        t_direct, (status, x_direct) = _per_solve_cpu(solve, False, reps)
        t_cvxpy, (status_cvxpy, x_cvxpy) = _per_solve_cpu(solve, True, reps)
        same = status == status_cvxpy and np.array_equal(x_direct, x_cvxpy)
        print(
            f"  {name:<26} {status}: direct Clarabel {1e3 * t_direct:.2f} ms, cvxpy "
            f"{1e3 * t_cvxpy:.2f} ms, ratio {t_cvxpy / t_direct:.1f}x, bit-identical: "
            f"{'yes' if same else 'NO'}"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layouts", type=int, default=10_000)
    ap.add_argument("--actuator", choices=("tabulated", "analytic"), default="tabulated")
    args = ap.parse_args()

    act, standoff, band, label = actuator(args.actuator)
    pts, fr = ellipsoid_contacts(PAPER_LIKE)
    s = np.full(8, standoff)
    analyze_contacts(pts, fr, s, "soft-finger", 0.5, None, [act] * 8, 3 * PSI, 15 * PSI, 5.0)
    reps = 5
    t0 = time.perf_counter()
    for _ in range(reps):
        a = analyze_contacts(
            pts, fr, s, "soft-finger", 0.5, None, [act] * 8, 3 * PSI, 15 * PSI, 5.0
        )
    t_full = (time.perf_counter() - t0) / reps
    print(f"full analysis of one 8-IAB layout ({label}):")
    print(
        f"  time {1e3 * t_full:.1f} ms   feasible={a.operating.feasible}  "
        f"closure margin={a.closure.margin:.3f}"
    )
    man = a.manipulability
    print(
        f"  translational semi-axes [mm] {np.round(man.translational_semi_axes_mm, 2)}"
        f"  rotational [deg] {np.round(man.rotational_semi_axes_deg, 2)}"
    )

    conic_programs(grasp_matrix(pts, fr, "soft-finger"))

    rng = np.random.default_rng(0)
    n_lay = args.layouts
    dirs = rng.normal(size=(n_lay, 8, 3))
    dirs[..., 2] -= 0.3  # bias towards the posterior support
    pts_b, fr_b = ellipsoid_contacts(dirs)
    p = rng.uniform(band[0], band[1], (n_lay, 8))
    sb = np.full((n_lay, 8), standoff)
    kn = act.normal_stiffness_n_per_m(p, sb)
    gain = act.force_gain_n_per_pa(p, sb)
    rad = act.contact_radius_m(p, sb)
    scale = np.full(8, 6 * PSI)

    batched(pts_b, fr_b, kn, gain, rad, scale)  # warm-up (allocation, page faults)
    t_batch = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        man_b, _kin_b = batched(pts_b, fr_b, kn, gain, rad, scale)
        t_batch = min(t_batch, time.perf_counter() - t0)

    t0 = time.perf_counter()
    loop_sv = np.zeros((n_lay, 6))
    loop_t = np.zeros((n_lay, 3))
    for k in range(n_lay):
        man, _kin = batched(pts_b[k], fr_b[k], kn[k], gain[k], rad[k], scale)
        loop_sv[k] = man.singular_values
        loop_t[k] = man.translational_semi_axes_m
    t_loop = time.perf_counter() - t0
    agree = np.allclose(loop_sv, man_b.singular_values, rtol=1e-8, atol=1e-14) and np.allclose(
        loop_t, man_b.translational_semi_axes_m, rtol=1e-8, atol=1e-14
    )
    print(f"manipulability of {n_lay} layouts (8 soft-finger IABs each):")
    print(
        f"  batched numpy   {t_batch:8.3f} s  (best of 3) ({1e6 * t_batch / n_lay:.1f} µs/layout)"
    )
    print(f"  per-layout loop {t_loop:8.3f} s  ({1e6 * t_loop / n_lay:.1f} µs/layout)")
    print(f"  speed-up {t_loop / t_batch:.1f}x   results agree: {agree}")


if __name__ == "__main__":
    main()
