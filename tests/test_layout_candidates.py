"""Candidates files: the bundled set loads; bad ones get one exact line and exit 2."""

from __future__ import annotations

import json

import pytest
from conftest import MECHANISMS
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.layout.candidates import REGIONS, load_candidates

runner = CliRunner()
BASE_PATH = MECHANISMS / "candidates" / "head-24.yaml"
BASE = BASE_PATH.read_text()


def _line(text, marker, nth=1):
    hits = [i for i, line in enumerate(text.splitlines(), 1) if marker in line]
    return hits[nth - 1]


def test_bundled_candidates():
    loaded = load_candidates(BASE_PATH)
    c = loaded.candidates
    assert len(c.sites) >= 24
    assert {"occiput", "neck", "temple", "forehead", "chin", "vertex"} <= {
        s.region for s in c.sites
    }
    by_id = {s.id: s for s in c.sites}
    for s in c.sites:
        if s.mirror:
            assert by_id[s.mirror].mirror == s.id
            assert by_id[s.mirror].mount_m[0] == pytest.approx(-s.mount_m[0], abs=1e-6)
    result = runner.invoke(app, ["check", str(BASE_PATH)])
    assert result.exit_code == 0, result.output
    assert "candidates 'head-24': 24 sites in 7 regions" in result.stdout


BAD = [
    (
        "mirror-missing",
        ("mirror: neck-low-R", "mirror: neck-low-X"),
        ("mirror: neck-low-X", 1),
        "sites[0].mirror",
        "mirror partner 'neck-low-X' is not a site (expected one of the site ids)",
    ),
    (
        "region-unknown",
        ("region: chin", "region: elbow"),
        ("region: elbow", 1),
        None,
        f"unknown region 'elbow' (expected one of: {', '.join(REGIONS)})",
    ),
    (
        "count-empty",
        ("  min: 6\n  max: 10", "  min: 9\n  max: 7"),
        ("min: 9", 1),
        "count.min",
        "empty count range (got min 9 > max 7)",
    ),
    (
        "count-too-large",
        ("  max: 10\nsizes", "  max: 30\nsizes"),
        ("max: 30", 1),
        "count.max",
        "count range larger than the sites (got max 30, expected at most 24 sites)",
    ),
    (
        "radius-range-empty",
        ("radius: {min: 2.25 cm, max: 3.5 cm}", "radius: {min: 3.5 cm, max: 2.25 cm}"),
        ("radius: {min: 3.5 cm", 1),
        "sizes.radius.min",
        "empty range (got min 0.035 m > max 0.0225 m)",
    ),
    (
        "unknown-key",
        ("objective: sigma_min", "objective: sigma_min\nfavourite: 3"),
        ("favourite", 1),
        "favourite",
        None,
    ),
    (
        "unknown-objective",
        ("objective: sigma_min", "objective: beauty"),
        ("objective: beauty", 1),
        "objective",
        None,
    ),
    (
        "unknown-dof",
        ("dofs: [x, y, z, rx, ry, rz]", "dofs: [x, y, w]"),
        ("dofs: [x, y, w]", 1),
        "requirements.dofs[2]",
        None,
    ),
]


@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_candidates(tmp_path, case):
    _, (old, new), (marker, nth), key, message = case
    assert old in BASE
    text = BASE.replace(old, new, 1)
    path = tmp_path / "c.yaml"
    path.write_text(text)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 2, result.output
    line = _line(text, marker, nth)
    lines = result.stderr.splitlines()
    if len(lines) > 1:  # every problem listed, then a count line
        assert lines[-1] == f"{path}: {len(lines) - 1} errors"
    first = lines[0]
    assert first.startswith(f"{path}:{line}: ")
    if key:
        assert first.startswith(f"{path}:{line}: {key}: ")
    if message:
        assert first.endswith(message)


def test_mirror_not_reciprocal(tmp_path):
    text = BASE.replace("    mirror: neck-low-L\n", "    mirror: neck-high-L\n", 1)
    path = tmp_path / "c.yaml"
    path.write_text(text)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 2
    assert "does not name" in result.stderr or "not mirror images" in result.stderr


def test_candidates_schema():
    result = runner.invoke(app, ["schema", "candidates"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert schema["title"] == "iab candidates"
    assert "sites" in schema["required"]
