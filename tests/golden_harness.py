"""The one harness of the golden-output tests: behaviour is unchanged when every recorded command
prints the JSON recorded under ``tests/golden/<area>/<name>.json`` (within float tolerance).

Three areas share it (tests/test_golden.py, tests/test_golden_grasp.py,
tests/test_golden_control.py):

- ``mechanics``: ``iab inflate`` / ``iab calibrate``; a record holds argv, exit code, stderr,
  tolerances and the JSON (``RECORD`` files);
- ``grasp``: ``iab analyze`` on every bundled layout and ``iab synth`` on a small set; the file
  is the normalised JSON (run-dependent keys dropped, file paths cut to their name);
- ``control``: ``iab schedule`` / ``iab simulate`` on paper-8iab; the normalised JSON, keys
  sorted.

Every case runs in-process through typer's CliRunner from the repository root, with a private
actuator-table cache. Regenerate (only when a change of the numbers is meant, in a commit of its
own saying why; docs/architecture.md "Golden outputs")::

    python tests/golden_harness.py [AREA | NAME ...]     # every case by default

(the older spellings ``python scripts/record_golden.py [NAME ...]``,
``python tests/test_golden_grasp.py --update`` and
``IAB_REGEN_GOLDEN=1 python -m pytest tests/test_golden_control.py`` do the same for their area).
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MPLBACKEND", "Agg")
# One BLAS thread, as the test suite runs (tests/conftest.py): multi-threaded BLAS sums in a
# different order, so the recorded files' last digits would depend on the machine's cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

REPO = Path(__file__).resolve().parent.parent
GOLDEN = REPO / "tests" / "golden"
AREAS = ("mechanics", "grasp", "control")


@dataclass(frozen=True)
class Case:
    """One recorded command.

    ``argv`` follows ``iab``; ``{tmp}`` in it is a private temporary folder. ``record``: the file
    is a record with argv, exit code and stderr (else the normalised JSON alone). ``volatile``:
    keys whose values depend on the run (time, machine, folder), dropped before comparing;
    ``file_names``: ``"file"`` values are compared by their name only.
    """

    area: str
    name: str
    argv: tuple[str, ...]
    rtol: float
    atol: float
    exit_code: int = 0
    record: bool = False
    volatile: frozenset[str] = frozenset()
    file_names: bool = False
    sort_keys: bool = False
    slow: bool = False

    @property
    def path(self) -> Path:
        return GOLDEN / self.area / f"{self.name}.json"


# --- mechanics --------------------------------------------------------------------------------

_SPHERE = ("inflate", "sphere", "--inner-radius", "2.75 cm", "--outer-radius", "3 cm")
_MEMBRANE = ("inflate", "membrane", "--radius", "2.75 cm", "--thickness", "2.5 mm")
_BENCH = "mechanisms/bench/dome-275-bench.csv"
_DS10 = "tests/data/materials/dragon-skin-10-medium-tensile.csv"
_ECOFLEX = "tests/data/materials/ecoflex-00-30-tensile.csv"


def _mech(name: str, *argv: str, rtol: float = 1e-9, atol: float = 1e-12, code: int = 0) -> Case:
    return Case("mechanics", name, argv, rtol, atol, exit_code=code, record=True)


MECHANICS = (
    _mech(
        "inflate-sphere-ds10-pressure",
        *(*_SPHERE, "--material", "dragon-skin-10", "--pressure", "0.5 psi", "--json"),
    ),
    _mech(
        "inflate-sphere-ds10-sorotoki-pressure",
        *(*_SPHERE, "--material", "dragon-skin-10-sorotoki", "--pressure", "1 psi", "--json"),
    ),
    _mech(
        "inflate-sphere-mooney-stretch",
        *(*_SPHERE, "--c10", "36 kPa", "--c01", "3 kPa", "--inner-stretch", "1.4", "--json"),
    ),
    _mech(
        "inflate-sphere-yeoh-fibre",
        *_SPHERE,
        *("--c10", "36e3", "--c20", "250", "--c30", "23", "--c4", "50 kPa"),
        *("--fibre-angle", "30 deg", "--inner-stretch", "2.5", "--json"),
    ),
    _mech(
        "inflate-membrane-ds10-contact",
        *_MEMBRANE,
        *("--material", "dragon-skin-10", "--pressure", "6 psi", "--standoff", "2 cm", "--json"),
    ),
    _mech(
        "inflate-membrane-ds10-apex",
        *(*_MEMBRANE, "--material", "dragon-skin-10", "--apex-height", "3 cm", "--json"),
    ),
    _mech(
        "inflate-membrane-bare-pole",
        *(*_MEMBRANE, "--c10", "36e3", "--ring-c4", "0", "--pole-stretch", "1.5", "--json"),
    ),
    _mech(
        "inflate-membrane-ecoflex-no-contact",
        *(*_MEMBRANE, "--material", "ecoflex-00-30", "--ring-c4", "300 kPa"),
        *("--pressure", "2 psi", "--standoff", "8 cm", "--json"),
    ),
    _mech(
        "calibrate-bench-dome-275",
        *("calibrate", _BENCH, "--type", "dome-275-cal", "--json"),
        rtol=1e-7,
    ),
    _mech("calibrate-tensile-ds10-ogden", "calibrate", "--tensile", _DS10, "--json"),
    # an invalid-for-inflation fit: the record is printed, then exit 2 (no entry written)
    _mech(
        "calibrate-tensile-ds10-yeoh-invalid",
        *("calibrate", "--tensile", _DS10, "--model", "yeoh", "--max-strain", "3", "--json"),
        code=2,
    ),
    _mech(
        "calibrate-tensile-ds10-neo-hookean-capped",
        *("calibrate", "--tensile", _DS10, "--model", "neo-hookean", "--max-strain", "1"),
        "--json",
    ),
    _mech(
        "calibrate-tensile-ecoflex-ogden2",
        *("calibrate", "--tensile", _ECOFLEX, "--terms", "2", "--json"),
        rtol=1e-7,
        atol=1e-9,
    ),
)

# --- grasp ------------------------------------------------------------------------------------

_GRASP_VOLATILE = frozenset({"elapsed_s", "executor", "report", "layout_file"})
LAYOUTS = sorted((REPO / "mechanisms").glob("*.yaml"))
CANDIDATES = REPO / "tests" / "data" / "golden-ten.yaml"


def _grasp(name: str, *argv: str) -> Case:
    return Case("grasp", name, argv, 1e-5, 1e-7, volatile=_GRASP_VOLATILE, file_names=True)


GRASP = (
    *(_grasp(f"analyze-{p.stem}", "analyze", str(p), "--json") for p in LAYOUTS),
    _grasp(
        "synth-golden-ten",
        *("synth", str(CANDIDATES), "--json", "-j", "1", "-q", "--size-top", "0"),
        *("-o", "{tmp}/rep"),
    ),
)

# --- control ----------------------------------------------------------------------------------

_LAYOUT = "mechanisms/paper-8iab.yaml"
#: keys whose values are wall-clock times or temporary paths
_CONTROL_VOLATILE = frozenset(
    {"median_solve_ms", "median_step_ms", "max_step_ms", "schedule", "plot", "cpu_s"}
    | {"realtime_factor"}
)


def _control(name: str, *argv: str, slow: bool = False) -> Case:
    return Case(
        "control",
        name,
        (*argv, "--json"),
        1e-6,
        1e-9,
        volatile=_CONTROL_VOLATILE,
        sort_keys=True,
        slow=slow,
    )


def _schedule(name: str, trajectory: str, slow: bool = False) -> Case:
    argv = ("schedule", _LAYOUT, f"mechanisms/trajectories/{trajectory}.csv", "-o", "{tmp}/s.csv")
    return _control(name, *argv, slow=slow)


CONTROL = (
    _schedule("schedule-step", "step"),
    _schedule("schedule-multi-axis", "multi-axis", slow=True),
    _schedule("schedule-drift-breathing", "drift-breathing", slow=True),
    _control(
        "simulate-open-sway",
        "simulate",
        _LAYOUT,
        "mechanisms/schedules/paper-8iab-sway.csv",
        slow=True,
    ),
    _control(
        "simulate-closed-step",
        *("simulate", _LAYOUT, "--closed-loop", "--trajectory", "mechanisms/trajectories/step.csv"),
    ),
)

CASES: dict[str, Case] = {c.name: c for c in (*MECHANICS, *GRASP, *CONTROL)}


def cases(area: str) -> list[Case]:
    return [c for c in CASES.values() if c.area == area]


# --- running and comparing --------------------------------------------------------------------


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``(exit code, stdout, stderr)`` of ``iab ARGV`` in-process, from the repository root."""
    from typer.testing import CliRunner

    from iabcli.cli import app

    cwd = Path.cwd()
    os.chdir(REPO)
    try:
        r = CliRunner().invoke(app, argv)
    finally:
        os.chdir(cwd)
    return r.exit_code, r.stdout, r.stderr


