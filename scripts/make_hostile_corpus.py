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
BASE_HEADREST = REPO / "mechanisms" / "headrest-8iab.yaml"
BASE_CANDIDATES = REPO / "mechanisms" / "candidates" / "head-24-headrest.yaml"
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


# --- layouts: (name, old text, new text, key, message regex[, command[, stderr lines]]) --------
# Each row replaces ``old`` by ``new`` in the bundled paper-8iab layout; the refusal must name the
# line where ``new`` starts and the key. ``command`` defaults to ``check``.
_TYPE_275 = "    radius: 2.75 cm\n    thickness: 2.5 mm\n    material: dragon-skin-10\n"
# fmt: off
LAYOUT_MUTATIONS: list[tuple] = [
    ("1e12-psi", "max: 15 psi", "max: 1e12 psi", "pressure.max",
     r"out of range \(got '1e12 psi', expected a pressure <= 999999 Pa\)"),
    ("1e308-kg", "mass: 5 kg", "mass: 1e308 kg", "head.mass",
     r"out of range \(got '1e308 kg', expected a mass <= 100 kg\)"),
    ("1e308-kg-analyze", "mass: 5 kg", "mass: 1e308 kg", "head.mass", r"out of range",
     "analyze --json"),
    ("mass-4000-digits", "mass: 5 kg", "mass: 1" + "0" * 4000, "head.mass",
     r"expected a finite value, got an integer of 4001 digits"),
    ("mass-5000-digits", "mass: 5 kg", "mass: 1" + "0" * 5000, "",
     r"invalid YAML value: Exceeds the limit \(4300 digits\)"),
    ("valve-true", "valve: 1\n", "valve: true\n", "iabs[1].valve",
     r"expected a whole number, got True"),
    ("valve-float", "valve: 1\n", "valve: 1.5\n", "iabs[1].valve",
     r"expected a whole number, got 1.5"),
    ("valve-string", "valve: 1\n", "valve: '1'\n", "iabs[1].valve",
     r"expected a whole number, got '1'"),
    ("valve-negative", "valve: 1\n", "valve: -1\n", "iabs[1].valve",
     r"out of range \(got -1, expected >= 0\)"),
    ("valve-beyond-protocol", "valve: 1\n", "valve: 40\n", "iabs[1].valve",
     r"out of range \(got 40, expected <= 31\)"),
    ("mass-nan", "mass: 5 kg", "mass: .nan", "head.mass", r"expected a finite value"),
    ("mass-binary-tag", "mass: 5 kg", "mass: !!binary aGVsbG8=", "head.mass",
     r"expected a mass, got bytes"),
    ("mass-date", "mass: 5 kg", "mass: 2001-12-14", "head.mass", r"expected a mass, got date"),
    ("radius-inf", "radius: 2.75 cm", "radius: .inf", "iab_types.dome-275.radius",
     r"expected a finite value"),
    ("negative-radius", "radius: 2.75 cm", "radius: -2 cm", "iab_types.dome-275.radius",
     r"must be positive"),
    ("mount-1km", "mount: [47.27 mm,", "mount: [1 km,", "iabs[0].mount",
     r"component 0: out of range"),
    ("mass-wrong-unit", "mass: 5 kg", "mass: 5 m", "head.mass", r"'5 m' is not a mass"),
    ("mass-offset-unit", "mass: 5 kg", "mass: 5 degC", "head.mass", r"'5 degC' is not a mass"),
    ("mass-division", "mass: 5 kg", "mass: 1/0 kg", "head.mass", r"cannot read '1/0 kg' as a mass"),
    ("power-tower", "mass: 5 kg", "mass: 9**9**9 kg", "head.mass",
     r"cannot read '9\*\*9\*\*9 kg' as a mass"),
    ("max-is-a-rate", "max: 15 psi", "max: 100 kPa/s", "pressure.max",
     r"'100 kPa/s' is not a pressure"),
    ("rate-1e9", "max_rate: 10 psi/s", "max_rate: 1e9 psi/s", "pressure.max_rate", r"out of range"),
    ("rate-is-a-pressure", "max_rate: 10 psi/s", "max_rate: 10 kPa", "pressure.max_rate",
     r"'10 kPa' is not a pressure rate"),
    ("ring-negative", "ring_c4: 1.0 MPa", "ring_c4: -1 MPa", "iab_types.dome-275.ring_c4",
     r"must not be negative"),
    ("name-too-long", "name: paper-8iab", "name: " + "n" * 200, "name",
     r"invalid name \(got 'nnn.*expected at most 100 letters"),
    ("id-too-long", "id: neck-L", "id: " + "x" * 100_000, "iabs[0].id",
     r"invalid name \(got 'xxx.*expected at most 64 letters"),
    ("type-collocation-fails", "iab_types:\n",
     "materials:\n  dragon-skin-10:\n    model: neo-hookean\n    mu: 1 Pa\niab_types:\n",
     "iab_types.dome-275", r"IAB type 'dome-275': free inflation: the collocation solver did not",
     "check", 1, "dome-275:"),
    ("type-collocation-fails-analyze", "iab_types:\n",
     "materials:\n  dragon-skin-10:\n    model: neo-hookean\n    mu: 1 Pa\niab_types:\n",
     "iab_types.dome-275", r"IAB type 'dome-275': free inflation", "analyze --json", 1,
     "dome-275:"),
    ("segments-true", "iabs:\n", "pneumatics:\n  line_segments: true\niabs:\n",
     "pneumatics.line_segments", r"expected a whole number, got True"),
    ("flow-true", "iabs:\n", "pneumatics:\n  regulator_flow_l_min: true\niabs:\n",
     "pneumatics.regulator_flow_l_min", r"expected a number, got True"),
    ("gas-stiffness-1", "iabs:\n", "pneumatics:\n  gas_stiffness: 1\niabs:\n",
     "pneumatics.gas_stiffness", r"expected true or false, got 1"),
    ("supply-1e12-psi", "iabs:\n", "pneumatics:\n  supply: 1e12 psi\niabs:\n", "pneumatics.supply",
     r"out of range"),
    ("python-tag", "mass: 5 kg", "mass: !!python/object:os.system x", "",
     r"invalid YAML value: could not determine a constructor for the tag .*python/object"),
    ("python-tag-on-a-mapping", "head:\n", "head: !!python/object:os.system\n", "",
     r"invalid YAML value: unsupported tag .*python/object"),
    ("custom-tag", "mass: 5 kg", "mass: !kg 5", "", r"invalid YAML value"),
    ("set-tag", "mass: 5 kg", "mass: !!set {a, b}", "", r"invalid YAML value: unsupported tag"),
    ("merge-of-a-scalar", "  dome-300:\n", "  dome-300:\n    <<: 5\n", "iab_types.dome-300.<<",
     r"a merge key '<<' needs a mapping"),
    ("duplicate-key", "  mass: 5 kg\n", "  mass: 5 kg\n  mass: 6 kg\n", "head.mass",
     r"duplicate key 'mass'", "check", 1, "  mass: 6 kg"),
    ("tab-indent", "  mass: 5 kg", "\tmass: 5 kg", "", r"invalid YAML"),
    ("yaml-syntax", "semi_axes: [7.5 cm,", "semi_axes: [7.5 cm,,", "", r"invalid YAML"),
    ("complex-key", "  mass: 5 kg", "  ? [a, b]\n  : 5 kg", "head",
     r"mapping keys must be plain names", "check", 1, "  ? [a"),
    ("typo-thickness", "thickness: 2.5 mm", "thicknes: 2.5 mm", "iab_types.dome-275.thicknes",
     r"unknown key; did you mean thickness\?$"),
    ("typo-top-level", "pressure:", "presure:", "presure",
     r"unknown key; did you mean pressure\?$"),
    ("unknown-top-key", "contact:\n", "colour: red\ncontact:\n", "colour",
     r"unknown key \(expected one of: "),
    ("mesh-empty-path", "  shape: ellipsoid\n  semi_axes: [7.5 cm, 10.0 cm, 9.5 cm]\n",
     "  shape: mesh\n  mesh: ''\n", "head.mesh", r"empty mesh path", "check", 1, "  mesh:"),
]
# fmt: on

