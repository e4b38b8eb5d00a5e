"""A corpus of hostile and wrong input files, and a bounded runner for it.

    python scripts/make_hostile_corpus.py DEST            # write the corpus and DEST/manifest.json
    python scripts/make_hostile_corpus.py --run MANIFEST [--only 0,3,7]
                                                          # run cases in-process, print JSON

Each case is a command line (``{root}`` stands for the corpus folder) and what ``iab`` must do
with it: the exit code, how many stderr lines, a regular expression the first line must match,
and strings it must contain (the file and the key). Large files are sparse or generated, never
stored in the repository. ``tests/test_hostile_corpus.py`` builds the corpus in a temporary
folder and runs it with a memory limit and timeouts.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BASE_LAYOUT = REPO / "mechanisms" / "paper-8iab.yaml"
BASE_CANDIDATES = REPO / "mechanisms" / "candidates" / "head-24.yaml"
BASE_TRAJECTORY = REPO / "mechanisms" / "trajectories" / "step.csv"
BASE_BENCH = REPO / "mechanisms" / "bench" / "dome-275-bench.csv"
MiB = 1 << 20


@dataclass
class Case:
    """One hostile input and what ``iab`` must answer."""

    name: str
    argv: list[str]
    exit_code: int
    first_line: str  # regular expression, matched from the start of stderr's first line
    contains: list[str] = field(default_factory=list)
    lines: int = 1  # stderr lines expected (the error lines and, for several, a count line)

    def resolved(self, root: Path) -> list[str]:
        return [a.replace("{root}", str(root)) for a in self.argv]


def _replace(text: str, old: str, new: str) -> str:
    if old not in text:
        raise ValueError(f"corpus base text lacks {old!r}")
    return text.replace(old, new, 1)


def _layout_line(text: str, marker: str) -> int:
    return text[: text.index(marker)].count("\n") + 1


def _layout_cases(root: Path) -> list[Case]:
    base = BASE_LAYOUT.read_text()
    cases: list[Case] = []

    def bad(
        name: str,
        text: str | bytes,
        key: str,
        regex: str,
        marker: str | None = None,
        command: str = "check",
        lines: int = 1,
    ) -> None:
        path = root / f"{name}.yaml"
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        where = re.escape(str(path)) + (
            f":{_layout_line(text if isinstance(text, str) else text.decode('utf-8', 'replace'), marker)}"
            if marker
            else r"(:\d+)?"
        )
        argv = (
            [command, "{root}/" + path.name]
            if command == "check"
            else [*command.split(), "{root}/" + path.name]
        )
        cases.append(
            Case(
                name,
                argv,
                2,
                rf"{where}: {re.escape(key) + ': ' if key else ''}{regex}",
                [str(path), key] if key else [str(path)],
                lines,
            )
        )

    # unbounded parsing
    bomb = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    bomb += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    bad("alias-bomb", "\n".join(bomb) + "\n", "", r"too many values \(more than 100,000")
    bad("alias-bomb-analyze", "\n".join(bomb) + "\n", "", r"too many values", command="analyze")
    big = root / "big-layout.yaml"
    with big.open("wb") as fh:
        fh.write(base.encode())
        fh.truncate(20 * MiB)  # sparse: 20 MB on stat, no disk used
    cases.append(
        Case(
            "20MB-layout",
            ["check", "{root}/big-layout.yaml"],
            2,
            re.escape(f"{big}: file too large (got 20.0 MiB, expected at most 1.0 MiB"),
            [str(big)],
        )
    )
    cases.append(
        Case(
            "20MB-layout-analyze",
            ["analyze", "{root}/big-layout.yaml"],
            2,
            re.escape(f"{big}: file too large"),
            [str(big)],
        )
    )
    bad("deep-flow", "a: " + "[" * 5000 + "]" * 5000 + "\n", "", r"invalid YAML: .*nesting depth")
    deep = "".join(" " * i + f"k{i}:\n" for i in range(200)) + " " * 200 + "v\n"
    bad("deep-block", deep, "", r"nested too deeply \(more than 64 levels\)")
    bad(
        "deep-alias",
        "a: &a " + "[" * 40 + "1" + "]" * 40 + "\nb: " + "[" * 40 + "*a" + "]" * 40 + "\n",
        "",
        r"nested too deeply",
    )
    bad(
        "nul-byte",
        base.replace("mass: 5 kg", "mass: 5\x00 kg").encode(),
        "",
        r"contains a NUL byte: a binary file, not text \(expected a layout or a candidate set\)",
        "mass: 5",
    )
    bad("utf16", base.encode("utf-16"), "", r"UTF-16 text is not supported")
    bad(
        "latin1",
        base.replace("Fig. 4", "Fig. \xe9").encode("latin-1"),
        "",
        r"not UTF-8 text \(expected a layout",
        "Fig.",
    )
    bad(
        "bom-and-bad-mass",
        ("\ufeff" + _replace(base, "mass: 5 kg", "mass: 0 kg")).encode(),
        "head.mass",
        r"must be positive",
        "mass: 0 kg",
    )
    bad("empty", "", "", r"empty document")
    bad("comments-only", "# nothing\n", "", r"empty document")
    bad("top-level-list", "- 1\n- 2\n", "", r"expected a YAML mapping at the top level")
    bad(
        "python-tag",
        _replace(base, "mass: 5 kg", "mass: !!python/object:os.system x"),
        "",
        r"invalid YAML value",
        "mass:",
    )
    bad(
        "duplicate-key",
        _replace(base, "  mass: 5 kg\n", "  mass: 5 kg\n  mass: 6 kg\n"),
        "head.mass",
        r"duplicate key 'mass'",
        "mass: 6 kg",
    )
    bad(
        "yaml-syntax",
        _replace(base, "semi_axes: [7.5 cm,", "semi_axes: [7.5 cm,,"),
        "",
        r"invalid YAML",
        None,
    )
    # physical ranges and types
    bad(
        "1e12-psi",
        _replace(base, "max: 15 psi", "max: 1e12 psi"),
        "pressure.max",
        r"out of range \(got '1e12 psi', expected a pressure <= 999999 Pa\)",
        "max: 1e12 psi",
    )
    bad(
        "1e308-kg",
        _replace(base, "mass: 5 kg", "mass: 1e308 kg"),
        "head.mass",
        r"out of range \(got '1e308 kg', expected a mass <= 100 kg\)",
        "mass: 1e308",
    )
    bad(
        "1e308-kg-analyze",
        _replace(base, "mass: 5 kg", "mass: 1e308 kg"),
        "head.mass",
        r"out of range",
        "mass: 1e308",
        command="analyze --json",
    )
    bad(
        "mass-4000-digits",
        _replace(base, "mass: 5 kg", "mass: 1" + "0" * 4000),
        "head.mass",
        r"expected a finite value, got an integer of 4001 digits",
        "mass: 1000",
    )
    bad(
        "mass-5000-digits",
        _replace(base, "mass: 5 kg", "mass: 1" + "0" * 5000),
        "",
        r"invalid YAML value: Exceeds the limit \(4300 digits\)",
        "mass: 1000",
    )
    bad(
        "valve-true",
        _replace(base, "valve: 1\n", "valve: true\n"),
        "iabs[1].valve",
        r"expected a whole number, got True",
        "valve: true",
    )
    bad(
        "valve-float",
        _replace(base, "valve: 1\n", "valve: 1.5\n"),
        "iabs[1].valve",
        r"expected a whole number, got 1.5",
        "valve: 1.5",
    )
    bad(
        "valve-negative",
        _replace(base, "valve: 1\n", "valve: -1\n"),
        "iabs[1].valve",
        r"out of range \(got -1, expected >= 0\)",
        "valve: -1",
    )
    bad(
        "valve-beyond-protocol",
        _replace(base, "valve: 1\n", "valve: 40\n"),
        "iabs[1].valve",
        r"out of range \(got 40, expected <= 31\)",
        "valve: 40",
    )
    bad(
        "mass-nan",
        _replace(base, "mass: 5 kg", "mass: .nan"),
        "head.mass",
        r"expected a finite value",
        "mass: .nan",
    )
    bad(
        "radius-inf",
        _replace(base, "radius: 2.75 cm", "radius: .inf"),
        "iab_types.dome-275.radius",
        r"expected a finite value",
        "radius: .inf",
    )
    bad(
        "negative-radius",
        _replace(base, "radius: 2.75 cm", "radius: -2 cm"),
        "iab_types.dome-275.radius",
        r"must be positive",
        "radius: -2 cm",
    )
    bad(
        "mount-1km",
        _replace(base, "mount: [47.27 mm,", "mount: [1 km,"),
        "iabs[0].mount",
        r"component 0: out of range",
        "mount: [1 km,",
    )
    bad(
        "mass-wrong-unit",
        _replace(base, "mass: 5 kg", "mass: 5 m"),
        "head.mass",
        r"'5 m' is not a mass",
        "mass: 5 m",
    )
    bad(
        "power-tower",
        _replace(base, "mass: 5 kg", "mass: 9**9**9 kg"),
        "head.mass",
        r"cannot read '9\*\*9\*\*9 kg' as a mass",
        "mass: 9**",
    )
    bad(
        "rate-1e9",
        _replace(base, "max_rate: 10 psi/s", "max_rate: 1e9 psi/s"),
        "pressure.max_rate",
        r"out of range",
        "max_rate:",
    )
    bad(
        "ring-negative",
        _replace(base, "ring_c4: 1.0 MPa", "ring_c4: -1 MPa"),
        "iab_types.dome-275.ring_c4",
        r"must not be negative",
        "ring_c4: -1",
    )
    # messages
    bad(
        "typo-thickness",
        _replace(base, "thickness: 2.5 mm", "thicknes: 2.5 mm"),
        "iab_types.dome-275.thicknes",
        r"unknown key; did you mean thickness\?$",
        "thicknes:",
    )
    bad(
        "unknown-top-key",
        _replace(base, "contact:\n", "colour: red\ncontact:\n"),
        "colour",
        r"unknown key \(expected one of: ",
        "colour:",
    )
    three = _replace(base, "mass: 5 kg", "mass: -5 kg")
    three = _replace(three, "friction: 0.5", "friction: lots")
    three = _replace(three, "valve: 3\n", "valve: three\n")
    bad("three-errors", three, "head.mass", r"must be positive", "mass: -5", lines=4)
    many = base
    for v in range(8):
        many = _replace(many, f"valve: {v}\n", f"valve: v{v}\n")
    for t in ("dome-275", "dome-300"):
        block = many[many.index(f"  {t}:") :]
        many = many.replace(block, block.replace("thickness: 2.5 mm", "thickness: x", 1), 1)
    many = _replace(many, "mass: 5 kg", "mass: x")
    many = _replace(many, "min: 3 psi", "min: x")
    many = _replace(many, "friction: 0.5", "friction: x")
    many = _replace(many, "model: soft-finger", "model: x")
    many = _replace(many, "translation: 5 mm", "translation: x")
    many = _replace(many, "rotation: 3 deg", "rotation: x")
    many = _replace(many, "time_constant: 50 ms", "time_constant: x")
    many = _replace(many, "max_rate: 10 psi/s", "max_rate: x")
    many = many.replace("axis: [", "axis: [x, ")  # 8 four-component axes
    bad("many-errors", many, "head.mass", r"cannot read 'x' as a mass", "mass: x", lines=21)
    mesh_dir = root / "mesh-is-a-folder.stl"
    mesh_dir.mkdir()
    mesh = _replace(
        base,
        "  shape: ellipsoid\n  semi_axes: [7.5 cm, 10.0 cm, 9.5 cm]\n",
        "  shape: mesh\n  mesh: mesh-is-a-folder.stl\n",
    )
    bad("mesh-folder", mesh, "head.mesh", r"mesh path is a folder, not a file", "mesh: mesh-is")
    types = "".join(
        f"  t{i}:\n    radius: {2 + i / 100} cm\n    thickness: 2.5 mm\n"
        f"    material: dragon-skin-10\n    ring_c4: 1.0 MPa\n"
        for i in range(100)
    )
    bad(
        "100-iab-types",
        _replace(base, "iab_types:\n", "iab_types:\n" + types),
        "iab_types",
        r"too many entries \(got 102, expected at most 64\)",
        "iab_types:",
    )
    os.mkfifo(root / "mesh-fifo.stl")
    mesh_fifo = _replace(
        base,
        "  shape: ellipsoid\n  semi_axes: [7.5 cm, 10.0 cm, 9.5 cm]\n",
        "  shape: mesh\n  mesh: mesh-fifo.stl\n",
    )
    bad(
        "mesh-fifo",
        mesh_fifo,
        "head.mesh",
        r"mesh path is a named pipe \(FIFO\), not a file",
        "mesh: mesh-fifo",
    )
    with (root / "mesh-huge.stl").open("wb") as fh:
        fh.truncate(300 * MiB)
    mesh_huge = _replace(
        base,
        "  shape: ellipsoid\n  semi_axes: [7.5 cm, 10.0 cm, 9.5 cm]\n",
        "  shape: mesh\n  mesh: mesh-huge.stl\n",
    )
    bad(
        "mesh-huge",
        mesh_huge,
        "head.mesh",
        r"mesh file too large \(got 300.0 MiB",
        "mesh: mesh-huge",
    )
    cand_bool = _replace(BASE_CANDIDATES.read_text(), "  max: 10\n", "  max: true\n")
    path = root / "count-true.yaml"
    path.write_text(cand_bool)
    cases.append(
        Case(
            "candidates-count-true",
            ["check", "{root}/count-true.yaml"],
            2,
            re.escape(
                f"{path}:{_layout_line(cand_bool, 'max: true')}: count.max: expected a whole "
                "number, got True"
            ),
            [str(path), "count.max"],
        )
    )
    # the wrong kind of file
    cands = root / "candidates.yaml"
    cands.write_text(BASE_CANDIDATES.read_text())
    cases.append(
        Case(
            "candidates-as-layout",
            ["analyze", "{root}/candidates.yaml"],
            2,
            re.escape(f"{cands}:1: this is a candidate set, not a layout"),
            [str(cands)],
        )
    )
    lay = root / "layout.yaml"
    lay.write_text(base)
    cases.append(
        Case(
            "layout-as-candidates",
            # -q: synth opens its progress bar (a blank stderr line) before it reads the file
            ["synth", "-q", "{root}/layout.yaml"],
            2,
            re.escape(f"{lay}:1: this is a layout, not a candidate set"),
            [str(lay)],
        )
    )
    return cases


def _special_cases(root: Path) -> list[Case]:
    cases = []
    fifo = root / "fifo.yaml"
    os.mkfifo(fifo)
    cases.append(
        Case(
            "fifo-layout",
            ["check", "{root}/fifo.yaml"],
            2,
            re.escape(f"{fifo}: is a named pipe (FIFO), not a regular file"),
            [str(fifo)],
        )
    )
    cases.append(
        Case(
            "fifo-analyze",
            ["analyze", "{root}/fifo.yaml"],
            2,
            re.escape(f"{fifo}: is a named pipe (FIFO)"),
            [str(fifo)],
        )
    )
    fifo_csv = root / "fifo.csv"
    os.mkfifo(fifo_csv)
    cases.append(
        Case(
            "fifo-schedule",
            ["run-schedule", "{root}/fifo.csv", "--layout", "{root}/layout.yaml", "--dry-run"],
            2,
            re.escape(f"{fifo_csv}: is a named pipe (FIFO)"),
            [str(fifo_csv)],
        )
    )
    cases.append(
        Case(
            "dev-zero",
            ["check", "/dev/zero"],
            2,
            re.escape("/dev/zero: is a character device, not a regular file"),
            ["/dev/zero"],
        )
    )
    cases.append(
        Case(
            "dev-zero-analyze",
            ["analyze", "/dev/zero"],
            2,
            re.escape("/dev/zero: is a character device"),
            ["/dev/zero"],
        )
    )
    folder = root / "folder.yaml"
    folder.mkdir()
    cases.append(
        Case(
            "folder",
            ["check", "{root}/folder.yaml"],
            2,
            re.escape(f"{folder}: is a folder, not a regular file"),
            [str(folder)],
        )
    )
    loop = root / "loop.yaml"
    os.symlink(loop, loop)
    cases.append(
        Case(
            "symlink-loop",
            ["check", "{root}/loop.yaml"],
            2,
            re.escape(f"{loop}: cannot read file (Too many levels of symbolic links)"),
            [str(loop)],
        )
    )
    missing = root / "missing.yaml"
    cases.append(
        Case(
            "missing",
            ["analyze", "{root}/missing.yaml"],
            2,
            re.escape(f"{missing}: file not found"),
            [str(missing)],
        )
    )
    return cases


def _csv_cases(root: Path) -> list[Case]:
    from iabcli.layout.loader import file_sha256

    cases: list[Case] = []
    lay = root / "layout.yaml"
    sha = file_sha256(lay)
    ids = "neck-L,neck-R,occiput-L,occiput-R,forehead-L,forehead-R,chin-L,chin-R"
    head = f"# layout: paper-8iab sha256:{sha}\nt_s,{ids}\n"
    row = ",".join(["30"] * 8)

    def sched(
        name: str, body: str, regex: str, key: str, line: int | None, bom: bool = False
    ) -> None:
        path = root / f"{name}.csv"
        text = head + body
        path.write_bytes((("\ufeff" if bom else "") + text).encode())
        where = re.escape(str(path)) + (f":{line}" if line else "")
        first = rf"{where}: {re.escape(key)}: {regex}" if key else rf"{where}: {regex}"
        for cmd in (
            ["check", "--layout", "{root}/layout.yaml"],
            ["run-schedule", "--layout", "{root}/layout.yaml", "--dry-run", "--json"],
        ):
            cases.append(
                Case(
                    f"{name}[{cmd[0]}]",
                    [*cmd, "{root}/" + path.name],
                    2,
                    first,
                    [str(path), key] if key else [str(path)],
                )
            )

    sched("rows-0.5ms", f"0,{row}\n0.0005,{row}\n", r"row 2: rows 0.5 ms apart", "t_s", 4)
    sched(
        "rows-0.5ms-bom",
        f"0,{row}\n0.0005,{row}\n",
        r"row 2: rows 0.5 ms apart",
        "t_s",
        4,
        bom=True,
    )
    sched(
        "time-1e999999999", f"0,{row}\n1e999999999,{row}\n", r"row 2: time out of range", "t_s", 4
    )
    sched("pressure-nan", f"0,{row}\n0.01,{row[:-3]},nan\n", r"row 2: not finite", "chin-R", 4)
    sched(
        "pressure-1e12",
        f"0,{row}\n0.01,{row[:-3]},1e12\n",
        r"row 2: pressure above the layout's maximum",
        "chin-R",
        4,
    )
    sched("time-backwards", f"1,{row}\n0.5,{row}\n", r"row 2: time does not increase", "t_s", 4)
    traj = root / "trajectory.csv"
    traj.write_text(BASE_TRAJECTORY.read_text())
    cases.append(
        Case(
            "trajectory-as-schedule",
            [
                "run-schedule",
                "{root}/trajectory.csv",
                "--layout",
                "{root}/layout.yaml",
                "--dry-run",
            ],
            2,
            re.escape(f"{traj}:1: this is a trajectory, not a schedule"),
            [str(traj)],
        )
    )
    good = root / "good-schedule.csv"
    good.write_text(head + f"0,{row}\n0.01,{row}\n")
    cases.append(
        Case(
            "schedule-as-trajectory",
            ["schedule", "{root}/layout.yaml", "{root}/good-schedule.csv", "-o", "{root}/out.csv"],
            2,
            re.escape(f"{good}:1: this is a schedule, not a trajectory"),
            [str(good)],
        )
    )
    xm = root / "trajectory-x_m-in-mm.csv"
    xm.write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n1,2,0,0,0,0,0\n")
    cases.append(
        Case(
            "trajectory-x_m-in-mm",
            ["schedule", "{root}/layout.yaml", "{root}/" + xm.name, "-o", "{root}/out.csv"],
            2,
            re.escape(
                f"{xm}:3: x_m: translation out of range (got 2 = 2 m, expected "
                f"|x| <= 100 mm; millimetres need an _mm header)"
            ),
            [str(xm), "x_m"],
        )
    )
    cases.append(
        Case(
            "trajectory-x_m-in-mm[check]",
            ["check", "{root}/" + xm.name],
            2,
            re.escape(f"{xm}:3: x_m: translation out of range"),
            [str(xm), "x_m"],
        )
    )
    huge = root / "huge-cell.csv"
    huge.write_text(BASE_TRAJECTORY.read_text().replace("0.000000", "1" * 200_000, 1))
    cases.append(
        Case(
            "trajectory-200KB-cell",
            ["check", "{root}/huge-cell.csv"],
            2,
            re.escape(f"{huge}:3: unreadable CSV line (field larger than field limit"),
            [str(huge)],
        )
    )
    nul = root / "nul-trajectory.csv"
    nul.write_bytes(BASE_TRAJECTORY.read_bytes().replace(b"0.000000", b"0.0\x00", 1))
    cases.append(
        Case(
            "trajectory-nul",
            ["check", "{root}/nul-trajectory.csv"],
            2,
            re.escape(f"{nul}:3: contains a NUL byte"),
            [str(nul)],
        )
    )
    big = root / "big-schedule.csv"
    with big.open("wb") as fh:
        fh.write(head.encode())
        fh.truncate(200 * MiB)
    cases.append(
        Case(
            "200MB-schedule",
            [
                "run-schedule",
                "{root}/big-schedule.csv",
                "--layout",
                "{root}/layout.yaml",
                "--dry-run",
            ],
            2,
            re.escape(
                f"{big}: file too large (got 200.0 MiB, expected at most 64.0 MiB for a schedule)"
            ),
            [str(big)],
        )
    )
    bench = root / "bench.csv"
    bench.write_text(BASE_BENCH.read_text())
    cases.append(
        Case(
            "bench-as-tensile",
            ["calibrate", "--tensile", "{root}/bench.csv"],
            2,
            re.escape(f"{bench}:1: this is a bench CSV, not a tensile CSV"),
            [str(bench)],
        )
    )
    cases.append(
        Case(
            "trajectory-as-bench",
            ["calibrate", "{root}/trajectory.csv", "--type", "t"],
            2,
            re.escape(f"{traj}:1: this is a trajectory, not a bench CSV"),
            [str(traj)],
        )
    )
    cases.append(
        Case(
            "schedule-as-bench",
            ["calibrate", "{root}/good-schedule.csv", "--type", "t"],
            2,
            re.escape(f"{good}:1: this is a schedule, not a bench CSV"),
            [str(good)],
        )
    )
    return cases


def make_corpus(root: str | os.PathLike[str]) -> list[Case]:
    """Write the corpus into ``root`` (which must exist) and return its cases."""
    root = Path(root).resolve()
    cases = _layout_cases(root)
    cases += _special_cases(root)
    cases += _csv_cases(root)
    names = [c.name for c in cases]
    assert len(names) == len(set(names)), "duplicate case names"
    return cases


def _run(manifest: Path, only: list[int] | None, timeout_s: float) -> list[dict]:
    """Run cases in this process through the CLI (CliRunner), each under an alarm."""
    from typer.testing import CliRunner

    from iabcli.cli import app

    data = json.loads(manifest.read_text())
    root = Path(data["root"])
    runner = CliRunner()

    def alarm(signum, frame):
        raise TimeoutError(f"case took more than {timeout_s} s")

    signal.signal(signal.SIGALRM, alarm)
    out = []
    for i, raw in enumerate(data["cases"]):
        if only is not None and i not in only:
            continue
        case = Case(**raw)
        t0 = time.perf_counter()
        signal.setitimer(signal.ITIMER_REAL, timeout_s)
        try:
            res = runner.invoke(app, case.resolved(root))
            exc = res.exception
            record = {
                "exit_code": res.exit_code,
                "stdout": res.stdout,
                "stderr": res.stderr,
                "exception": None
                if exc is None or isinstance(exc, SystemExit)
                else f"{type(exc).__name__}: {exc}",
            }
        except TimeoutError as e:
            record = {"exit_code": None, "stdout": "", "stderr": "", "exception": str(e)}
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        record.update(index=i, name=case.name, seconds=time.perf_counter() - t0)
        out.append(record)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dest", nargs="?", type=Path, help="folder to write the corpus into")
    ap.add_argument("--run", type=Path, metavar="MANIFEST", help="run the cases of a manifest")
    ap.add_argument("--only", default=None, help="comma-separated case indices to run")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds per case")
    ap.add_argument("--max-memory-mb", type=int, default=0, help="RLIMIT_AS for this process")
    args = ap.parse_args(argv)
    if args.max_memory_mb:
        limit = args.max_memory_mb * MiB
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    if args.run is not None:
        only = [int(x) for x in args.only.split(",")] if args.only else None
        results = _run(args.run, only, args.timeout)
        usage = resource.getrusage(resource.RUSAGE_SELF)
        json.dump({"results": results, "max_rss_kb": usage.ru_maxrss}, sys.stdout)
        return 0
    if args.dest is None:
        ap.error("give DEST or --run MANIFEST")
    args.dest.mkdir(parents=True, exist_ok=True)
    cases = make_corpus(args.dest)
    manifest = {"root": str(args.dest.resolve()), "cases": [asdict(c) for c in cases]}
    (args.dest / "manifest.json").write_text(json.dumps(manifest, indent=1))
    print(f"wrote {len(cases)} cases to {args.dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
