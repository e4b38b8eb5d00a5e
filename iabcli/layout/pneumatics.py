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

from ..control.pneumatics import PneumaticParameters
from .schema import PneumaticsSection

__all__ = ["PneumaticsSection", "pneumatic_parameters"]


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
