"""``iab calibrate``: the bundled example bench file, the YAML entry, corrupt CSVs."""

from __future__ import annotations

import json
import warnings

import pytest
import yaml
from typer.testing import CliRunner

from iabcli.cli import app

runner = CliRunner()
warnings.filterwarnings("ignore", category=RuntimeWarning)


def test_example_bench_fit_writes_a_loadable_type(tmp_path, mechanisms):
    out = tmp_path / "type.yaml"
    plot = tmp_path / "fit.png"
    r = runner.invoke(
        app,
        [
            "calibrate",
            str(mechanisms / "bench" / "dome-275-bench.csv"),
            "--type",
            "dome-275-cal",
            "-o",
            str(out),
            "--plot",
            str(plot),
            "--json",
        ],
    )
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    # generated from Ogden mu = 34767.7 Pa, alpha = 2.8584, C4 = 1 MPa with noise
    assert d["params"]["mu"][0] == pytest.approx(34767.7, rel=0.06)
    assert d["params"]["alpha"][0] == pytest.approx(2.8584, rel=0.04)
    assert d["ring_c4_pa"] == pytest.approx(1.0e6, rel=0.2)
    assert d["r2_height"] > 0.999 and d["r2_force"] > 0.995
    assert d["rmse_height_m"] < 0.5e-3 and d["rmse_force_n"] < 3.0
    assert set(d["std_errors"]) == {"mu", "alpha", "ring_c4"}
    assert all(v > 0 for v in d["std_errors"].values())
    assert plot.stat().st_size > 1000
    doc = yaml.safe_load(out.read_text())
    from iabcli.layout.schema import IabType, Material
    from iabcli.mechanics.energies import make_energy

    t = IabType.model_validate(doc["iab_types"]["dome-275-cal"])
    m = Material.model_validate(doc["materials"][t.material])
    assert t.radius_m == pytest.approx(0.0275) and t.ring_c4_pa == pytest.approx(
        d["ring_c4_pa"], rel=1e-5
    )
    assert make_energy(m.model, m.params()).shear_modulus_pa > 0
    assert "dome-275-bench.csv" in m.source
    # the entry drops into a layout
    from iabcli.layout import load_layout

    lay = yaml.safe_load((mechanisms / "minimal-6iab.yaml").read_text())
    lay["iab_types"].update(doc["iab_types"])
    lay.setdefault("materials", {}).update(doc["materials"])
    for iab in lay["iabs"]:
        iab["type"] = "dome-275-cal"
    path = tmp_path / "layout.yaml"
    path.write_text(yaml.safe_dump(lay, sort_keys=False))
    loaded = load_layout(path)
    assert loaded.layout.iab_types["dome-275-cal"].ring_c4_pa == pytest.approx(
        d["ring_c4_pa"], rel=1e-5
    )