# the same on the bundled headrest layout: requirements, supports (rows as LAYOUT_MUTATIONS)
_REQ = "  skin_pressure_max: 10 kPa\n"
# fmt: off
HEADREST_MUTATIONS: list[tuple] = [
    ("support-area-power-tower", "area: 80 cm^2", "area: 9**9**9 m^2", "supports[0].area",
     r"cannot read '9\*\*9\*\*9 m\^2' as an area"),
    ("support-area-is-a-length", "area: 80 cm^2", "area: 80 cm", "supports[0].area",
     r"'80 cm' is not an area"),
    ("support-area-huge", "area: 80 cm^2", "area: 1e300 m^2", "supports[0].area",
     r"out of range \(got '1e300 m\^2', expected an area <= 1 m\*\*2\)"),
    ("support-stiffness-huge", "stiffness: 10 kN/m", "stiffness: 1e300 N/m",
     "supports[0].stiffness", r"out of range"),
    ("support-indentation-huge", "indentation: 4.5 mm", "indentation: 1e300 m",
     "supports[0].indentation", r"out of range"),
    ("support-table-2000-rows", "stiffness: 10 kN/m",
     "force_indentation: [" + ", ".join(f"[{i + 1} um, {i} mN]" for i in range(2000)) + "]",
     "supports[0].force_indentation", r"too many rows \(got 2000, expected at most 1000\)"),
    ("support-id-of-an-iab", "id: headrest", "id: neck-L", "supports[0].id",
     r"duplicate contact id 'neck-L' \(first at iabs\[0\]\)"),
    ("supports-201", "supports:\n",
     "supports:\n" + "".join(f"  - {{id: s{i}, mount: [0 mm, 0 mm, -110 mm], axis: [0, 0, 1], "
                             f"radius: 1 cm, stiffness: 1 kN/m, indentation: 1 mm}}\n"
                             for i in range(200)),
     "supports", r"too many items \(got 201, expected at most 16\)", "check", 1, "supports:"),
    ("poses-2000", _REQ,
     _REQ + "  poses: [" + ", ".join(f"{{name: p{i}, couch_pitch: 1 deg}}" for i in range(2000))
     + "]\n",
     "requirements.poses", r"too many items \(got 2000, expected at most 16\)", "check", 1,
     "  poses:"),
    ("skin-limit-huge", "skin_pressure_max: 10 kPa", "skin_pressure_max: 1e300 kPa",
     "requirements.skin_pressure_max", r"out of range"),
    ("squeeze-huge", _REQ, _REQ + "  squeeze_max: 1e308\n", "requirements.squeeze_max",
     r"out of range \(got '1e308', expected a number <= 1000\)", "check", 1, "  squeeze_max"),
    ("hold-force-huge", _REQ, _REQ + "  holding: {min_normal_force: 1e300 N}\n",
     "requirements.holding.min_normal_force", r"out of range", "check", 1, "  holding"),
    ("hold-force-huge-analyze", _REQ, _REQ + "  holding: {min_normal_force: 1e300 N}\n",
     "requirements.holding.min_normal_force", r"out of range", "analyze --json", 1, "  holding"),
    ("box-1e300-m", "{translation: 3 mm, rotation: 2 deg}",
     "{translation: 1e300 m, rotation: 2 deg}", "requirements.correction_box.translation",
     r"out of range"),
    ("disturbance-huge", _REQ, _REQ + "  stiffness: {force: 1e308 N}\n",
     "requirements.stiffness.force", r"out of range", "check", 1, "  stiffness"),
]
# fmt: on

