"""Passive supports: schema, force model (linear and tabulated) and their place in a mechanism."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MECHANISMS
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.grasp.actuators import PassiveSupport

runner = CliRunner()
PAPER = (MECHANISMS / "paper-8iab.yaml").read_text()
HEADREST = (
    "supports:\n  - id: hr\n    mount: [0 mm, 0 mm, -110 mm]\n    axis: [0, 0, 1]\n"
    "    area: 80 cm^2\n"
)


def test_linear_and_tabulated_force_models():
    lin = PassiveSupport(0.02, (1.0,), (1e4,), 0.05)
    s = np.array([0.025, 0.02, 0.015, 0.01])
    np.testing.assert_allclose(lin.normal_force_n(0.0, s), [0.0, 0.0, 50.0, 100.0])
    np.testing.assert_allclose(lin.normal_stiffness_n_per_m(0.0, s), [0.0, 0.0, 1e4, 1e4])
    assert np.all(lin.force_gain_n_per_pa(5e4, s) == 0.0)  # no pressure input
    np.testing.assert_allclose(lin.normal_force_n(9e9, s), lin.normal_force_n(0.0, s))
    tab = PassiveSupport(0.02, (0.002, 0.005), (4.0, 34.0), 0.05)
    d = np.array([0.001, 0.0025, 0.0035, 0.006])  # indentations
    np.testing.assert_allclose(tab.normal_force_n(0.0, 0.02 - d), [2.0, 9.0, 19.0, 44.0])
    np.testing.assert_allclose(tab.normal_stiffness_n_per_m(0.0, 0.02 - d), [2e3, 1e4, 1e4, 1e4])


def test_headrest_layout_builds_a_passive_contact():
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism

    mech = build_mechanism(load_layout(MECHANISMS / "headrest-8iab.yaml"))
    assert mech.n == 9 and mech.ids[-1] == "headrest"
    assert mech.actuated_mask.sum() == 8 and mech.valves[-1] == -1
    assert mech.support_area_m2[-1] == pytest.approx(80e-4)
    # the head sits 4.5 mm into a 10 kN/m headrest: 45 N, whatever the pressure
    assert float(mech.actuators[-1].normal_force_n(0.0, mech.standoff_m[-1])) == pytest.approx(45.0)
    np.testing.assert_allclose(mech.points_m[-1], [0.0, 0.0, -0.095], atol=1e-9)


@pytest.mark.parametrize(
    "extra, offset, message",
    [
        (
            "    indentation: 4 mm\n",
            1,
            "supports[0]: give exactly one of stiffness or force_indentation",
        ),
        (
            "    stiffness: 1 kN/m\n    force_indentation: [[1 mm, 2 N]]\n    indentation: 4 mm\n",
            1,
            "supports[0]: give exactly one of stiffness or force_indentation",
        ),
        (
            "    force_indentation: [[2 mm, 5 N], [1 mm, 8 N]]\n    indentation: 4 mm\n",
            5,
            "supports[0].force_indentation: indentations must be positive and increasing",
        ),
        (
            "    stiffness: -1 kN/m\n    indentation: 4 mm\n",
            5,
            "supports[0].stiffness: must be positive (got '-1 kN/m', expected a stiffness > 0)",
        ),
    ],
)
def test_bad_supports_give_one_line_and_exit_2(tmp_path, extra, offset, message):
    head, tail = PAPER.split("iabs:\n", 1)
    path = tmp_path / "bad.yaml"
    path.write_text(head + HEADREST + extra + "iabs:\n" + tail)
    line = len(head.splitlines()) + 1
    res = runner.invoke(app, ["check", str(path)])
    assert res.exit_code == 2
    assert res.output == f"{path}:{line + offset}: {message}\n"


def test_a_support_whose_ray_misses_names_its_line(tmp_path):
    head, tail = PAPER.split("iabs:\n", 1)
    block = HEADREST.replace("axis: [0, 0, 1]", "axis: [0, 0, -1]") + (
        "    stiffness: 1 kN/m\n    indentation: 4 mm\n"
    )
    path = tmp_path / "miss.yaml"
    path.write_text(head + block + "iabs:\n" + tail)
    res = runner.invoke(app, ["analyze", str(path)])
    assert res.exit_code == 2
    line = len(head.splitlines()) + 4
    assert res.output.startswith(f"{path}:{line}: supports[0].axis: support 'hr' ")
