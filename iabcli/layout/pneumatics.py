"""The ``pneumatics:`` section of a layout: tubing, regulator and bladder gas of every channel.

Every key is optional; the defaults (docs/pneumatics.md gives their sources) describe valves
outside an MR-linac bore, 5 m of 4 mm bore tubing from each to its IAB::

    pneumatics:
      line_length: 5 m        # 0: the valve sits at the IAB (no line)
      line_bore: 4 mm
      supply: 200 kPa         # regulator supply (gauge)
      regulator_flow_l_min: 20  # largest standard flow of a regulator [L/min (ANR)]
      polytropic_index: 1.4   # 1.4 adiabatic, 1.0 isothermal
      gas_stiffness: true     # the domes' gas follows their motion (trapped-gas stiffness)
      line_segments: 4        # lumped sections of the line model
      tissue_stiffness: 20 kN/m  # scalp tissue in series with each contact (default: none)
"""

from __future__ import annotations

from pydantic import Field

from ..control.pneumatics import PneumaticParameters
from .schema import Length, NonNegativePressure, _quantity, _Strict

# the schema's quantity types are Annotated aliases built at run time (pydantic reads them;
# mypy cannot), as in layout/schema.py
NonNegativeLength = _quantity("length", nonnegative=True)
Stiffness = _quantity("stiffness", positive=True)

__all__ = ["PneumaticsSection", "pneumatic_parameters"]

_DEFAULT = PneumaticParameters()


class PneumaticsSection(_Strict):
    """Tubing, regulator and gas of the valve channels (defaults: docs/pneumatics.md)."""

    line_length_m: NonNegativeLength = Field(  # type: ignore[valid-type]
        _DEFAULT.line_length_m, alias="line_length", description="tubing length valve to IAB"
    )
    line_bore_m: Length = Field(  # type: ignore[valid-type]
        _DEFAULT.line_bore_m, alias="line_bore", description="tubing inner diameter"
    )
    supply_pa: NonNegativePressure = Field(  # type: ignore[valid-type]
        _DEFAULT.supply_pa, alias="supply", description="regulator supply pressure (gauge)"
    )
    regulator_flow_l_min: float = Field(
        _DEFAULT.regulator_flow_m3_s * 60e3,
        gt=0,
        description="largest standard (ANR) volume flow of a regulator, L/min",
    )
    polytropic_index: float = Field(
        _DEFAULT.polytropic_index, ge=1.0, le=1.67, description="n of the gas (1.4 adiabatic)"
    )
    gas_stiffness: bool = Field(
        _DEFAULT.gas_stiffness, description="the domes' gas volume follows their motion"
    )
    line_segments: int = Field(
        _DEFAULT.segments, ge=1, le=12, description="lumped sections of the line model"
    )
    tissue_stiffness_n_per_m: Stiffness | None = Field(  # type: ignore[valid-type]
        None, alias="tissue_stiffness", description="scalp tissue in series with each contact"
    )


def pneumatic_parameters(section: PneumaticsSection | None) -> PneumaticParameters:
    """The core's :class:`~iabcli.control.pneumatics.PneumaticParameters` of a section
    (the defaults when the layout has none)."""
    if section is None:
        return PneumaticParameters()
    return PneumaticParameters(
        line_length_m=section.line_length_m,
        line_bore_m=section.line_bore_m,
        supply_pa=section.supply_pa,
        regulator_flow_m3_s=section.regulator_flow_l_min / 60e3,
        polytropic_index=section.polytropic_index,
        gas_stiffness=section.gas_stiffness,
        segments=section.line_segments,
        tissue_stiffness_n_per_m=section.tissue_stiffness_n_per_m,
    )
