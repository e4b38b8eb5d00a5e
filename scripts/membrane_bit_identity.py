"""Check that the membrane solvers give bit-identical results to another git revision.

Solves, in this checkout and in ``REV`` (extracted with ``git archive`` into a temporary folder),
the same cases in separate processes and compares every array bit for bit (``uint64`` views:
signed zeros and NaN payloads included):

- the actuator tables of ``dragon-skin-10`` (the default, Ogden) and ``dragon-skin-10-sorotoki``
  (Yeoh) at the paper's IAB (every stored array, no cache) and their free branches;
- ``MembraneActuator.solve`` on the points of
  tests/test_mechanics_actuator.py::test_documented_accuracy_against_the_full_solution, and its
  touch-pressure inversion;
- RK4 shooting (``state_from_pole_stretch``, free, on a patch, on a sphere), gas volumes,
  profiles, inverse queries, sphere-head sweeps, the reference solvers of
  :mod:`iabcli.mechanics.reference`, a bench prediction, ``membrane_derivatives`` of six energies;
- the ``iab inflate membrane`` outputs (stdout, stderr, exit code) of five commands.

Use it after a speed change that must not move results (the solvers' last bits break ties in
symmetric layouts' goldens). Run: ``python scripts/membrane_bit_identity.py REV`` (exit 1 and the
differing arrays listed when anything differs). Takes about a minute on 2 cores.
"""

from __future__ import annotations

import io
import math
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
A, H = 0.0275, 0.0025
_MEMBRANE = ["inflate", "membrane", "--radius", "2.75 cm", "--thickness", "2.5 mm"]
_DS10 = ("--material", "dragon-skin-10")
_ECO = ("--material", "ecoflex-00-30", "--ring-c4", "300 kPa")
_YEOH = ("--c10", "36e3", "--c20", "250")
CLI_CASES = {
    "ds10-contact": [*_MEMBRANE, *_DS10, "--pressure", "6 psi", "--standoff", "2 cm", "--json"],
    "ds10-apex": [*_MEMBRANE, *_DS10, "--apex-height", "3 cm", "--json"],
    "bare-pole": [*_MEMBRANE, "--c10", "36e3", "--ring-c4", "0", "--pole-stretch", "1.5", "--json"],
    "ecoflex": [*_MEMBRANE, *_ECO, "--pressure", "2 psi", "--standoff", "8 cm", "--json"],
    "yeoh-contact": [*_MEMBRANE, *_YEOH, "--pressure", "5 psi", "--standoff", "2.5 cm", "--json"],
}


def _put(out: dict[str, np.ndarray], prefix: str, obj: object) -> None:
    from dataclasses import fields, is_dataclass

    if is_dataclass(obj):
        for f in fields(obj):
            _put(out, f"{prefix}.{f.name}", getattr(obj, f.name))
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _put(out, f"{prefix}.{k}", v)
    elif obj is None:
        out[prefix] = np.array([np.nan, -1.0])
    else:
        out[prefix] = np.asarray(obj)


def _solves(out: dict[str, np.ndarray]) -> None:
    from iabcli.layout.materials import material_energy
    from iabcli.mechanics.actuator import DEFAULT_RING_C4_PA, MembraneActuator, TabulatedActuator
    from iabcli.mechanics.membrane import ClampedMembrane
    from iabcli.mechanics.table_cache import MemoryTableStore
    from iabcli.units import PSI_PA as PSI

    for name in ("dragon-skin-10", "dragon-skin-10-sorotoki"):
        e = material_energy(name)
        store = MemoryTableStore()
        tab = TabulatedActuator.build(e, A, H, DEFAULT_RING_C4_PA, store=store)
        (arrays,) = store._tables.values()
        _put(out, f"table[{name}]", arrays)
        _put(out, f"branch[{name}]", tab.membrane.free_branch)
        full = MembraneActuator(e, A, H, DEFAULT_RING_C4_PA)
        p = np.array([15.0, 16.0, 12.5, 6.0, 2.2, 0.5, 3.0]) * PSI
        u = np.array([0.05, tab.u_min + 0.01, 0.3, 0.6, 0.15, 0.9, 0.97])
        s = u * tab.apex_height_m(p)
        dp, ds = 1e-4 * p, 1e-4 * s
        _put(out, f"full[{name}]", full.solve(np.stack([p, p + dp, p]), np.stack([s, s, s + ds])))
        st4 = tab.apex_height_m(np.array([4.0]) * PSI)
        _put(out, f"touch[{name}]", full.touch_pressure_pa(st4))
        m = tab.membrane
        _put(out, f"pole[{name}]", m.state_from_pole_stretch([1.1, 1.25], [0.0, 0.2]))
        gas = m.gas_volume(np.array([3.0, 9.0]) * PSI, np.array([0.02, np.inf]))
        _put(out, f"gas[{name}]", gas)
        _put(out, f"profile[{name}]", m.free_profile(5.0 * PSI))
        _put(out, f"by-height[{name}]", m.free_state(apex_height_m=np.array([0.01, 0.03])))
        _put(out, f"by-stretch[{name}]", m.free_state(pole_stretch=np.array([1.1, 1.2])))
        ring = e.with_fibre(DEFAULT_RING_C4_PA, math.pi / 2)
        mh = ClampedMembrane(ring, A, H)
        sweep = mh.contact_sweep(np.array([4.0, 10.0]) * PSI, [0.1, 0.3, 0.5], 0.09)
        _put(out, f"sphere[{name}]", sweep)
        state = mh.contact_state(np.array([8.0]) * PSI, np.array([0.02]), 0.09)
        _put(out, f"sphere-state[{name}]", state)


