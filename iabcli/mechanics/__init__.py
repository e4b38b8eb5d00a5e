"""IAB mechanics: strain energies, sphere and membrane inflation, the actuator force model.

Pure numeric core (numpy/scipy only, SI units, no I/O). See docs/model.md "The model" and
docs/model/mechanics.md.

- :mod:`.energies` -- :func:`make_energy`, :class:`StrainEnergy` (paper eqs 1-4, 24-25)
- :mod:`.sphere` -- :class:`SphereShell`: thick-sphere inflation, limit point, wall stresses
- :mod:`.membrane` -- :class:`ClampedMembrane`: the ring-reinforced clamped disc (the IAB)
- :mod:`.actuator` -- :class:`TabulatedActuator`, :class:`MembraneActuator`: F_n(P, s)
- :mod:`.calibration` -- :func:`fit_bench`: material and rings from bench data
"""

from .actuator import (
    ActuatorDomainError,
    MembraneActuator,
    TabulatedActuator,  # noqa: F401
    tabulated_actuator,
)
from .energies import StrainEnergy, StrainEnergyError, make_energy  # noqa: F401
from .membrane import ClampedMembrane  # noqa: F401
from .sphere import InflationDomainError, SphereShell  # noqa: F401
