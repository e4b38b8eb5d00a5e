"""Benchmark number synthesis: all 8-subsets of 20 candidate sites (125,970 layouts).

Sites: the 20 left/right sites of the bundled head-24 candidate set (the four mid-sagittal sites
dropped) on its ellipsoid head; requirements: all six DOFs and holding the 5 kg head under
gravity within 3–15 psi; objective σ_min. Actuators: the analytic dome model, or with
``--membrane`` the tabulated membrane model (standoffs 16 mm, inside its table); either way the
force model is evaluated once per site for the screening, so the synthesis machinery is what is
measured.

Measured in the same run:

1. ours — :func:`iabcli.synthesis.evaluate_count` for k = 8: every one of the 125,970 layouts
   screened in numpy batches (rank / DOFs, quality, hold bound), then the exact hold SOCP on the
   survivors, best first, until the 5 best feasible layouts are certain; on all cores, on one,
   and with mirror pruning;
2. the straightforward loop on a random sample of layouts: per layout build G, K, S and M with
   the grasp core, its manipulability, and build and solve one cvxpy gravity-hold problem.

Per-layout times and the speed-up are printed; the sample's verdicts are compared with ours. The
speed-up that is judged (>= 1000x) is the one-core run's: the loop runs on one core too.

Run:  python benchmarks/bench_synth.py [--sample N] [--workers N] [--membrane]
"""

from __future__ import annotations

import argparse
import sys
import time
from math import comb
from pathlib import Path

import cvxpy as cp
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from iabcli.geometry.contacts import contacts_from_rays  # noqa: E402
from iabcli.geometry.head import EllipsoidHead  # noqa: E402
from iabcli.grasp.actuators import (  # noqa: E402
    AnalyticDomeActuator,
    contact_radii_m,
    force_gains_n_per_pa,
    normal_forces_n,
    normal_stiffnesses_n_per_m,
)
from iabcli.grasp.analysis import normal_contact_stiffness  # noqa: E402
from iabcli.grasp.linear_model import linear_model  # noqa: E402
from iabcli.grasp.manipulability import manipulability  # noqa: E402
from iabcli.grasp.matrix import grasp_matrix  # noqa: E402
from iabcli.grasp.operating import gravity_wrench  # noqa: E402
from iabcli.layout.units import parse_quantity  # noqa: E402
from iabcli.synthesis import (  # noqa: E402
    ProcessExecutor,
    Requirements,
    SerialExecutor,
    SynthesisProblem,
    default_workers,
    evaluate_count,
    mirror_index,
    sites_mechanism,
)
from iabcli.synthesis.subsets import binomial_table, unrank  # noqa: E402

K = 8


def membrane_actuator():
    """The tabulated membrane model of head-24's dome-275 type (Dragon Skin 10, rings)."""
    from iabcli.layout.model import make_actuator, resolve_material
    from iabcli.layout.schema import IabType

    t = IabType(radius="2.75 cm", thickness="2.5 mm", material="dragon-skin-10", ring_c4="1 MPa")
    return make_actuator(t, resolve_material({}, t.material), 103421.0)


def problem_20(membrane: bool = False) -> SynthesisProblem:
    d = yaml.safe_load((ROOT / "mechanisms" / "candidates" / "head-24.yaml").read_text())
    sites = [s for s in d["sites"] if s.get("mirror")]  # the 20 paired sites
    ids = [s["id"] for s in sites]
    mounts = np.array([[parse_quantity(v, "length") for v in s["mount"]] for s in sites])
    axes = np.array([s["axis"] for s in sites], dtype=float)
    if membrane:
        # 16 mm standoff: 10 mm is deeper than the membrane table reaches at 15 psi
        mounts = mounts - 0.006 * axes
    head = EllipsoidHead(np.array([0.075, 0.10, 0.095]), np.zeros(3))
    c = contacts_from_rays(head, mounts, axes, ids)
    act = membrane_actuator() if membrane else AnalyticDomeActuator()
    mech = sites_mechanism(
        c.points_m, c.frames, c.standoff_m, [act for _ in ids], ids, mounts_m=mounts, axes=axes
    )
    return SynthesisProblem(
        mech,
        tuple(s["region"] for s in sites),
        mirror_index(c.points_m, 1e-4),
        K,
        K,
        Requirements(),
        "sigma_min",
        5,
    )


