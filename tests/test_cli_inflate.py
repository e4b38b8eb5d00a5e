"""``iab inflate sphere|membrane``: JSON keys, values against the library, one-line errors."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from iabcli.cli import app

PSI = 6894.757293168361
runner = CliRunner()
warnings.filterwarnings("ignore", category=RuntimeWarning)
SPHERE = ["inflate", "sphere", "--inner-radius", "2.75 cm", "--outer-radius", "3 cm"]
MEMBRANE = ["inflate", "membrane", "--radius", "2.75 cm", "--thickness", "2.5 mm"]


def run(args):
    return runner.invoke(app, args)


def test_sphere_json_from_pressure_and_stretch(tmp_path):
    r = run(
        [
            *SPHERE,
            "--c10",
            "36 kPa",
            "--pressure",
            "0.8 psi",
            "--json",
            "--plot",
            str(tmp_path / "p.png"),
        ]
    )
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert {
        "pressure_pa",
        "inner_stretch",
        "outer_stretch",
        "apex_rise_m",
        "limit_pressure_pa",
        "limit_inner_stretch",
    } <= set(d)
    assert d["pressure_pa"] == pytest.approx(0.8 * PSI)
    assert d["apex_rise_m"] == pytest.approx(0.03 * (d["outer_stretch"] - 1))
    assert d["limit_pressure_pa"] > d["pressure_pa"]
    assert (tmp_path / "p.png").stat().st_size > 1000
    back = json.loads(
        run(
            [*SPHERE, "--c10", "36000", "--inner-stretch", str(d["inner_stretch"]), "--json"]
        ).stdout
    )
    assert back["pressure_pa"] == pytest.approx(d["pressure_pa"], rel=1e-9)


def test_sphere_without_limit_reports_null():
    r = run(
        [
            *SPHERE,
            "--material",
            "dragon-skin-10",
            "--c4",
            "1 MPa",
            "--fibre-angle",
            "90 deg",
            "--pressure",
            "15 psi",
            "--json",
        ]
    )
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["limit_pressure_pa"] is None and d["limit_inner_stretch"] is None


@pytest.mark.parametrize(
    "extra,message",
    [
        (
            ["--c10", "36e3", "--pressure", "2 psi"],
            "--pressure: pressure 13789.5 Pa is at or above the limit point 7758.39 Pa (inner stretch "
            "1.422): the shell snaps through, no stable state",
        ),
        (
            ["--c10", "36e3", "--inner-stretch", "0.9"],
            "--inner-stretch: must be >= 1 (inflation only; got 0.9)",
        ),
        (
            ["--c10", "36e3", "--c01", "-1e3", "--inner-stretch", "1.2"],
            "--c01: mooney-rivlin C01 = -1000 Pa < 0 (a uniaxial fit) makes the inflation pressure "
            "negative above an equibiaxial stretch of 6; use C01 >= 0 or a yeoh/ogden fit",
        ),
        (
            ["--material", "unobtainium", "--pressure", "1 psi"],
            "--material: unknown material 'unobtainium' (expected one of: dragon-skin-10, "
            "dragon-skin-10-ogden, dragon-skin-10-sorotoki, ecoflex-00-30)",
        ),
        (
            ["--c10", "36e3", "--pressure", "1 psi", "--inner-stretch", "1.1"],
            "--pressure: give exactly one of --inner-stretch | --pressure (got --inner-stretch, "
            "--pressure)",
        ),
        (
            ["--c10", "36e3", "--pressure", "-1 psi"],
            "--pressure: must not be negative (got -1 psi; pressures are gauge)",
        ),
        (
            ["--c10", "36e3", "--pressure", "1 m"],
            "--pressure: '1 m' is not a pressure (expected units convertible to Pa)",
        ),
    ],
)
def test_sphere_bad_input_one_line_exit_2(extra, message):
    r = run(SPHERE + extra)
    assert r.exit_code == 2
    assert r.stderr.strip() == message


def test_sphere_inner_not_below_outer():
    r = run(
        [
            "inflate",
            "sphere",
            "--inner-radius",
            "3 cm",
            "--outer-radius",
            "2 cm",
            "--c10",
            "1e4",
            "--pressure",
            "1 kPa",
        ]
    )
    assert r.exit_code == 2
    assert r.stderr.strip() == (
        "--outer-radius: outer radius must exceed the inner radius (got 2 cm <= 3 cm)"
    )


def test_membrane_with_standoff_json(tmp_path):
    r = run(
        [
            *MEMBRANE,
            "--material",
            "dragon-skin-10",
            "--pressure",
            "6 psi",
            "--standoff",
            "2 cm",
            "--json",
            "--plot",
            str(tmp_path / "m.png"),
        ]
    )
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    for k in (
        "pressure_pa",
        "pole_stretch",
        "apex_height_m",
        "limit_pressure_pa",
        "contact_radius_m",
        "normal_force_n",
        "normal_stiffness_n_per_m",
        "force_gain_n_per_pa",
    ):
        assert k in d
    assert d["limit_pressure_pa"] is None
    assert d["ring_c4_pa"] == pytest.approx(1e6)
    assert d["normal_force_n"] == pytest.approx(
        d["pressure_pa"] * math.pi * d["contact_radius_m"] ** 2, rel=2e-3
    )
    assert d["normal_stiffness_n_per_m"] > 0 and d["force_gain_n_per_pa"] > 0
    assert (tmp_path / "m.png").exists()
    # the same state by apex height
    r2 = run(
        [
            *MEMBRANE,
            "--material",
            "dragon-skin-10",
            "--apex-height",
            str(d["apex_height_m"]),
            "--json",
        ]
    )
    assert json.loads(r2.stdout)["pressure_pa"] == pytest.approx(d["pressure_pa"], rel=1e-8)


@pytest.mark.parametrize(
    "extra,message",
    [
        (
            ["--material", "dragon-skin-10", "--pressure", "3 psi", "--thickness", "-2 mm"],
            "--thickness: expected a value > 0 (got -2 mm)",
        ),
        (
            ["--c10", "36e3", "--ring-c4", "0", "--pressure", "3 psi"],
            "--pressure: pressure 20684.3 Pa is above the membrane's limit point 12300 Pa (pole stretch "
            "2.187): it snaps through, no stable state",
        ),
        (
            ["--material", "dragon-skin-10", "--pole-stretch", "0.5"],
            "--pole-stretch: must be >= 1 (inflation only; got 0.5)",
        ),
    ],
)
def test_membrane_bad_input_one_line_exit_2(extra, message):
    args = MEMBRANE + extra
    if "--thickness" in extra:
        args = ["inflate", "membrane", "--radius", "2.75 cm", *extra]
    r = run(args)
    assert r.exit_code == 2
    assert r.stderr.strip() == message


def test_bare_numbers_are_si():
    a = json.loads(
        run(
            [
                "inflate",
                "sphere",
                "--inner-radius",
                "0.0275",
                "--outer-radius",
                "0.03",
                "--c10",
                "36000",
                "--pressure",
                "5000",
                "--json",
            ]
        ).stdout
    )
    b = json.loads(run([*SPHERE, "--c10", "36 kPa", "--pressure", "5 kPa", "--json"]).stdout)
    assert a["inner_stretch"] == pytest.approx(b["inner_stretch"], rel=1e-12)


def test_human_summary_mentions_the_limit_point():
    r = run([*SPHERE, "--material", "dragon-skin-10", "--pressure", "0.5 psi"])
    assert r.exit_code == 0
    assert "limit point   5.5594 kPa (0.8063 psi)" in r.stdout
    r = run([*SPHERE, "--material", "dragon-skin-10-sorotoki", "--pressure", "1 psi"])
    assert "limit point   7.9046 kPa (1.146 psi)" in r.stdout


# ---------------------------------------------------------------------------- solver failures
# Every mechanics solver the inflate commands use, driven to failure: one line "iab: ...",
# exit 1, no traceback (issue 12).
def _one_line_runtime_fault(r, starts):
    assert r.exit_code == 1, (r.exit_code, r.stdout, r.stderr)
    err = r.stderr.strip()
    assert "\n" not in err and "Traceback" not in err and r.stdout == ""
    assert err.startswith(f"iab: {starts}"), err


def test_soft_disc_with_stiff_rings_fails_in_one_line():
    r = run(
        [
            "inflate",
            "membrane",
            "--radius",
            "1",
            "--thickness",
            "0.01",
            "--c10",
            "0.5",
            "--pole-stretch",
            "1.2",
        ]
    )
    _one_line_runtime_fault(r, "free inflation: the collocation solver did not start")


def _failing_newton(monkeypatch, fails):
    """Make ClampedMembrane's collocation Newton report no convergence where ``fails(pbar, xc,
    maxit)`` says so (the solution is returned unchanged, the residual norm infinite)."""
    from iabcli.mechanics.membrane import ClampedMembrane

    real = ClampedMembrane._collocate

    def collocate(self, pbar, xc, khead, C, F, tol=1e-10, maxit=40):
        C2, F2, nrm = real(self, pbar, xc, khead, C, F, tol, maxit)
        bad = fails(np.asarray(pbar, float), np.asarray(xc, float), maxit)
        return C2, F2, np.where(bad, np.inf, nrm)

    monkeypatch.setattr(ClampedMembrane, "_collocate", collocate)


CONTACT = [*MEMBRANE, "--material", "dragon-skin-10", "--pressure", "6 psi", "--standoff", "2 cm"]


def test_free_solve_failure_is_one_line(monkeypatch):
    # the branch scan (maxit 25) and its start (tiny pressure) succeed; the solve at 6 psi fails
    _failing_newton(monkeypatch, lambda p, x, it: (it == 40) & (p > 1e-3) & (x == 0))
    _one_line_runtime_fault(run(CONTACT), "free inflation did not converge at 41368.5 Pa")


def test_patch_growth_failure_is_one_line(monkeypatch):
    _failing_newton(monkeypatch, lambda p, x, it: x > 0)
    _one_line_runtime_fault(
        run(CONTACT), "membrane contact did not converge while growing the patch at 41368.5 Pa"
    )


def test_patch_iteration_failure_is_one_line(monkeypatch):
    steps = np.concatenate([np.linspace(0.03, 0.3, 10), np.linspace(0.33, 0.95, 21)])
    grid = np.concatenate([steps, 0.5 * (steps[1:] + steps[:-1]), [0.5 * steps[0]]])

    def fails(p, x, it):
        on_grid = np.isclose(x[:, None], grid[None, :], rtol=0, atol=1e-12).any(axis=1)
        return (x > 0) & ~on_grid

    _failing_newton(monkeypatch, fails)
    _one_line_runtime_fault(run(CONTACT), "membrane contact did not converge (patch iteration)")