@pytest.mark.parametrize(
    "text,message",
    [
        (
            "pressure_kpa,apex_height_mm\n10,abc\n",
            "{f}:2: apex_height_mm: not a number (got 'abc')",
        ),
        (
            "# c\npressure_kpa,height\n",
            "{f}:2: height: unknown column (expected some of: pressure_kpa, "
            "pressure_pa, pressure_psi, apex_height_mm, apex_height_m, standoff_mm, standoff_m, force_n)",
        ),
        ("pressure_kpa,apex_height_mm\n10,5\n20\n", "{f}:3: row: expected 2 cells (got 1)"),
        (
            "pressure_kpa,apex_height_mm\n-10,5\n",
            "{f}:2: pressure_kpa: must be positive (got -10; gauge pressure of the test)",
        ),
        (
            "pressure_kpa,apex_height_mm,standoff_mm,force_n\n10,5,,\n20,,10,\n",
            "{f}:3: force_n: missing (a contact row needs both a standoff and a force)",
        ),
        (
            "pressure_kpa,apex_height_mm,standoff_mm,force_n\n10,5,10,3\n",
            "{f}:2: apex_height_mm: a row holds either an apex height or a standoff and force, not both",
        ),
        (
            "pressure_kpa,standoff_mm\n10,5\n",
            "{f}:1: header: missing column force_n (standoff and force come together)",
        ),
        ("pressure_kpa,apex_height_mm\n", "{f}:1: header: no measurement rows after the header"),
        (
            "# only comments\n",
            "{f}:1: header: no header line (expected e.g. pressure_kpa,"
            "apex_height_mm,standoff_mm,force_n)",
        ),
        (
            "apex_height_mm\n5\n",
            "{f}:1: header: missing a pressure column (expected pressure_kpa, "
            "pressure_pa or pressure_psi)",
        ),
        (
            "pressure_kpa,apex_height_mm\n10,5\n",
            "{f}: 1 measurement rows cannot determine 3 parameters (expected at least 4)",
        ),
    ],
)
def test_corrupt_csv_one_line_exit_2(tmp_path, text, message):
    f = tmp_path / "bench.csv"
    f.write_text(text)
    out = tmp_path / "never.yaml"
    r = runner.invoke(app, ["calibrate", str(f), "--type", "t", "-o", str(out)])
    assert r.exit_code == 2
    assert r.stderr.strip() == message.format(f=str(f))
    assert not out.exists()


def test_missing_file_and_bad_options(tmp_path, mechanisms):
    r = runner.invoke(app, ["calibrate", str(tmp_path / "none.csv"), "--type", "t"])
    assert r.exit_code == 2 and r.stderr.strip() == f"{tmp_path / 'none.csv'}: file not found"
    bench = str(mechanisms / "bench" / "dome-275-bench.csv")
    r = runner.invoke(app, ["calibrate", bench, "--type", "t", "--model", "gent"])
    assert r.exit_code == 2
    assert r.stderr.strip() == (
        "--model: unknown model 'gent' (expected one of neo-hookean, mooney-rivlin, yeoh, ogden)"
    )
    r = runner.invoke(app, ["calibrate", bench, "--type", "t", "--thickness", "-1 mm"])
    assert r.exit_code == 2 and r.stderr.strip() == "--thickness: expected a value > 0 (got -1 mm)"


# ---------------------------------------------------------------------------- tensile mode
from pathlib import Path  # noqa: E402

TENSILE = Path(__file__).parent / "data" / "materials"
DS10 = TENSILE / "dragon-skin-10-medium-tensile.csv"
ECO = TENSILE / "ecoflex-00-30-tensile.csv"


def test_tensile_yeoh_fit_writes_a_material_a_layout_can_use(tmp_path, mechanisms):
    out = tmp_path / "mat.yaml"
    plot = tmp_path / "fit.png"
    r = runner.invoke(
        app,
        [
            "calibrate",
            "--tensile",
            str(ECO),
            "--model",
            "yeoh",
            "--max-strain",
            "6",
            "--name",
            "eco-cal",
            "-o",
            str(out),
            "--plot",
            str(plot),
            "--json",
        ],
    )
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    # the values measured in tests/test_mechanics_calibration.py (same fit)
    assert d["params"]["c10"] == pytest.approx(7954.5029, abs=0.1)
    assert d["params"]["c20"] == pytest.approx(86.650796, abs=0.005)
    assert d["params"]["c30"] == pytest.approx(-0.1780470, abs=1e-4)
    assert d["std_errors"]["c10"] == pytest.approx(10.442, rel=1e-3)
    assert d["r2"] > 0.9999 and d["n_points"] == 262 and d["n_rows"] == 705
    assert d["valid_for_inflation"] is True and d["invalid_reason"] is None
    assert d["format"] == "srmd" and d["max_strain"] == 6.0 and d["output"] == str(out)
    assert d["tensile_sha256"].startswith("34c00bcc55c401e2")
    assert plot.stat().st_size > 1000
    doc = yaml.safe_load(out.read_text())
    assert list(doc) == ["materials"] and list(doc["materials"]) == ["eco-cal"]
    from iabcli.layout.schema import Material

    m = Material.model_validate(doc["materials"]["eco-cal"])
    assert m.model == "yeoh" and m.c10 == pytest.approx(7954.5029, rel=1e-5)
    assert "ecoflex-00-30-tensile.csv" in m.source and "engineering strain <= 6" in m.source
    assert "fit_uniaxial" in m.source and "ODbL" in m.source and "c30 = -0.178047" in m.source
    from iabcli.layout import load_layout

    lay = yaml.safe_load((mechanisms / "minimal-6iab.yaml").read_text())
    lay.setdefault("materials", {}).update(doc["materials"])
    for t in lay["iab_types"].values():
        t["material"] = "eco-cal"
    path = tmp_path / "layout.yaml"
    path.write_text(yaml.safe_dump(lay, sort_keys=False))
    loaded = load_layout(path)
    assert loaded.layout.materials["eco-cal"].params()["c20"] == pytest.approx(86.6508)