def naive_layout(problem: SynthesisProblem, sub) -> tuple[bool, bool]:
    """The straightforward evaluation of one layout: (full rank, held under gravity)."""
    m = problem.sites
    sub = np.asarray(sub)
    k = sub.size
    pts, frames, s = m.points_m[sub], m.frames[sub], m.standoff_m[sub]
    acts = [m.actuators[i] for i in sub]
    g = grasp_matrix(pts, frames, m.contact_model)
    p = np.full(k, problem.pressure_pa)
    kn = normal_contact_stiffness(
        normal_stiffnesses_n_per_m(acts, p, s), frames[:, :, 2], m.axes[sub]
    )
    length = float(np.sqrt(np.mean(np.sum(pts**2, 1))))
    lin = linear_model(
        g,
        m.contact_model,
        kn,
        force_gains_n_per_pa(acts, p, s),
        contact_radii_m(acts, p, s),
        length,
    )
    man = manipulability(lin.manipulation, np.full(k, 0.5 * (m.p_max_pa - m.p_min_pa)), length)
    full_rank = bool(man.singular_values[5] > 1e-6 * man.singular_values[0])
    # one cvxpy problem, built and solved for this layout
    rho = problem.requirements.cone_margin
    f_lo = np.maximum(normal_forces_n(acts, np.full(k, m.p_min_pa), s), 0.1)
    f_hi = normal_forces_n(acts, np.full(k, m.p_max_pa), s)
    gam = 2 * m.friction * contact_radii_m(acts, np.full(k, m.p_max_pa), s) / 3
    f = cp.Variable((k, 4))
    cons = [
        g @ cp.reshape(f, (4 * k,), order="C") + gravity_wrench(m.head_mass_kg) == 0,
        f[:, 2] >= f_lo,
        f[:, 2] <= f_hi,
        cp.SOC((1 - rho) * m.friction * f[:, 2], f[:, 0:2].T, axis=0),
        cp.abs(f[:, 3]) <= (1 - rho) * cp.multiply(gam, f[:, 2]),
    ]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(f[:, 2] - 0.5 * (f_lo + f_hi))), cons)
    prob.solve(solver="CLARABEL")
    return full_rank, prob.status in ("optimal", "optimal_inaccurate")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=60, help="layouts in the naive-loop sample")
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument(
        "--membrane",
        action="store_true",
        help="use the tabulated membrane actuator (16 mm standoffs) instead of the analytic dome",
    )
    args = ap.parse_args()
    problem = problem_20(args.membrane)
    total = comb(problem.n, K)
    print(
        f"number synthesis over all {K}-subsets of {problem.n} sites: {total:,} layouts "
        f"(requirements: 6 DOFs, gravity hold; objective sigma_min)"
    )

    runs = {}
    for label, workers, prune in (
        ("ours, all cores", args.workers, False),
        ("ours, 1 core", 1, False),
        ("ours, all cores, mirror pruning", args.workers, True),
    ):
        ex = ProcessExecutor(workers) if workers > 1 else SerialExecutor()
        with ex:
            if workers > 1:  # start the pool outside the timing (a one-off cost per run)
                ex.map(_noop, None, list(range(workers)))
            t0 = time.perf_counter()
            rec, layouts = evaluate_count(problem, K, executor=ex, mirror_pruning=prune)
            dt = time.perf_counter() - t0
        runs[label] = (dt, rec, layouts)
        print(
            f"  {label:<34} {dt:7.2f} s  ({dt / total * 1e6:7.2f} µs/layout; "
            f"{rec.screened:,} screened, {sum(rec.excluded.values()):,} excluded, "
            f"{rec.feasible} feasible found, {rec.unchecked:,} survivors left unchecked)"
        )
    base = runs["ours, all cores"]
    assert [lay.sites for lay in runs["ours, 1 core"][2]] == [lay.sites for lay in base[2]]
    ids = problem.sites.ids
    print(
        "  best layout:",
        ", ".join(ids[i] for i in base[2][0].sites),
        f"(sigma_min {base[2][0].score:.5f})",
    )

    rng = np.random.default_rng(0)
    ranks = rng.choice(total, size=args.sample, replace=False)
    subs = unrank(ranks, problem.n, K, binomial_table(problem.n, K))
    naive_layout(problem, subs[0])  # warm-up (imports, solver start)
    t0 = time.perf_counter()
    verdicts = [naive_layout(problem, s) for s in subs]
    naive_dt = (time.perf_counter() - t0) / len(subs)
    # our verdicts on the same sample (screening + exact hold) for the comparison
    from iabcli.synthesis.exact import hold_exact
    from iabcli.synthesis.number_synthesis import tables_for
    from iabcli.synthesis.screening import SURVIVOR, screen

    t = tables_for(problem)
    sc = screen(problem, t, subs)
    ours = [
        (bool(st != 1), bool(st == SURVIVOR and hold_exact(problem, t, s).feasible))
        for st, s in zip(sc.status, subs, strict=False)
    ]
    agree = sum(a == b for a, b in zip(ours, verdicts, strict=False))
    ours_dt = base[0] / total
    print(
        f"straightforward loop (G, K, S, M, manipulability, one cvxpy hold problem per layout): "
        f"{naive_dt * 1e3:.2f} ms/layout on a sample of {len(subs)} "
        f"(projected {naive_dt * total / 60:.1f} min for all {total:,})"
    )
    print(f"verdicts on the sample agree: {agree}/{len(subs)}")
    serial_dt = runs["ours, 1 core"][0] / total
    speedup = naive_dt / serial_dt
    print(
        f"per-layout speed-up: {speedup:.0f}x (1 core, as the loop runs), "
        f"{naive_dt / ours_dt:.0f}x (all cores)"
    )
    print(
        f"total for {total:,} layouts: {base[0]:.2f} s (limit 60 s) -> "
        f"{'PASS' if base[0] <= 60 else 'FAIL'}; speed-up on 1 core >= 1000x -> "
        f"{'PASS' if speedup >= 1000 else 'FAIL'}"
    )


def _noop(_ctx, _x):
    return None


if __name__ == "__main__":
    main()
