"""``iab synth`` over the wider design space: the pressure floor chosen within the regulator's
bounds, an optional headrest judged with and without, its stiffness within bounds, and
the bound notes.

The IAB force model is the analytic dome (as in test_cli_synth.py): with it the ring stiffness
is fixed (a closed-form stand-in has none), the pressure range is still sized.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator

os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.grasp.actuators import AnalyticDomeActuator

runner = CliRunner()
BUNDLED = Path(__file__).resolve().parent.parent / "mechanisms" / "candidates"
#: Ten sites: left/right pairs of five regions.
TEN = [f"{r}-{side}" for r in ("occiput-low", "forehead", "temple-high", "chin", "neck-high")
       for side in "LR"]  # fmt: skip


@contextlib.contextmanager
def analytic_dome() -> Iterator[None]:
    """The analytic dome as the IAB force model of every layout built meanwhile."""
    import iabcli.layout.model as model

    saved = model.make_actuator
    model.make_actuator = lambda t, m, *a, **k: AnalyticDomeActuator(disc_radius_m=t.radius_m)
    try:
        yield
    finally:
        model.make_actuator = saved


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One synth run of ten head-24-headrest sites (6 IABs, the rank-1 layout sized), with the
    analytic dome as the IAB force model (as test_cli_synth.py)."""
    tmp = tmp_path_factory.mktemp("space")
    d = yaml.safe_load((BUNDLED / "head-24-headrest.yaml").read_text())
    d["name"] = "space"
    d["sites"] = [s for s in d["sites"] if s["id"] in TEN]
    d["count"] = {"min": 6, "max": 6}
    d["keep"] = 1
    del d["supports"][0]["area_range"]  # stiffness bounds only: three sized variants
    path = tmp / "space.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    out = tmp / "rep"
    args = ["synth", str(path), "--json", "-j", "1", "-q", "--size-top", "1", "-o", str(out)]
    # 250 evaluations per start reach the default (400) budget's sized design: the floor and
    # the 5 kN/m headrest both on their lower bounds, so both bound notes are checked present
    # (150 leave the floor inside its range, 40 drop the headrest: only absences checked).
    args += ["--size-evaluations", "250"]
    with analytic_dome():
        result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), out


def test_pressure_floor_is_chosen_within_the_regulator_bounds(run):
    doc, _ = run
    sized = doc["best"][0]["sized"]
    assert 1.0 <= sized["pressure_min_kpa"] <= 20.6843
    assert sized["pressure_max_kpa"] is None  # the ceiling is not a design variable here
    assert sized["ring_c4_mpa"] == [1.0] * 6  # fixed: the analytic dome has no rings
    # the written sized layout holds the chosen floor and loads as a layout
    text = Path(sized["file"]).read_text()
    lay = yaml.safe_load(text[text.index("\n") + 1 :])
    assert lay["pressure"]["min"] == pytest.approx(sized["pressure_min_kpa"] * 1e3, abs=1.0)
    assert {t["ring_c4"] for n, t in lay["iab_types"].items() if n.endswith("-sized")} == {1e6}
    with analytic_dome():  # as the run: no membrane tables for a closed-form stand-in
        result = runner.invoke(app, ["check", sized["file"]])
    assert result.exit_code == 0, result.output


def test_floor_on_its_bound_is_named_exactly_when_it_is_there(run):
    doc, _ = run
    floor = doc["best"][0]["sized"]["pressure_min_kpa"]
    notes = doc["requirements"]["on_bounds"]
    on_lower = floor <= 1.0 + 0.01 * (20.6843 - 1.0)
    on_upper = floor >= 20.6843 - 0.01 * (20.6843 - 1.0)
    assert ("rank 1 sized: pressure floor on the lower bound 1 kPa" in notes) == on_lower
    assert ("rank 1 sized: pressure floor on the upper bound 20.7 kPa" in notes) == on_upper


def test_optional_headrest_is_judged_with_and_without_and_sized_within_bounds(run):
    doc, _ = run
    labels = [d["label"] for d in doc["requirements"]["designs"]]
    for base in ("rank 1", "rank 1 sized"):
        assert f"{base} + headrest" in labels or any(
            lab.startswith(f"{base} + headrest (") for lab in labels
        )
        assert f"{base} no headrest" in labels
    # the headrest of the best design that keeps it at each of {min, geometric mid, max} of
    # its stiffness and area
    grid = [lab for lab in labels if "(headrest " in lab]
    assert sorted(lab[lab.index("(") :] for lab in grid) == [
        "(headrest 10 kN/m)",
        "(headrest 20 kN/m)",
        "(headrest 5 kN/m)",
    ]
    best = doc["requirements"]["designs"][0]["label"]
    notes = [n for n in doc["requirements"]["on_bounds"] if n.startswith(best + ":")]
    if "(headrest " in best:
        want = []
        if "headrest 5 kN/m" in best:
            want.append("headrest stiffness on the lower bound 5 kN/m")
        if "headrest 20 kN/m" in best:
            want.append("headrest stiffness on the upper bound 20 kN/m")
        assert notes == [f"{best}: {w}" for w in want]
    else:
        assert notes == []