def test_tensile_ogden_text_report_and_default_name(tmp_path):
    r = runner.invoke(app, ["calibrate", "--tensile", str(DS10), "--max-strain", "3"])
    assert r.exit_code == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == (f"fitted ogden to {DS10} (131 of 457 points, stretch 1.045 to 4)")
    assert lines[1].split() == ["mu", "34767.7", "Pa", "+-", "529"]
    assert lines[2].split() == ["alpha", "2.8584", "+-", "0.0125"]
    assert lines[3] == "  nominal stress: RMSE 6.044 kPa, R^2 0.99787"
    assert lines[4] == "  valid for inflation: yes"
    doc = yaml.safe_load("\n".join(lines[6:]))
    mat = doc["materials"]["dragon-skin-10-medium-tensile-ogden"]
    # the bundled dragon-skin-10-ogden constants
    assert mat["mu"] == [34767.7] and mat["alpha"] == [2.8584] and mat["density"] == 1070.0
    # a plain CSV with two Ogden terms
    lam = [1.0 + 0.1 * i for i in range(1, 40)]
    from iabcli.mechanics.calibration import uniaxial_nominal_stress_pa
    from iabcli.mechanics.energies import make_energy

    e = make_energy("ogden", {"mu": [30000.0, 150.0], "alpha": [2.0, 6.0]})
    f = tmp_path / "my-curve.csv"
    f.write_text(
        "stretch,nominal_stress_kpa\n"
        + "".join(f"{x!r},{float(uniaxial_nominal_stress_pa(e, x)) / 1e3!r}\n" for x in lam)
    )
    r = runner.invoke(app, ["calibrate", "--tensile", str(f), "--terms", "2", "--json"])
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["material"] == "my-curve-ogden2" and d["format"] == "csv" and d["terms"] == 2
    got = sorted(zip(d["params"]["alpha"], d["params"]["mu"], strict=False))
    assert got[0] == pytest.approx((2.0, 30000.0), rel=1e-5)
    assert got[1] == pytest.approx((6.0, 150.0), rel=1e-4)


def test_tensile_mooney_rivlin_is_reported_invalid_and_nothing_is_written(tmp_path):
    out = tmp_path / "never.yaml"
    plot = tmp_path / "never.png"
    r = runner.invoke(
        app,
        [
            "calibrate",
            "--tensile",
            str(DS10),
            "--model",
            "mooney-rivlin",
            "--max-strain",
            "3",
            "-o",
            str(out),
            "--plot",
            str(plot),
            "--json",
        ],
    )
    assert r.exit_code == 2
    d = json.loads(r.stdout)
    assert d["params"]["c01"] < 0 and d["valid_for_inflation"] is False and d["output"] is None
    assert d["invalid_reason"].startswith("mooney-rivlin C01 = -8.328e+04 Pa < 0")
    assert r.stderr.strip() == (
        f"{DS10}: --model: the mooney-rivlin fit is invalid for "
        f"inflation, no entry written: {d['invalid_reason']}"
    )
    assert not out.exists() and not plot.exists()
    r = runner.invoke(app, ["calibrate", "--tensile", str(DS10), "--model", "mooney-rivlin"])
    assert r.exit_code == 2 and "  valid for inflation: no" in r.stdout
    assert "materials:" not in r.stdout


