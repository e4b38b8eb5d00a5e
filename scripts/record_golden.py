"""Record the golden JSON outputs of bundled example commands (tests/test_golden.py compares).

Run from anywhere: ``python scripts/record_golden.py [NAME ...]`` (default: every entry). Each
entry of :data:`GOLDEN` is ``name -> Golden(argv, rtol, atol)``; the command runs in-process
through typer's CliRunner with the repository root as working directory (so the paths inside
the records are the relative ones below) and its stdout JSON, exit code and argv are written to
``tests/golden/mechanics/<name>.json``. Other areas add their commands to the table and record them; a
re-recording changes behaviour on purpose and says so in its commit message.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
GOLDEN_DIR = REPO / "tests" / "golden" / "mechanics"


@dataclass(frozen=True)
class Golden:
    """One recorded command: its argv (after ``iab``) and the comparison tolerances."""

    argv: tuple[str, ...]
    rtol: float = 1e-9
    atol: float = 1e-12
    exit_code: int = 0


_SPHERE = ("inflate", "sphere", "--inner-radius", "2.75 cm", "--outer-radius", "3 cm")
_MEMBRANE = ("inflate", "membrane", "--radius", "2.75 cm", "--thickness", "2.5 mm")
_BENCH = "mechanisms/bench/dome-275-bench.csv"
_DS10 = "tests/data/materials/dragon-skin-10-medium-tensile.csv"
_ECOFLEX = "tests/data/materials/ecoflex-00-30-tensile.csv"

#: The recorded commands (name -> Golden). Keep names unique; add new areas at the end.
GOLDEN: dict[str, Golden] = {
    # --- mechanics: inflate
    "inflate-sphere-ds10-pressure": Golden(
        (*_SPHERE, "--material", "dragon-skin-10", "--pressure", "0.5 psi", "--json")
    ),
    "inflate-sphere-ds10-sorotoki-pressure": Golden(
        (*_SPHERE, "--material", "dragon-skin-10-sorotoki", "--pressure", "1 psi", "--json")
    ),
    "inflate-sphere-mooney-stretch": Golden(
        (*_SPHERE, "--c10", "36 kPa", "--c01", "3 kPa", "--inner-stretch", "1.4", "--json")
    ),
    "inflate-sphere-yeoh-fibre": Golden(
        (
            *_SPHERE,
            "--c10",
            "36e3",
            "--c20",
            "250",
            "--c30",
            "23",
            "--c4",
            "50 kPa",
            "--fibre-angle",
            "30 deg",
            "--inner-stretch",
            "2.5",
            "--json",
        )
    ),
    "inflate-membrane-ds10-contact": Golden(
        (
            *_MEMBRANE,
            "--material",
            "dragon-skin-10",
            "--pressure",
            "6 psi",
            "--standoff",
            "2 cm",
            "--json",
        )
    ),
    "inflate-membrane-ds10-apex": Golden(
        (*_MEMBRANE, "--material", "dragon-skin-10", "--apex-height", "3 cm", "--json")
    ),
    "inflate-membrane-bare-pole": Golden(
        (*_MEMBRANE, "--c10", "36e3", "--ring-c4", "0", "--pole-stretch", "1.5", "--json")
    ),
    "inflate-membrane-ecoflex-no-contact": Golden(
        (
            *_MEMBRANE,
            "--material",
            "ecoflex-00-30",
            "--ring-c4",
            "300 kPa",
            "--pressure",
            "2 psi",
            "--standoff",
            "8 cm",
            "--json",
        )
    ),
    # --- mechanics: calibrate
    "calibrate-bench-dome-275": Golden(
        ("calibrate", _BENCH, "--type", "dome-275-cal", "--json"), rtol=1e-7, atol=1e-12
    ),
    "calibrate-tensile-ds10-ogden": Golden(("calibrate", "--tensile", _DS10, "--json")),
    # an invalid-for-inflation fit: the record is printed, then exit 2 (no entry written)
    "calibrate-tensile-ds10-yeoh-invalid": Golden(
        ("calibrate", "--tensile", _DS10, "--model", "yeoh", "--max-strain", "3", "--json"),
        exit_code=2,
    ),
    "calibrate-tensile-ds10-neo-hookean-capped": Golden(
        ("calibrate", "--tensile", _DS10, "--model", "neo-hookean", "--max-strain", "1", "--json")
    ),
    "calibrate-tensile-ecoflex-ogden2": Golden(
        ("calibrate", "--tensile", _ECOFLEX, "--terms", "2", "--json"), rtol=1e-7, atol=1e-9
    ),
}


def run(argv: tuple[str, ...]) -> tuple[int, str, str]:
    """``(exit_code, stdout, stderr)`` of ``iab ARGV`` run in-process from the repository root."""
    from typer.testing import CliRunner

    from iabcli.cli import app

    cwd = Path.cwd()
    os.chdir(REPO)
    try:
        r = CliRunner().invoke(app, list(argv))
    finally:
        os.chdir(cwd)
    return r.exit_code, r.stdout, r.stderr


def record(name: str) -> Path:
    g = GOLDEN[name]
    code, out, err = run(g.argv)
    if code != g.exit_code:
        raise SystemExit(f"{name}: exit {code} (expected {g.exit_code}): {err.strip()}")
    doc = {
        "argv": list(g.argv),
        "exit_code": code,
        "stderr": err.strip(),
        "rtol": g.rtol,
        "atol": g.atol,
        "json": json.loads(out),
    }
    path = GOLDEN_DIR / f"{name}.json"
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    names = sys.argv[1:] or list(GOLDEN)
    unknown = [n for n in names if n not in GOLDEN]
    if unknown:
        raise SystemExit(f"unknown golden entries: {', '.join(unknown)}")
    for n in names:
        print(f"wrote {record(n).relative_to(REPO)}")
