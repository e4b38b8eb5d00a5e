"""``iab analyze`` and ``iab manipulability report`` end to end on the bundled layouts."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import MECHANISMS
from typer.testing import CliRunner, Result

from iabcli.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def paper_json():
    result = runner.invoke(app, ["analyze", str(MECHANISMS / "paper-8iab.yaml"), "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_json_keys_issue_2_and_4(paper_json):
    d = paper_json
    for key in (
        "contacts",
        "rank_G",
        "force_closure",
        "force_closure_margin",
        "null_space_dim",
        "grasp_classes",
        "operating_point",
        "manipulability",
        "internal_forces",
        "wrench_capacity",
        "workspace",
    ):
        assert key in d
    for key in ("pressures_kpa", "contact_forces_n", "feasible"):
        assert key in d["operating_point"]
    for key in (
        "translational_semi_axes_mm",
        "rotational_semi_axes_deg",
        "yoshikawa",
        "condition_number",
        "uncontrollable_dofs",
    ):
        assert key in d["manipulability"]
    for key in ("controllable_dim", "squeeze_feasible", "squeeze_margin"):
        assert key in d["internal_forces"]
    assert {"id", "point_m", "normal", "standoff_m"} <= set(d["contacts"][0])


def test_contacts_lie_on_the_rays_and_the_ellipsoid(paper_json):
    from iabcli.layout import load_layout

    L = load_layout(MECHANISMS / "paper-8iab.yaml").layout
    semi = np.array(L.head.semi_axes_m)
    for iab, c in zip(L.iabs, paper_json["contacts"], strict=False):
        p = np.array(c["point_m"])
        # on the ellipsoid surface
        assert np.sum((p / semi) ** 2) == pytest.approx(1.0, abs=1e-8)
        # on the ray mount + s axis
        np.testing.assert_allclose(
            np.array(iab.mount_m) + c["standoff_m"] * np.array(iab.axis), p, atol=1e-8
        )
        # inward normal = -gradient direction
        n = -(p / semi**2) / np.linalg.norm(p / semi**2)
        np.testing.assert_allclose(c["normal"], n, atol=1e-8)


def test_paper_layout_holds_the_head_in_equilibrium(paper_json):
    """The paper's 8-IAB layout holds a 5 kg head within 3-15 psi; forces balance gravity."""
    from iabcli.grasp.matrix import grasp_matrix
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_contacts

    d = paper_json
    op = d["operating_point"]
    assert op["feasible"] is True
    p = np.array(list(op["pressures_kpa"].values())) * 1e3
    assert np.all(p >= 3 * 6894.757 - 1e-6) and np.all(p <= 15 * 6894.757 + 1e-6)
    loaded = load_layout(MECHANISMS / "paper-8iab.yaml")
    contacts = build_contacts(loaded)
    g = grasp_matrix(contacts.points_m, contacts.frames, "soft-finger")
    f = np.concatenate([op["contact_forces_n"][i] for i in contacts.ids])
    gravity = np.array([0, 0, -5.0 * 9.80665, 0, 0, 0])
    np.testing.assert_allclose(g @ f + gravity, 0.0, atol=1e-3 * 49.0)
    assert all(u <= 1.0 for u in op["cone_utilisation"].values())
    assert d["rank_G"] == 6 and d["force_closure"] is True
    assert d["manipulability"]["uncontrollable_dofs"] == []


def test_mirror_symmetry_of_the_paper_layout(paper_json):
    """The layout is symmetric in x -> -x. The gentlest hold minimises the peak skin pressure,
    so the pairs at the peak are equal; below the peak the optimum is flat (only a 1e-3 pull
    to the floor separates solutions), so the other pairs agree only to a few per cent."""
    p = paper_json["operating_point"]["pressures_kpa"]
    peak = max(p.values())
    for name in ("neck", "occiput", "forehead", "chin"):
        left, right = p[f"{name}-L"], p[f"{name}-R"]
        if max(left, right) >= peak * (1 - 1e-4):
            assert left == pytest.approx(right, rel=1e-3)
        assert left == pytest.approx(right, rel=0.05)


def test_human_summary_default_layout():
    result = runner.invoke(app, ["analyze"])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("layout 'paper-8iab'")
    assert "force closure: yes" in result.stdout
    assert "operating point (peak skin pressure; holds the 5 kg head):" in result.stdout
    # the verdict table: every requirement with pass/FAIL, and the overall statement
    for row in ("sustained skin pressure", "squeeze Σ F_n / weight", "correction box fraction"):
        assert row in result.stdout
    assert "does NOT meet the requirements: sustained skin pressure " in result.stdout