@pytest.mark.parametrize(
    "args,message",
    [
        (
            ["--tensile", "{d}", "--model", "gent"],
            "--model: unknown model 'gent' (expected one of "
            "neo-hookean, mooney-rivlin, yeoh, ogden)",
        ),
        (
            ["--tensile", "{d}", "--model", "yeoh", "--terms", "2"],
            "--terms: only for --model ogden (got --model yeoh)",
        ),
        (["--tensile", "{d}", "--terms", "4"], "--terms: must be 1 to 3 (got 4)"),
        (["--tensile", "{d}", "--max-strain", "-1"], "--max-strain: expected a value > 0 (got -1)"),
        (
            ["--tensile", "{d}", "--max-strain", "0.05"],
            "{d}: 1 points up to stretch 1.05 cannot "
            "determine 2 constants of ogden (expected at least 3)",
        ),
        (
            ["--tensile", "{d}", "--name", "bad name"],
            "--name: not a valid material name (got 'bad name', expected letters, digits, '_.+-')",
        ),
        (
            ["--tensile", "{d}", "--type", "t"],
            "--type: only with a bench CSV (tensile mode fits the "
            "matrix alone; name its entry with --name)",
        ),
        (
            ["--tensile", "{d}", "--plot", "x.gif"],
            "--plot: unsupported plot format '.gif' (expected .png, .pdf or .svg)",
        ),
        (
            ["{d}", "--tensile", "{d}"],
            "--tensile: give either a bench CSV argument or --tensile FILE, not both",
        ),
        ([], "BENCH: missing a bench CSV argument (or --tensile FILE for a tensile curve)"),
        (["{b}"], "--type: required with a bench CSV (the IAB type entry to write)"),
        (["{b}", "--type", "t", "--max-strain", "3"], "--max-strain: only with --tensile FILE"),
        (["--tensile", "{missing}"], "{missing}: file not found"),
        (["--tensile", "{bad}"], "{bad}:2: nominal_stress_kpa: not a number (got 'x')"),
    ],
)
def test_tensile_bad_input_one_line_exit_2(tmp_path, mechanisms, args, message):
    bad = tmp_path / "bad.csv"
    bad.write_text("stretch,nominal_stress_kpa\n1.5,x\n")
    names = {
        "d": str(DS10),
        "b": str(mechanisms / "bench" / "dome-275-bench.csv"),
        "missing": str(tmp_path / "none.csv"),
        "bad": str(bad),
    }
    out = tmp_path / "never.yaml"
    r = runner.invoke(app, ["calibrate", *[a.format(**names) for a in args], "-o", str(out)])
    assert r.exit_code == 2, r.stdout
    assert r.stderr.strip() == message.format(**names)
    assert not out.exists()


def test_bench_fit_solver_failure_is_one_line(monkeypatch, mechanisms):
    # the membrane solver fails at the fitted parameters (after a short least-squares run)
    from iabcli.mechanics import calibration
    from iabcli.mechanics.errors import SolverError

    real_lsq = calibration.optimize.least_squares
    done = []

    def short_lsq(*args, **kw):
        out = real_lsq(*args, **{**kw, "max_nfev": 1})
        done.append(True)
        return out

    real_predict = calibration._Forward.predict

    def predict(self, energy, c4):
        if done:
            raise SolverError("membrane contact did not converge (patch iteration)")
        return real_predict(self, energy, c4)

    monkeypatch.setattr(calibration.optimize, "least_squares", short_lsq)
    monkeypatch.setattr(calibration._Forward, "predict", predict)
    bench = str(mechanisms / "bench" / "dome-275-bench.csv")
    r = runner.invoke(app, ["calibrate", bench, "--type", "t", "--json"])
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr.strip() == "iab: membrane contact did not converge (patch iteration)"
