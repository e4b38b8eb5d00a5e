"""IAB mechanics: strain energies, sphere and membrane inflation, the actuator force model.

Pure numeric core (numpy/scipy only, SI units, no I/O). See docs/model.md "The model" and
docs/model/mechanics.md.

- :mod:`.energies` -- :func:`make_energy`, :class:`StrainEnergy` (paper eqs 1-4, 24-25)
- :mod:`.sphere` -- :class:`SphereShell`: thick-sphere inflation, limit point, wall stresses
- :mod:`.membrane` -- :class:`ClampedMembrane`: the ring-reinforced clamped disc (the IAB)
- :mod:`.numerics` -- batched RK4, Illinois root finding, banded collocation, continuation
- :mod:`.reference` -- independent reference solvers (tests and benchmarks)
- :mod:`.actuator` -- :class:`TabulatedActuator`, :class:`MembraneActuator`: F_n(P, s)
- :mod:`.table_cache` -- the on-disk cache of actuator tables
- :mod:`.calibration` -- :func:`fit_bench`, :func:`fit_uniaxial`: material and rings from data
- :mod:`.inflation` -- the ``iab inflate`` workflows (frozen results with ``as_record()``)
- :mod:`.errors` -- :class:`MechanicsError`, :class:`InflationDomainError`, :class:`SolverError`
"""

from .actuator import (
    ActuatorDomainError,
    MembraneActuator,
    TabulatedActuator,
    tabulated_actuator,
)
from .energies import StrainEnergy, StrainEnergyError, make_energy
from .errors import InflationDomainError, MechanicsError, SolverError
from .membrane import ClampedMembrane, ContactState, GasVolume
from .sphere import SphereShell

__all__ = [
    "ActuatorDomainError",
    "ClampedMembrane",
    "ContactState",
    "GasVolume",
    "InflationDomainError",
    "MechanicsError",
    "MembraneActuator",
    "SolverError",
    "SphereShell",
    "StrainEnergy",
    "StrainEnergyError",
    "TabulatedActuator",
    "make_energy",
    "tabulated_actuator",
]