def normalise(value: Any, volatile: frozenset[str], file_names: bool = False) -> Any:
    """``value`` without the ``volatile`` keys; ``"file"`` paths cut to their name if asked."""
    if isinstance(value, dict):
        return {
            k: (
                Path(v).name
                if file_names and k == "file" and isinstance(v, str)
                else normalise(v, volatile, file_names)
            )
            for k, v in value.items()
            if k not in volatile
        }
    if isinstance(value, list):
        return [normalise(v, volatile, file_names) for v in value]
    return value


def mismatches(got: Any, want: Any, rtol: float, atol: float, path: str = "$") -> list[str]:
    """Every difference between two JSON values (empty when they agree).

    Same keys (in any order) and lengths; strings, booleans and ``null`` equal and of the same
    type; two integers equal; other numbers within ``|a - b| <= max(rtol max(|a|, |b|), atol)``
    (:func:`math.isclose`)."""
    if isinstance(want, bool) or want is None or isinstance(want, str):
        return [] if got == want and type(got) is type(want) else [f"{path}: {got!r} != {want!r}"]
    if isinstance(want, int | float):
        if isinstance(got, bool) or not isinstance(got, int | float):
            return [f"{path}: {got!r} is not a number (expected {want!r})"]
        if isinstance(want, int) and isinstance(got, int):
            return [] if got == want else [f"{path}: {got} != {want}"]
        ok = math.isclose(got, want, rel_tol=rtol, abs_tol=atol)
        return [] if ok else [f"{path}: {got!r} != {want!r} (rtol {rtol:g}, atol {atol:g})"]
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return [f"{path}: {got!r} != {want!r}"]
        return [
            m
            for i, (g, w) in enumerate(zip(got, want, strict=True))
            for m in mismatches(g, w, rtol, atol, f"{path}[{i}]")
        ]
    if isinstance(want, dict):
        if not isinstance(got, dict) or sorted(got) != sorted(want):
            keys = sorted(got) if isinstance(got, dict) else got
            return [f"{path}: keys {keys!r} != {sorted(want)!r}"]
        return [m for k in want for m in mismatches(got[k], want[k], rtol, atol, f"{path}.{k}")]
    raise TypeError(f"{path}: unexpected JSON value {want!r}")