# candidate sets (rows as LAYOUT_MUTATIONS, on the bundled head-24-headrest set)
# fmt: off
CANDIDATE_MUTATIONS: list[tuple] = [
    ("count-true", "  max: 10\n", "  max: true\n", "count.max",
     r"expected a whole number, got True"),
    ("count-float", "  max: 10\n", "  max: 10.0\n", "count.max",
     r"expected a whole number, got 10.0"),
    ("dofs-twice", "dofs: [x, y, z, rx, ry, rz]", "dofs: [x, x]", "requirements.dofs",
     r"lists x more than once"),
    ("area-range-power-tower", "area_range: {min: 60 cm^2, max: 120 cm^2}",
     "area_range: {min: 60 cm^2, max: 9**9**9 m^2}", "supports[0].area_range.max",
     r"cannot read '9\*\*9\*\*9 m\^2' as an area"),
    ("ring-range-huge", "ring_c4: {min: 1.0 MPa, max: 2.0 MPa}",
     "ring_c4: {min: 1.0 MPa, max: 1e300 MPa}", "sizes.ring_c4.max", r"out of range"),
    ("optional-1", "optional: true", "optional: 1", "supports[0].optional",
     r"expected true or false, got 1"),
    ("keep-a-million", "keep: 5", "keep: 1000000", "keep", r"out of range"),
    # a candidate set's name stays short enough for the layout names synthesis derives from it
    ("name-65-chars", "name: head-24-headrest", "name: " + "c" * 65, "name",
     r"invalid name \(got 'ccc.*expected at most 64 letters"),
    ("60-sites-to-screen", "sites:\n", "sites:\n" + "".join(
        f"  - {{id: v{i}, region: vertex, mount: [0 mm, {i} mm, 120 mm], axis: [0, 0, -1]}}\n"
        for i in range(36)),
     "count", r"too many layouts to screen \(6 to 10 IABs of 60 sites: 9\.32e\+10 subsets",
     "check", 1, "count:"),
]
# fmt: on