def test_report_files_and_metrics_match_analyze(tmp_path, paper_json):
    out = tmp_path / "rep"
    result = runner.invoke(
        app, ["manipulability", "report", str(MECHANISMS / "paper-8iab.yaml"), "-o", str(out)]
    )
    assert result.exit_code == 0, result.output
    for name in (
        "index.html",
        "report.md",
        "metrics.json",
        "layout-3d.png",
        "ellipsoids-3d.png",
        "ellipsoids-planes.png",
        "singular-values.png",
        "contact-forces.png",
        "pressures.png",
        "wrench-capacity.png",
        "workspace.png",
        "tradeoff.png",
    ):
        path = out / name
        assert path.is_file(), name
        assert path.stat().st_size > 5000, name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics == paper_json
    html = (out / "index.html").read_text()
    assert html.count("data:image/png;base64,") == 9
    md = (out / "report.md").read_text()
    for heading in (
        "## Requirements",
        "## Ellipsoid against verified reach",
        "## Gentleness against correction authority",
    ):
        assert heading in md
    assert 'src="http' not in html  # self-contained


def test_bad_layout_exit_2_no_report(tmp_path):
    bad = (MECHANISMS / "paper-8iab.yaml").read_text().replace("mass: 5 kg", "mass: -5 kg")
    path = tmp_path / "bad.yaml"
    path.write_text(bad)
    out = tmp_path / "rep"
    result = runner.invoke(app, ["manipulability", "report", str(path), "-o", str(out)])
    assert result.exit_code == 2
    assert result.stderr.startswith(f"{path}:")
    assert not out.exists()


def test_infeasible_operating_point_names_the_iab(tmp_path, monkeypatch):
    """An IAB too far from the head to touch within the pressure limits makes holding infeasible."""
    lines = (MECHANISMS / "paper-8iab.yaml").read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if "id: chin-R" in line)
    assert lines[i + 2].lstrip().startswith("mount:")
    lines[i + 2] = "    mount: [-150 mm, -150 mm, 100 mm]"
    path = tmp_path / "far.yaml"
    path.write_text("\n".join(lines) + "\n")
    result, d = analyze_text_and_record(monkeypatch, path)
    assert d["operating_point"]["feasible"] is False
    assert "IAB(s) 'chin-R' cannot keep a normal force" in d["operating_point"]["reason"]
    assert d["manipulability"] is None
    text = result.stdout
    assert "operating point: INFEASIBLE — IAB(s) 'chin-R' cannot keep a normal force" in text


def analyze_text_and_record(monkeypatch, path) -> tuple[Result, dict]:
    """One text ``iab analyze`` run feeding two checks: its result, and the record the command
    formatted, captured on its way to the formatter and read back through the JSON that
    ``--json`` prints."""
    import sys

    from iabcli.cli._app import to_json

    module = sys.modules["iabcli.cli.analyze"]
    formatted: list[dict] = []
    summary_text = module.summary_text

    def capture(record: dict) -> str:
        formatted.append(record)
        return summary_text(record)

    monkeypatch.setattr(module, "summary_text", capture)
    text = runner.invoke(app, ["analyze", str(path)])
    assert text.exit_code == 0, text.output
    assert len(formatted) == 1
    return text, json.loads(to_json(formatted[0]))


def test_a_hold_stiffened_for_the_stiffness_floor_says_so_with_the_records_floor(monkeypatch):
    text, rec = analyze_text_and_record(monkeypatch, MECHANISMS / "headrest-8iab.yaml")
    hold = rec["requirements"]["hold"]
    assert hold["floor_raised"] and hold["stiffness_attainable"]
    floor = max(hold["floor_kpa"])
    iabs = [c["id"] for c in rec["contacts"] if c["kind"] == "iab"]
    held = min(rec["operating_point"]["pressures_kpa"][i] for i in iabs)
    assert held == pytest.approx(floor, rel=1e-3)  # the hold sits on its raised floor
    assert (
        "operating point (peak skin pressure, IAB floor raised to "
        f"{floor:.2f} kPa for the holding stiffness; holds the 5 kg head):"
    ) in text.stdout