def output(case: Case, tmp: Path) -> tuple[Any, list[str]]:
    """The case's document as it would be recorded now, and the problems of the run (an
    unexpected exit code)."""
    code, out, err = run_cli([a.format(tmp=tmp) for a in case.argv])
    problems = [] if code == case.exit_code else [f"exit {code} (expected {case.exit_code}): {err}"]
    try:
        doc = normalise(json.loads(out), case.volatile, case.file_names)
    except json.JSONDecodeError:
        return None, [*problems, f"stdout is not JSON: {out[:200]!r} (stderr {err[:200]!r})"]
    if case.record:
        doc = {
            "argv": list(case.argv),
            "exit_code": code,
            "stderr": err.strip(),
            "rtol": case.rtol,
            "atol": case.atol,
            "json": doc,
        }
    return doc, problems


def differences(case: Case, tmp: Path) -> list[str]:
    """What differs between the case run now and its recorded file (empty: unchanged)."""
    doc, problems = output(case, tmp)
    if problems:
        return problems
    want = json.loads(case.path.read_text(encoding="utf-8"))
    if case.record:
        head = [
            f"{k}: {doc[k]!r} != {want[k]!r}"
            for k in ("argv", "exit_code", "stderr")
            if doc[k] != want[k]
        ]
        return head + mismatches(doc["json"], want["json"], want["rtol"], want["atol"])
    return mismatches(doc, want, case.rtol, case.atol)


def record(case: Case, tmp: Path) -> Path:
    """Run the case and write its file (the format of its area)."""
    doc, problems = output(case, tmp)
    if problems:
        raise SystemExit(f"{case.name}: " + "; ".join(problems))
    case.path.parent.mkdir(parents=True, exist_ok=True)
    if case.record:
        text = json.dumps(doc, indent=2)
    else:
        text = json.dumps(doc, indent=1, sort_keys=case.sort_keys)
    case.path.write_text(text + "\n", encoding="utf-8")
    return case.path


def record_all(names: list[str]) -> None:
    """Record the named cases or areas (every case when ``names`` is empty), each with a fresh
    table cache unless ``IAB_CACHE_DIR`` is set."""
    picked = [c for c in CASES.values() if not names or c.name in names or c.area in names]
    unknown = [n for n in names if n not in CASES and n not in AREAS]
    if unknown:
        raise SystemExit(f"unknown golden cases: {', '.join(unknown)} (areas: {', '.join(AREAS)})")
    with tempfile.TemporaryDirectory() as d:
        os.environ.setdefault("IAB_CACHE_DIR", str(Path(d) / "cache"))
        for case in picked:
            tmp = Path(d) / case.name
            tmp.mkdir()
            print(f"wrote {record(case, tmp).relative_to(REPO)}")


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    record_all(sys.argv[1:])