def _mutation_cases(root: Path, base: str, rows: list[tuple], prefix: str = "") -> list[Case]:
    cases = []
    for name, old, new, key, regex, *rest in rows:
        command = rest[0] if rest else "check"
        lines = rest[1] if len(rest) > 1 else 1
        # the line named: given, or the last line of ``new`` that ``old`` does not have
        fresh = [ln for ln in new.splitlines() if ln and ln not in old.splitlines()]
        marker = rest[2] if len(rest) > 2 else (fresh or [new])[-1]
        text = _replace(base, old, new)
        path = root / f"{prefix}{name}.yaml"
        path.write_text(text)
        at = text.find(marker, text.index(new))  # in or after the new text, else before it
        line = text[: at if at >= 0 else text.index(marker)].count("\n") + 1
        where = re.escape(f"{path}:{line}")
        cases.append(
            Case(
                prefix + name,
                [*command.split(), "{root}/" + path.name],
                2,
                rf"{where}: {re.escape(key) + ': ' if key else ''}{regex}",
                [str(path), key] if key else [str(path)],
                lines,
            )
        )
    return cases


def _layout_cases(root: Path) -> list[Case]:
    base = BASE_LAYOUT.read_text()
    cases = _mutation_cases(root, base, LAYOUT_MUTATIONS)
    cases += _mutation_cases(root, BASE_HEADREST.read_text(), HEADREST_MUTATIONS)
    cases += _mutation_cases(root, BASE_CANDIDATES.read_text(), CANDIDATE_MUTATIONS, "cand-")

    def bad(
        name: str,
        text: str | bytes,
        regex: str,
        line: int | None = None,
        command: str = "check",
        lines: int = 1,
        key: str = "",
    ) -> None:
        path = root / f"{name}.yaml"
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        where = re.escape(str(path)) + (f":{line}" if line else r"(:\d+)?")
        cases.append(
            Case(
                name,
                [*command.split(), "{root}/" + path.name],
                2,
                rf"{where}: {re.escape(key) + ': ' if key else ''}{regex}",
                [str(path), key] if key else [str(path)],
                lines,
            )
        )

    # unbounded parsing
    bomb = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    bomb += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    bad("alias-bomb", "\n".join(bomb) + "\n", r"too many values \(more than 100,000")
    bad("alias-bomb-analyze", "\n".join(bomb) + "\n", r"too many values", command="analyze")
    merge_bomb = ["b0: &b0 {k0: [x, x, x, x, x, x, x, x, x]}"]
    merge_bomb += [
        f"b{i}: &b{i} {{<<: *b{i - 1}, k{i}: [" + ", ".join([f"*b{i - 1}"] * 9) + "]}"
        for i in range(1, 10)
    ]
    bad("merge-key-bomb", "\n".join(merge_bomb) + "\n", r"too many values \(more than 100,000")
    big = root / "big-layout.yaml"
    with big.open("wb") as fh:
        fh.write(base.encode())
        fh.truncate(20 * MiB)  # sparse: 20 MB on stat, no disk used
    for name, cmd in (("20MB-layout", "check"), ("20MB-layout-analyze", "analyze")):
        cases.append(
            Case(
                name,
                [cmd, "{root}/big-layout.yaml"],
                2,
                re.escape(f"{big}: file too large (got 20.0 MiB, expected at most 1.0 MiB"),
                [str(big)],
            )
        )
    bad("deep-flow", "a: " + "[" * 5000 + "]" * 5000 + "\n", r"invalid YAML: .*nesting depth")
    deep = "".join(" " * i + f"k{i}:\n" for i in range(200)) + " " * 200 + "v\n"
    bad("deep-block", deep, r"nested too deeply \(more than 64 levels\)")
    bad(
        "deep-alias",
        "a: &a " + "[" * 40 + "1" + "]" * 40 + "\nb: " + "[" * 40 + "*a" + "]" * 40 + "\n",
        r"nested too deeply",
    )
    nul = base.replace("mass: 5 kg", "mass: 5\x00 kg")
    bad(
        "nul-byte",
        nul.encode(),
        r"contains a NUL byte: a binary file, not text \(expected a layout or a candidate set\)",
        _layout_line(nul, "mass: 5"),
    )
    bad("utf16", base.encode("utf-16"), r"UTF-16 text is not supported")
    latin = base.replace("Fig. 4", "Fig. \xe9")
    bad(
        "latin1",
        latin.encode("latin-1"),
        r"not UTF-8 text \(expected a layout",
        _layout_line(latin, "Fig."),
    )
    bom = "\ufeff" + _replace(base, "mass: 5 kg", "mass: 0 kg").replace("\n", "\r\n")
    bad(
        "bom-crlf-and-bad-mass",
        bom.encode(),
        r"must be positive",
        _layout_line(bom, "mass: 0"),
        key="head.mass",
    )
    bad("empty", "", r"empty document")
    bad("comments-only", "# nothing\n", r"empty document")
    bad("top-level-list", "- 1\n- 2\n", r"expected a YAML mapping at the top level")
    bad("two-documents", base + "---\n" + base, r"expected a single YAML document")
    bad(
        "anchor-in-another-document", "x: &a 1\n---\nmass: *a\n", r"expected a single YAML document"
    )
    three = _replace(base, "mass: 5 kg", "mass: -5 kg")
    three = _replace(three, "friction: 0.5", "friction: lots")
    three = _replace(three, "valve: 3\n", "valve: three\n")
    bad(
        "three-errors",
        three,
        r"must be positive",
        _layout_line(three, "mass: -5"),
        lines=4,
        key="head.mass",
    )
    many = base
    for v in range(8):
        many = _replace(many, f"valve: {v}\n", f"valve: v{v}\n")
    for t in ("dome-275", "dome-300"):
        block = many[many.index(f"  {t}:") :]
        many = many.replace(block, block.replace("thickness: 2.5 mm", "thickness: x", 1), 1)
    for old, new in (
        ("mass: 5 kg", "mass: x"),
        ("min: 3 psi", "min: x"),
        ("friction: 0.5", "friction: x"),
        ("model: soft-finger", "model: x"),
        ("translation: 5 mm", "translation: x"),
        ("rotation: 3 deg", "rotation: x"),
        ("time_constant: 50 ms", "time_constant: x"),
        ("max_rate: 10 psi/s", "max_rate: x"),
    ):
        many = _replace(many, old, new)
    many = many.replace("axis: [", "axis: [x, ")  # 8 four-component axes
    bad(
        "many-errors",
        many,
        r"cannot read 'x' as a mass",
        _layout_line(many, "mass: x"),
        lines=21,
        key="head.mass",
    )
    # head meshes
    (root / "mesh-is-a-folder.stl").mkdir()
    os.mkfifo(root / "mesh-fifo.stl")
    with (root / "mesh-huge.stl").open("wb") as fh:
        fh.truncate(40 * MiB)  # a binary STL of 840,000 triangles: about 800 MB to load
    ellipsoid = "  shape: ellipsoid\n  semi_axes: [7.5 cm, 10.0 cm, 9.5 cm]\n"
    for name, regex in (
        ("mesh-is-a-folder", r"mesh path is a folder, not a file"),
        ("mesh-fifo", r"mesh path is a named pipe \(FIFO\), not a file"),
        ("mesh-huge", r"mesh file too large \(got 40.0 MiB, expected at most 32 MiB\)"),
    ):
        text = _replace(base, ellipsoid, f"  shape: mesh\n  mesh: {name}.stl\n")
        bad(name, text, regex, _layout_line(text, "mesh: "), key="head.mesh")
    types = "".join(
        f"  t{i}:\n    radius: {2 + i / 100} cm\n    thickness: 2.5 mm\n"
        f"    material: dragon-skin-10\n    ring_c4: 1.0 MPa\n"
        for i in range(100)
    )
    bad(
        "100-iab-types",
        _replace(base, "iab_types:\n", "iab_types:\n" + types),
        r"too many entries \(got 102, expected at most 64\)",
        _layout_line(base, "iab_types:"),
        key="iab_types",
    )
    # the wrong kind of file
    cands = root / "candidates.yaml"
    cands.write_text(BASE_CANDIDATES.read_text())
    lay = root / "layout.yaml"
    lay.write_text(base)
    for name, argv, path, what in (
        (
            "candidates-as-layout",
            ["analyze", "{root}/candidates.yaml"],
            cands,
            "this is a candidate set, not a layout",
        ),
        # -q: synth opens its progress bar (a blank stderr line) before it reads the file
        (
            "layout-as-candidates",
            ["synth", "-q", "{root}/layout.yaml"],
            lay,
            "this is a layout, not a candidate set",
        ),
    ):
        cases.append(Case(name, argv, 2, re.escape(f"{path}:1: {what}"), [str(path)]))
    return cases


