"""The bundled material library (``iabcli/data/materials.yaml``) and the adapters from layout
objects to the mechanics core.

Library entries have the same keys as a layout's ``materials`` entries and validate against
:class:`iabcli.layout.schema.Material`; each is also checked with
:func:`iabcli.mechanics.energies.make_energy` (a set that makes the inflation pressure negative
is refused with ``materials.yaml:LINE: NAME: ...``).
"""

from __future__ import annotations

import math
from functools import lru_cache
from importlib import resources
from typing import TYPE_CHECKING, Any

from ..errors import InputError

if TYPE_CHECKING:
    from ..mechanics.energies import StrainEnergy
    from .schema import IabType, Material
    from .yamlsource import SourceMap

__all__ = [
    "LIBRARY_FILE",
    "actuator_for_type",
    "energy_of",
    "library_material",
    "library_names",
    "material_energy",
]

LIBRARY_FILE = "materials.yaml"


@lru_cache(maxsize=1)
def _library() -> dict[str, Material]:
    from .schema import Material
    from .textfile import InputKind
    from .validation import validate_model
    from .yamlsource import load_yaml

    path = resources.files("iabcli.data").joinpath(LIBRARY_FILE)
    text = path.read_text(encoding="utf-8")
    data, source = load_yaml(str(path), text=text, kind=InputKind.MATERIALS)
    if not isinstance(data, dict):
        raise InputError("the material library must be a mapping of names", file=str(path))
    out: dict[str, Material] = {}
    for name, entry in data.items():
        mat = validate_model(Material, entry, _Prefixed(source, name))
        _check(mat, source, name)
        out[name] = mat
    return out


class _Prefixed:
    """A SourceMap view whose key paths are prefixed with the library entry's name."""

    def __init__(self, source: SourceMap, name: str):
        self._source, self._name = source, name
        self.file = source.file

    def line_of(self, path: str) -> int | None:
        return self._source.line_of(f"{self._name}.{path}" if path else self._name)

    def error(self, path: str, message: str) -> InputError:
        return self._source.error(f"{self._name}.{path}" if path else self._name, message)


def _check(mat: Material, source: SourceMap, name: str) -> None:
    from ..mechanics.energies import make_energy

    try:
        make_energy(mat.model, mat.params())
    except ValueError as exc:
        raise source.error(name, str(exc)) from None


def library_names() -> list[str]:
    """Names of the bundled materials, sorted."""
    return sorted(_library())


def library_material(name: str) -> Material:
    """The bundled :class:`~iabcli.layout.schema.Material` called ``name``.

    Raises
    ------
    InputError
        Unknown name (the message lists the known ones).
    """
    lib = _library()
    if name not in lib:
        raise InputError(f"unknown material {name!r} (expected one of: {', '.join(sorted(lib))})")
    return lib[name]


def energy_of(material: Material, *, key: str | None = None) -> StrainEnergy:
    """:class:`~iabcli.mechanics.energies.StrainEnergy` of a schema Material (InputError on a bad set)."""
    from ..mechanics.energies import make_energy

    try:
        return make_energy(material.model, material.params())
    except ValueError as exc:
        raise InputError(str(exc), key=key) from None


def material_energy(name: str, materials: dict[str, Material] | None = None) -> StrainEnergy:
    """Strain energy of the material ``name``: a layout's own ``materials`` first, then the library."""
    if materials and name in materials:
        return energy_of(materials[name], key=f"materials.{name}")
    return energy_of(library_material(name), key=name)


def actuator_for_type(
    iab_type: IabType, material: Material, *, head_radius_m: float = math.inf, full: bool = False
) -> Any:
    """The actuator force model of a layout IAB type.

    Parameters
    ----------
    iab_type
        :class:`~iabcli.layout.schema.IabType` (``radius_m``, ``thickness_m``, ``ring_c4_pa``).
    material
        Its :class:`~iabcli.layout.schema.Material`.
    head_radius_m
        Local head radius (``inf``: a plane).
    full
        ``True``: the solved :class:`~iabcli.mechanics.actuator.MembraneActuator`; else the cached
        :class:`~iabcli.mechanics.actuator.TabulatedActuator`.
    """
    from ..cache import install_default_store
    from ..mechanics.actuator import DEFAULT_PRESSURE_RANGE_PA, MembraneActuator, tabulated_actuator

    install_default_store()  # tables built from files are kept on disk across runs
    energy = energy_of(material)
    if full:
        return MembraneActuator(
            energy,
            iab_type.radius_m,
            iab_type.thickness_m,
            iab_type.ring_c4_pa,
            head_radius_m=head_radius_m,
        )
    return tabulated_actuator(
        energy,
        iab_type.radius_m,
        iab_type.thickness_m,
        iab_type.ring_c4_pa,
        DEFAULT_PRESSURE_RANGE_PA,
        head_radius_m,
    )
