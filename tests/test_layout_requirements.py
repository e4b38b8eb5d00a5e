"""The ``requirements:`` block: defaults, the core object, and one-line errors for bad blocks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import MECHANISMS
from typer.testing import CliRunner

from iabcli.cli import app

runner = CliRunner()
PAPER = (MECHANISMS / "paper-8iab.yaml").read_text()


def _layout(tmp_path, block: str):
    head, tail = PAPER.split("iabs:\n", 1)
    path = tmp_path / "bad.yaml"
    path.write_text(head + block + "iabs:\n" + tail)
    line = len(head.splitlines()) + 1  # the block's first line
    return path, line


CASES = [
    (
        "requirements:\n  skin_pressure_max: -5 kPa\n",
        1,
        "requirements.skin_pressure_max: must be positive (got '-5 kPa', expected a pressure > 0)",
    ),
    (
        "requirements:\n  poses: [prone]\n",
        1,
        "requirements.poses[0]: unknown pose 'prone' (expected one of: supine, or "
        "{name, couch_pitch, couch_roll})",
    ),
    (
        "requirements:\n  correction_box:\n    x: 3\n",
        2,
        "requirements.correction_box.x: needs units (got 3, expected a length such as '3 mm')",
    ),
    (
        "requirements:\n  correction_box:\n    rx: '2'\n",
        2,
        "requirements.correction_box.rx: needs units (got '2', expected an angle such as '2 deg')",
    ),
    (
        "requirements:\n  correction_box:\n    y: [-1 mm, 2 mm]\n",
        2,
        "requirements.correction_box.y: must not be negative (got '-1 mm', expected a length >= 0)",
    ),
    (
        "requirements:\n  poses:\n    - {name: tilt, couch_pitch: 40 deg}\n",
        2,
        "requirements.poses[0].couch_pitch: couch tilt beyond ±30 deg (got '40 deg')",
    ),
    (
        "requirements:\n  holding:\n    cone_margin: 1.5\n",
        2,
        "requirements.holding.cone_margin: must be below 1 (got 1.5: no friction left to hold with)",
    ),
    (
        "requirements:\n  stiffness:\n    max_translation: 0 mm\n",
        2,
        "requirements.stiffness.max_translation: must be positive (got '0 mm', expected a length > 0)",
    ),
]


@pytest.mark.parametrize("block, offset, message", CASES)
def test_bad_requirement_blocks_give_one_line_and_exit_2(tmp_path, block, offset, message):
    path, line = _layout(tmp_path, block)
    res = runner.invoke(app, ["check", str(path)])
    assert res.exit_code == 2
    assert res.output == f"{path}:{line + offset}: {message}\n"


def test_defaults_are_the_bundled_requirements():
    from iabcli.grasp.requirements import DEFAULT_REQUIREMENTS
    from iabcli.layout.requirements import RequirementsBlock

    core = RequirementsBlock().to_core()
    np.testing.assert_allclose(core.box_minus, DEFAULT_REQUIREMENTS.box_minus)
    np.testing.assert_allclose(core.box_plus, [0.003] * 3 + [math.radians(2.0)] * 3)
    assert core.skin_pressure_max_pa == 10e3 and core.poses[0].name == "supine"


def test_asymmetric_box_poses_and_units_reach_the_core():
    from iabcli.layout.requirements import RequirementsBlock

    block = RequirementsBlock.model_validate(
        {
            "correction_box": {"y": ["2 mm", "4 mm"], "rz": "1 deg"},
            "poses": ["supine", {"name": "head-up", "couch_pitch": "5 deg"}],
            "skin_pressure_max": "32 mmHg",
            "stiffness": {"force": "10 N", "moment": "0.5 N*m"},
            "holding": {"objective": "total-squeeze"},
        }
    )
    core = block.to_core()
    np.testing.assert_allclose(core.box_minus[:3], [0.003, 0.002, 0.003])
    np.testing.assert_allclose(core.box_plus[:3], [0.003, 0.004, 0.003])
    assert core.box_plus[5] == pytest.approx(math.radians(1.0))
    assert core.poses[1].couch_pitch_rad == pytest.approx(math.radians(5.0))
    assert core.skin_pressure_max_pa == pytest.approx(32 * 133.322, rel=1e-4)
    assert core.disturbance_force_n == 10.0 and core.disturbance_moment_nm == 0.5
    assert str(core.objective) == "total-squeeze"