def _special_cases(root: Path) -> list[Case]:
    """Paths that are not regular files: FIFOs (a read would block forever), devices, a folder,
    a symbolic-link loop, a missing file."""
    os.mkfifo(root / "fifo.yaml")
    os.mkfifo(root / "fifo.csv")
    (root / "folder.yaml").mkdir()
    os.symlink(root / "loop.yaml", root / "loop.yaml")
    schedule = ["run-schedule", "{root}/fifo.csv", "--layout", "{root}/layout.yaml", "--dry-run"]
    rows = [
        (
            "fifo-layout",
            ["check", "{root}/fifo.yaml"],
            "fifo.yaml",
            "is a named pipe (FIFO), not a regular file",
        ),
        ("fifo-analyze", ["analyze", "{root}/fifo.yaml"], "fifo.yaml", "is a named pipe (FIFO)"),
        ("fifo-schedule", schedule, "fifo.csv", "is a named pipe (FIFO)"),
        (
            "dev-zero",
            ["check", "/dev/zero"],
            "/dev/zero",
            "is a character device, not a regular file",
        ),
        ("dev-zero-analyze", ["analyze", "/dev/zero"], "/dev/zero", "is a character device"),
        (
            "folder",
            ["check", "{root}/folder.yaml"],
            "folder.yaml",
            "is a folder, not a regular file",
        ),
        (
            "symlink-loop",
            ["check", "{root}/loop.yaml"],
            "loop.yaml",
            "cannot read file (Too many levels of symbolic links)",
        ),
        ("missing", ["analyze", "{root}/missing.yaml"], "missing.yaml", "file not found"),
    ]
    cases = []
    for name, argv, file, what in rows:
        path = file if file.startswith("/") else str(root / file)
        cases.append(Case(name, argv, 2, re.escape(f"{path}: {what}"), [path]))
    return cases


