"""The pneumatics: section of a layout (iabcli/layout/pneumatics.py, defined in the schema)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from iabcli.layout.pneumatics import PneumaticsSection, pneumatic_parameters


@pytest.mark.parametrize("key", ["regulator_flow_l_min", "polytropic_index"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_values_are_refused(key, value):
    with pytest.raises(ValidationError):
        PneumaticsSection.model_validate({key: value})


def test_flow_is_converted_from_litres_per_minute():
    section = PneumaticsSection.model_validate({"regulator_flow_l_min": 30})
    assert pneumatic_parameters(section).regulator_flow_m3_s == pytest.approx(30 / 60e3, rel=1e-12)


def test_no_section_gives_the_documented_defaults():
    default = pneumatic_parameters(None)
    assert pneumatic_parameters(PneumaticsSection.model_validate({})) == default