def _shooting_and_kernels(out: dict[str, np.ndarray]) -> None:
    from iabcli.layout.materials import material_energy
    from iabcli.mechanics import reference
    from iabcli.mechanics.calibration import BenchData, predict_bench
    from iabcli.mechanics.energies import make_energy
    from iabcli.mechanics.membrane import ClampedMembrane
    from iabcli.units import PSI_PA as PSI

    for name, e in (
        ("ogden", material_energy("dragon-skin-10").with_fibre(3e5)),
        ("yeoh", material_energy("dragon-skin-10-sorotoki").with_fibre(3e5)),
        ("mooney", make_energy("mooney-rivlin", {"c10": 3.6e4, "c01": 4e3})),
        ("neo-hookean", make_energy("neo-hookean", {"mu": 7.2e4})),
    ):
        mm = ClampedMembrane(e, A, H)
        _put(out, f"rk4[{name}]", mm.state_from_pole_stretch(np.array([1.02, 1.05, 1.1])))
        _put(out, f"rk4-patch[{name}]", mm.state_from_pole_stretch([1.05, 1.1], [0.2, 0.4]))
        _put(out, f"rk4-sphere[{name}]", mm.state_from_pole_stretch([1.05], [0.3], 0.08))
        _put(out, f"ref-shoot[{name}]", np.array(reference.shoot_free_scalar(mm, 1.08)))
        _put(out, f"ref-bvp[{name}]", np.array(reference.solve_free_bvp(mm, 1.5 * PSI)))
    rng = np.random.default_rng(0)
    l1, l2 = rng.uniform(0.5, 4.0, (2, 3, 50))
    w = rng.uniform(0.0, 1.0, (3, 50))
    two = {"mu": [3e4, -800.0], "alpha": [2.5, -2.0]}
    mr = {"c10": 3e4, "c01": 5e3}
    for name, e in (
        ("ogden", material_energy("dragon-skin-10").with_fibre(1e6)),
        ("ogden2", make_energy("ogden", two, c4_pa=2e5, fibre_angle_rad=0.4)),
        ("ogden-bare", material_energy("dragon-skin-10")),
        ("yeoh", material_energy("dragon-skin-10-sorotoki").with_fibre(1e6)),
        ("mooney", make_energy("mooney-rivlin", mr, c4_pa=1e5, fibre_angle_rad=0.3)),
        ("neo-hookean", make_energy("neo-hookean", {"mu": 7.2e4})),
    ):
        _put(out, f"wm[{name}]", np.array(e.membrane_derivatives(l1, l2, w)))
        _put(out, f"wm-0d[{name}]", np.array(e.membrane_derivatives(np.array(1.3), 0.9, 0.5)))
    data = BenchData(
        np.array([2.0, 5.0, 8.0, 12.0]) * PSI,
        np.array([0.01, 0.02, np.nan, np.nan]),
        np.array([np.nan, np.nan, 0.02, 0.025]),
        np.array([np.nan, np.nan, 5.0, 9.0]),
    )
    for name in ("dragon-skin-10", "dragon-skin-10-sorotoki"):
        pred = predict_bench(data, material_energy(name), A, H, 1e6)
        _put(out, f"bench[{name}]", np.array(pred))


def _commands(out: dict[str, np.ndarray]) -> None:
    from typer.testing import CliRunner

    from iabcli.cli import app

    runner = CliRunner()
    for name, argv in CLI_CASES.items():
        r = runner.invoke(app, argv)
        text = f"{r.exit_code}\n{r.stdout}\n{r.stderr}".encode()
        out[f"cli[{name}]"] = np.frombuffer(text, dtype=np.uint8)


def dump(path: str) -> None:
    """Solve every case in this process's ``iabcli`` and save the arrays to ``path`` (.npz)."""
    import warnings

    warnings.filterwarnings("ignore", category=RuntimeWarning)
    os.environ["IAB_CACHE_DIR"] = tempfile.mkdtemp(prefix="bit-identity-cache-")
    out: dict[str, np.ndarray] = {}
    _solves(out)
    _shooting_and_kernels(out)
    _commands(out)
    np.savez(path, **out)


def compare(a: str, b: str) -> list[str]:
    """Names of the arrays that differ (in shape, dtype or any bit) or exist in one file only."""
    x, y = np.load(a), np.load(b)
    bad = sorted(set(x.files) ^ set(y.files))
    for k in sorted(set(x.files) & set(y.files)):
        u, v = x[k], y[k]
        same = u.shape == v.shape and u.dtype == v.dtype
        if same and u.dtype.kind == "f":
            same = np.array_equal(u.view(f"u{u.itemsize}"), v.view(f"u{v.itemsize}"))
        elif same:
            same = np.array_equal(u, v)
        if not same:
            bad.append(k)
    print(f"{len(set(x.files) | set(y.files))} arrays compared, {len(bad)} different")
    return bad


def _run_dump(tree: Path, path: Path) -> None:
    # a fresh process whose `iabcli` is the one in `tree`
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--dump", str(path)]
    subprocess.run(cmd, env=env, check=True, cwd=tree)


def main(rev: str) -> int:
    with tempfile.TemporaryDirectory(prefix="bit-identity-") as tmp:
        base = Path(tmp) / "base"
        base.mkdir()
        archive = subprocess.run(
            ["git", "archive", rev], cwd=ROOT, check=True, capture_output=True
        ).stdout
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(base, filter="data")
        for tree, name in ((base, "base.npz"), (ROOT, "new.npz")):
            _run_dump(tree, Path(tmp) / name)
        bad = compare(str(Path(tmp) / "base.npz"), str(Path(tmp) / "new.npz"))
    for k in bad:
        print("different:", k)
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--dump":
        dump(sys.argv[2])
    elif len(sys.argv) == 2:
        sys.exit(main(sys.argv[1]))
    else:
        sys.exit(__doc__)