# --- schedules: (name, body after the header, key, message regex, line[, BOM]) ----------------
# Each is run by ``check --layout`` and ``run-schedule --dry-run``: both must give this line.
_ROW = ",".join(["30"] * 8)
# fmt: off
SCHEDULE_ROWS: list[tuple] = [
    ("rows-0.5ms", f"0,{_ROW}\n0.0005,{_ROW}\n", "t_s", r"row 2: rows 0.5 ms apart", 4),
    ("rows-0.5ms-bom", f"0,{_ROW}\n0.0005,{_ROW}\n", "t_s", r"row 2: rows 0.5 ms apart", 4, True),
    ("time-1e999999999", f"0,{_ROW}\n1e999999999,{_ROW}\n", "t_s", r"row 2: time out of range", 4),
    ("pressure-nan", f"0,{_ROW}\n0.01,{_ROW[:-3]},nan\n", "chin-R", r"row 2: not finite", 4),
    ("pressure-1e12", f"0,{_ROW}\n0.01,{_ROW[:-3]},1e12\n", "chin-R",
     r"row 2: pressure above the layout's maximum", 4),
    ("time-backwards", f"1,{_ROW}\n0.5,{_ROW}\n", "t_s", r"row 2: time does not increase", 4),
    ("time-repeated", f"0,{_ROW}\n0,{_ROW}\n", "t_s", r"row 2: time does not increase", 4),
    ("ramp-too-steep", f"0,{_ROW}\n0.02,{_ROW[:-3]},100\n", "chin-R", r"row 2: ramp too steep", 4),
    ("short-row", f"0,{_ROW}\n0.02,30\n", "neck-R", r"row 2: expected 9 values", 4),
    ("empty-cell", f"0,{_ROW}\n0.02,{_ROW[:-3]},\n", "chin-R", r"row 2: not a number", 4),
]
# fmt: on

# --- trajectories given to iab schedule / iab simulate: (name, text, argv, key, regex, line) ---
_TRAJ_HEAD = "t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n"
_ZERO = ",0,0,0,0,0,0\n"
# fmt: off
TRAJECTORY_ROWS: list[tuple] = [
    ("trajectory-x_m-in-mm", "t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n1,2,0,0,0,0,0\n",
     "schedule {root}/layout.yaml {file} -o {root}/out.csv", "x_m",
     r"translation out of range \(got 2 = 2 m, expected \|x\| <= 100 mm; millimetres need an "
     r"_mm header\)",
     3),
    ("trajectory-x_m-in-mm[check]",
     "t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n1,2,0,0,0,0,0\n", "check {file}", "x_m",
     r"translation out of range", 3),
    ("trajectory-spans-a-million-s", _TRAJ_HEAD + "0" + _ZERO + "1e6" + _ZERO,
     "schedule {root}/layout.yaml {file} -o {root}/out.csv", "t_s",
     r"too long a run \(got 1e\+06 s at 100 Hz = 100,000,000 rows, expected at most 1,000,000",
     None),
    ("closed-loop-spans-a-million-s", _TRAJ_HEAD + "0" + _ZERO + "1e6" + _ZERO,
     "simulate {root}/layout.yaml --closed-loop --trajectory {file}", "t_s", r"too long a run",
     None),
    ("patient-motion-spans-a-million-s", _TRAJ_HEAD + "0" + _ZERO + "1e6" + _ZERO,
     "simulate {root}/layout.yaml --closed-loop --patient-motion {file}", "t_s", r"too long a run",
     None),
    ("trajectory-time-not-increasing", _TRAJ_HEAD + "0" + _ZERO + "1" + _ZERO + "0.5" + _ZERO,
     "check {file}", "t_s", r"time not increasing \(got 0.5 after 1\)", 4),
    ("trajectory-rows-0.1us-apart", _TRAJ_HEAD + "0" + _ZERO + "0.0000001" + _ZERO, "check {file}",
     "t_s", r"time not increasing \(got 0.0000001 after 0\) \(times are compared to the "
     r"microsecond\)", 3),
    ("trajectory-missing-column", "t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg\n0,0,0,0,0,0\n", "check {file}",
     "header", r"missing column\(s\) rz", 1),
    ("trajectory-duplicate-column", "t_s,x_mm,x_mm,z_mm,rx_deg,ry_deg,rz_deg\n0" + _ZERO,
     "check {file}", "x_mm", r"duplicate column for x", 1),
    ("bench-pressure-1e300", "pressure_kpa,apex_height_mm,standoff_mm,force_n\n1e300,18.4,,\n",
     "check {file}", "pressure_kpa", r"out of range \(got 1e300, expected at most 999.999 kPa\)",
     2),
    ("bench-pressure-1e300[calibrate]",
     "pressure_kpa,apex_height_mm,standoff_mm,force_n\n1e300,18.4,,\n", "calibrate {file} --type t",
     "pressure_kpa", r"out of range", 2),
    ("tensile-stress-1e300", "stretch,nominal_stress_kpa\n1,0\n1.5,1e300\n2,1e301\n",
     "calibrate --tensile {file}", "nominal_stress_kpa",
     r"out of range \(got 1e300, expected \|stress\| <= 10 GPa\)", 3),
    ("tensile-stress-1e300[check]", "stretch,nominal_stress_kpa\n1,0\n1.5,1e300\n2,1e301\n",
     "check {file}", "nominal_stress_kpa", r"out of range", 3),
]
# fmt: on

