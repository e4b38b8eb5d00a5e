#!/usr/bin/env python3
"""Can any IAB design meet the bundled clinical requirements? A sweep, written into the docs.

For the paper's eight sites (with and without the bundled foam headrest) the script varies what a
designer can change: dome radius, pressure floor and the skin-pressure limit the hold and the
corrections must respect. Each design is analysed exactly as ``iab analyze`` does (gentlest hold,
holding-stiffness floor, trusted workspace with the friction cones and the skin cap, every claimed
box vertex verified on the nonlinear contact model), and the table reports the verified fraction
of the ±3 mm / ±2° box, the reach along each axis alone, and what binds.

Usage::

    python scripts/feasibility_study.py            # rewrite the table in docs/requirements.md
    python scripts/feasibility_study.py --print    # print it only
    python scripts/feasibility_study.py --check    # exit 1 if the docs' table is stale (CI)

The table sits between ``<!-- feasibility:begin -->`` and ``<!-- feasibility:end -->``.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from iabcli.analysis import analyze_mechanism  # noqa: E402
from iabcli.grasp.requirements import DEFAULT_REQUIREMENTS  # noqa: E402
from iabcli.layout import load_layout  # noqa: E402
from iabcli.layout.model import build_mechanism  # noqa: E402
from iabcli.units import PSI_PA  # noqa: E402

DOC = ROOT / "docs" / "requirements.md"
BEGIN, END = "<!-- feasibility:begin -->", "<!-- feasibility:end -->"

#: (label, layout, dome radius [mm], floor [kPa], max [kPa], skin limit [kPa] or None = none)
CASES = [
    ("paper layout as bundled", "paper-8iab", None, 3 * PSI_PA / 1e3, 15 * PSI_PA / 1e3, 10.0),
    ("paper layout, no skin limit", "paper-8iab", None, 3 * PSI_PA / 1e3, 15 * PSI_PA / 1e3,
     None),
    ("paper layout, 0.7 kPa floor", "paper-8iab", None, 0.7, 15 * PSI_PA / 1e3, 10.0),
    ("paper sites, 35 mm domes", "paper-8iab", 35.0, 0.7, 3 * PSI_PA / 1e3, 10.0),
    ("paper sites, 45 mm domes", "paper-8iab", 45.0, 0.7, 3 * PSI_PA / 1e3, 10.0),
    ("paper sites, 45 mm domes, 20 kPa skin", "paper-8iab", 45.0, 0.7, 3 * PSI_PA / 1e3, 20.0),
    ("paper sites, 45 mm domes, no skin limit", "paper-8iab", 45.0, 0.7, 3 * PSI_PA / 1e3, None),
    ("headrest layout as bundled", "headrest-8iab", None, 1 * PSI_PA / 1e3, 15 * PSI_PA / 1e3,
     10.0),
    ("headrest, 0.7 kPa floor", "headrest-8iab", None, 0.7, 15 * PSI_PA / 1e3, 10.0),
    ("headrest, 45 mm domes", "headrest-8iab", 45.0, 0.7, 3 * PSI_PA / 1e3, 10.0),
    ("headrest, 45 mm domes, no skin limit", "headrest-8iab", 45.0, 0.7, 3 * PSI_PA / 1e3, None),
]  # fmt: skip


def _design_text(layout: str, radius_mm: float | None, floor_kpa: float, max_kpa: float) -> str:
    text = (ROOT / "mechanisms" / f"{layout}.yaml").read_text(encoding="utf-8")
    if radius_mm is not None:
        text = re.sub(r"radius: [0-9.]+ cm", f"radius: {radius_mm / 10:g} cm", text)
    text = re.sub(r"(?m)^  min: .*$", f"  min: {floor_kpa:.4f} kPa", text, count=1)
    text = re.sub(r"(?m)^  max: .*$", f"  max: {max_kpa:.4f} kPa", text, count=1)
    return text


def evaluate(case: tuple) -> dict:
    label, layout, radius_mm, floor_kpa, max_kpa, skin_kpa = case
    text = _design_text(layout, radius_mm, floor_kpa, max_kpa)
    # the layout refers to nothing outside itself, so a temporary copy builds the same mechanism
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{layout}.yaml"
        path.write_text(text, encoding="utf-8")
        mech = build_mechanism(load_layout(path))
    req = mech.requirements if mech.requirements is not None else DEFAULT_REQUIREMENTS
    req = replace(req, skin_pressure_max_pa=np.inf if skin_kpa is None else skin_kpa * 1e3)
    g = analyze_mechanism(replace(mech, requirements=req)).grasp
    op, reach, ver = g.operating, g.reach, g.verification
    row = {"label": label, "feasible": bool(op.feasible)}
    row["peak_skin_kpa"] = float(np.max(op.skin_pressure_pa)) / 1e3
    row["squeeze"] = op.squeeze_n / (mech.head_mass_kg * 9.80665)
    if reach is None:
        row.update(box=0.0, verified="—", axis="—", limited="no hold: " + op.reason[:60])
        return row
    verified = ver is not None and ver.all_reached
    row["box"] = float(reach.fraction)
    half = np.minimum(req.box_minus, req.box_plus)
    row["box_mm"] = row["box"] * float(np.min(half[:3])) * 1e3
    row["box_deg"] = row["box"] * float(np.degrees(np.min(half[3:])))
    row["verified"] = "—" if ver is None else f"{int(np.sum(ver.reached))}/{ver.reached.size}"
    rel = np.minimum(reach.axis_minus, reach.axis_plus) / np.maximum(
        np.minimum(req.box_minus, req.box_plus), 1e-12
    )
    k = int(np.argmin(rel))
    names = ["x", "y", "z", "rx", "ry", "rz"]
    t = np.minimum(reach.axis_minus[:3], reach.axis_plus[:3]) * 1e3
    r = np.degrees(np.minimum(reach.axis_minus[3:], reach.axis_plus[3:]))
    row["axis"] = f"{t.min():.2f} mm / {r.min():.2f}° (worst {names[k]})"
    row["limited"] = reach.limited_by.split(";")[0]
    row["verified_ok"] = verified
    return row


def table(rows: list[dict]) -> str:
    head = (
        "| design | hold peak skin (kPa) | squeeze (×) | box fraction | vertices verified "
        "| shortest single-axis reach | limited by |\n|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['peak_skin_kpa']:.1f} | {r['squeeze']:.2f} | {r['box']:.2g} "
            f"| {r['verified']} | {r['axis']} | {r['limited']} |"
        )
    best = max(rows, key=lambda r: r["box"] if r.get("verified_ok") else -1.0)
    lines.append("")
    lines.append(
        f"Best verified joint box: {best['box']:.2g} of the box, ±{best['box_mm']:.2g} mm / "
        f"±{best['box_deg']:.2g}° in all six axes at once ({best['label']})."
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--print", action="store_true", help="print the table, do not edit docs")
    ap.add_argument("--check", action="store_true", help="exit 1 if the docs' table is stale")
    args = ap.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    rows = [evaluate(c) for c in CASES]
    out = table(rows)
    if args.print:
        print(out)
        return 0
    doc = DOC.read_text(encoding="utf-8")
    if BEGIN not in doc or END not in doc:
        raise SystemExit(f"{DOC}: no {BEGIN} … {END} block")
    pre, rest = doc.split(BEGIN, 1)
    old, post = rest.split(END, 1)
    if args.check:
        if old.strip() != out.strip():
            print(f"stale: {DOC.relative_to(ROOT)}: the feasibility table (run this script)")
            return 1
        return 0
    DOC.write_text(pre + BEGIN + "\n" + out + "\n" + END + post, encoding="utf-8")
    print(f"updated {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