# --- options and output paths: (name, argv, key, regex); {root} as for the files ------------
_INFLATE = "inflate membrane --radius 2.75cm --thickness 2.5mm --material dragon-skin-10"
# fmt: off
OPTION_ROWS: list[tuple] = [
    ("radius-1e308-m", _INFLATE.replace("2.75cm", "1e308m") + " --pressure 1psi", "--radius",
     r"out of range \(got 1e308m, expected at most 1 m\)"),
    ("standoff-1-km", _INFLATE + " --pressure 5psi --standoff 1km", "--standoff", r"out of range"),
    ("workers-100000", "synth -q -j 100000 {root}/candidates.yaml", "--workers",
     r"must be at most 256 \(got 100000\)"),
    ("evaluations-1e9", "synth -q --size-evaluations 1000000000 {root}/candidates.yaml",
     "--size-evaluations", r"must be at most 100,000"),
    ("dask-garbage",
     "synth -q --dask garbage --size-top 0 -o {root}/synth-dask {root}/candidates.yaml", "--dask",
     r"missing port number in address 'garbage'"),
    ("seed-negative",
     "simulate {root}/layout.yaml --closed-loop --trajectory {root}/trajectory.csv --seed -1",
     "--seed", r"must not be negative"),
    ("hysteresis-1e12-psi",
     "simulate {root}/layout.yaml --closed-loop --trajectory {root}/trajectory.csv "
     "--hysteresis 1e12psi",
     "--hysteresis", r"out of range"),
    ("schedule-over-its-trajectory",
     "schedule {root}/layout.yaml {root}/trajectory.csv -o {root}/trajectory.csv", "--output",
     r"is also an input of this command"),
    ("schedule-over-its-layout",
     "schedule {root}/layout.yaml {root}/trajectory.csv -o {root}/layout.yaml", "--output",
     r"is also an input of this command"),
    ("plot-over-the-schedule",
     "schedule {root}/layout.yaml {root}/trajectory.csv -o {root}/s.csv --plot {root}/s.csv",
     "--plot", r"is also given as --output"),
    ("simulate-plot-over-its-schedule",
     "simulate {root}/layout.yaml {root}/good-schedule.csv --plot {root}/good-schedule.csv",
     "--plot", r"is also an input of this command"),
    ("calibrate-over-its-bench", "calibrate {root}/bench.csv --type t -o {root}/bench.csv",
     "--output", r"is also an input of this command"),
    ("report-over-a-file", "manipulability report {root}/layout.yaml -o {root}/bench.csv --force",
     "", r"is a file, not a folder"),
]
# fmt: on


def _csv_cases(root: Path) -> list[Case]:
    from iabcli.layout.loader import file_sha256

    cases: list[Case] = []
    lay = root / "layout.yaml"
    sha = file_sha256(lay)
    ids = "neck-L,neck-R,occiput-L,occiput-R,forehead-L,forehead-R,chin-L,chin-R"
    head = f"# layout: paper-8iab sha256:{sha}\nt_s,{ids}\n"

    def both(name: str, data: bytes, first: str, key: str) -> None:
        path = root / f"{name}.csv"
        path.write_bytes(data)
        for cmd in (
            ["check", "--layout", "{root}/layout.yaml"],
            ["run-schedule", "--layout", "{root}/layout.yaml", "--dry-run", "--json"],
        ):
            named = [str(path), key] if key else [str(path)]
            cases.append(Case(f"{name}[{cmd[0]}]", [*cmd, "{root}/" + path.name], 2, first, named))

    for name, body, key, regex, line, *bom in SCHEDULE_ROWS:
        path = root / f"{name}.csv"
        text = ("\ufeff" if bom else "") + head + body
        both(name, text.encode(), rf"{re.escape(f'{path}:{line}')}: {re.escape(key)}: {regex}", key)
    empty = root / "empty-schedule.csv"
    both("empty-schedule", b"", re.escape(f"{empty}:1: layout: empty file"), "layout")

    traj = root / "trajectory.csv"
    traj.write_text(BASE_TRAJECTORY.read_text())
    good = root / "good-schedule.csv"
    good.write_text(head + f"0,{_ROW}\n0.01,{_ROW}\n")
    bench = root / "bench.csv"
    bench.write_text(BASE_BENCH.read_text())
    (root / "candidates.yaml").write_text(BASE_CANDIDATES.read_text())
    for name, text, argv, key, regex, line in TRAJECTORY_ROWS:
        path = root / f"{name.split('[')[0]}.csv"
        path.write_text(text)
        where = re.escape(str(path) + (f":{line}" if line else ""))
        cases.append(
            Case(
                name,
                argv.replace("{file}", "{root}/" + path.name).split(),
                2,
                rf"{where}: {re.escape(key)}: {regex}",
                [str(path), key],
            )
        )
    for name, argv, key, regex in OPTION_ROWS:
        first = rf"(\S+: )?{re.escape(key)}: {regex}" if key else rf"\S+: {regex}"
        cases.append(Case(name, argv.split(), 2, first, [key] if key else []))
    # the wrong kind of file, and files too large or unreadable as CSV
    for name, argv, path, what in (
        (
            "trajectory-as-schedule",
            [
                "run-schedule",
                "{root}/trajectory.csv",
                "--layout",
                "{root}/layout.yaml",
                "--dry-run",
            ],
            traj,
            "this is a trajectory, not a schedule",
        ),
        (
            "schedule-as-trajectory",
            ["schedule", "{root}/layout.yaml", "{root}/good-schedule.csv", "-o", "{root}/out.csv"],
            good,
            "this is a schedule, not a trajectory",
        ),
        (
            "bench-as-tensile",
            ["calibrate", "--tensile", "{root}/bench.csv"],
            bench,
            "this is a bench CSV, not a tensile CSV",
        ),
        (
            "trajectory-as-bench",
            ["calibrate", "{root}/trajectory.csv", "--type", "t"],
            traj,
            "this is a trajectory, not a bench CSV",
        ),
        (
            "schedule-as-bench",
            ["calibrate", "{root}/good-schedule.csv", "--type", "t"],
            good,
            "this is a schedule, not a bench CSV",
        ),
        (
            "schedule-as-layout",
            ["analyze", "{root}/good-schedule.csv"],
            good,
            "this is a schedule, not a layout",
        ),
        (
            "bench-as-candidates",
            ["synth", "-q", "{root}/bench.csv"],
            bench,
            "this is a bench CSV, not a candidate set",
        ),
    ):
        cases.append(Case(name, argv, 2, re.escape(f"{path}:1: {what}"), [str(path)]))
    huge = root / "huge-cell.csv"
    huge.write_text(BASE_TRAJECTORY.read_text().replace("0.000000", "1" * 200_000, 1))
    nul = root / "nul-trajectory.csv"
    nul.write_bytes(BASE_TRAJECTORY.read_bytes().replace(b"0.000000", b"0.0\x00", 1))
    big = root / "big-schedule.csv"
    with big.open("wb") as fh:
        fh.write(head.encode())
        fh.truncate(200 * MiB)
    for name, argv, first in (
        (
            "trajectory-200KB-cell",
            ["check", "{root}/huge-cell.csv"],
            f"{huge}:3: unreadable CSV line (field larger than field limit",
        ),
        ("trajectory-nul", ["check", "{root}/nul-trajectory.csv"], f"{nul}:3: contains a NUL byte"),
        (
            "200MB-schedule",
            [
                "run-schedule",
                "{root}/big-schedule.csv",
                "--layout",
                "{root}/layout.yaml",
                "--dry-run",
            ],
            f"{big}: file too large (got 200.0 MiB, expected at most 64.0 MiB for a schedule)",
        ),
    ):
        cases.append(Case(name, argv, 2, re.escape(first), [first.split(":")[0]]))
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
