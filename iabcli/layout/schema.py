"""The layout file as a pydantic schema (DESIGN.md, "Files").

YAML keys are the user's names (``radius``, ``mount``); the validated model holds SI floats under
names that carry their unit (``radius_m``, ``mount_m``). Quantities may be written with units
(``"2.75 cm"``, ``"15 psi"``); bare numbers are SI. Unknown keys are refused everywhere.

Checks that need more than one field (duplicate ids, shared valves, references between sections,
mesh files) live in :mod:`iabcli.layout.loader`, which knows the line of every key.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, WithJsonSchema

from .requirements import RequirementsBlock
from .supports import SupportSpec
from .units import KINDS, parse_quantity

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$"


def _quantity(kind: str, *, positive: bool = False, nonnegative: bool = False):
    si, human = KINDS[kind]

    def parse(value: Any) -> float:
        out = parse_quantity(value, kind)
        if positive and not out > 0:
            raise ValueError(f"must be positive (got {value!r}, expected {human} > 0)")
        if nonnegative and out < 0:
            raise ValueError(f"must not be negative (got {value!r}, expected {human} >= 0)")
        return out

    schema = {
        "anyOf": [{"type": "number"}, {"type": "string"}],
        "description": f"{human}: a number in {si or 'SI'} or a string with units",
    }
    return Annotated[float, BeforeValidator(parse), WithJsonSchema(schema)]


def _parse_items(values, kind: str, label: str) -> list[float]:
    """Each value in SI; an error names the position (``component 1: ...``)."""
    out = []
    for i, v in enumerate(values):
        try:
            out.append(parse_quantity(v, kind))
        except ValueError as exc:
            raise ValueError(f"{label} {i}: {exc}") from None
    return out


def _vector(kind: str, *, unit_direction: bool = False):
    _si, human = KINDS[kind]

    def parse(value: Any) -> tuple[float, float, float]:
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ValueError(f"expected a list of 3 values, got {value!r}")
        if len(value) != 3:
            raise ValueError(f"expected 3 values, got {len(value)}")
        out = _parse_items(value, kind, "component")
        if unit_direction:
            norm = math.sqrt(sum(c * c for c in out))
            if not norm > 1e-12:
                raise ValueError(f"must be a non-zero direction (got {value!r})")
            out = [c / norm for c in out]
        return tuple(out)

    schema = {
        "type": "array",
        "minItems": 3,
        "maxItems": 3,
        "items": {"anyOf": [{"type": "number"}, {"type": "string"}]},
        "description": (
            f"3-vector of {human}s in the head frame"
            if not unit_direction
            else "direction in the head frame (normalised on load)"
        ),
    }
    return Annotated[tuple[float, float, float], BeforeValidator(parse), WithJsonSchema(schema)]


def _scalar_or_list(kind: str):
    _si, human = KINDS[kind]

    def parse(value: Any):
        if isinstance(value, (list, tuple)):
            if not value:
                raise ValueError(f"expected {human} or a non-empty list of them, got []")
            return _parse_items(value, kind, "item")
        return parse_quantity(value, kind)

    schema = {
        "anyOf": [{"type": "number"}, {"type": "string"}, {"type": "array"}],
        "description": f"{human} (or a list, for Ogden terms)",
    }
    return Annotated[Any, BeforeValidator(parse), WithJsonSchema(schema)]


def _finite_number(*, positive: bool = False, nonnegative: bool = False):
    return _quantity("dimensionless", positive=positive, nonnegative=nonnegative)


Length = _quantity("length", positive=True)
LengthAny = _quantity("length")
Pressure = _quantity("pressure")
PositivePressure = _quantity("pressure", positive=True)
NonNegativePressure = _quantity("pressure", nonnegative=True)
PressureRate = _quantity("pressure_rate", positive=True)
Mass = _quantity("mass", positive=True)
Time = _quantity("time", positive=True)
Angle = _quantity("angle")
NonNegativeAngle = _quantity("angle", nonnegative=True)
Density = _quantity("density", positive=True)
Point = _vector("length")
Direction = _vector("dimensionless", unit_direction=True)


class _Strict(BaseModel):
    model_config = ConfigDict(
        extra="forbid", frozen=True, populate_by_name=True, str_strip_whitespace=True
    )


class Head(_Strict):
    """The head: an ellipsoid or a triangle mesh, with its mass."""

    shape: Literal["ellipsoid", "mesh"] = Field(description="head model")
    semi_axes_m: Point | None = Field(
        None, alias="semi_axes", description="ellipsoid semi-axes along x, y, z"
    )
    centre_m: Point = Field(
        (0.0, 0.0, 0.0), alias="centre", description="ellipsoid centre in the head frame"
    )
    mesh_path: str | None = Field(
        None, alias="mesh", description="mesh file (STL, OBJ, PLY), relative to the layout file"
    )
    mesh_scale: _finite_number(positive=True) = Field(
        1.0, description="factor from mesh units to metres (0.001 for a mesh in mm)"
    )
    mass_kg: Mass = Field(alias="mass")
    inertia_kg_m2: (
        tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
        | None
    ) = Field(
        None,
        alias="inertia",
        description="3x3 inertia about the head origin in kg m^2; default: uniform density",
    )


class Material(_Strict):
    """A hyperelastic material: model, constants (Pa), density and the constants' source."""

    model: Literal["neo-hookean", "mooney-rivlin", "yeoh", "ogden"]
    mu: _scalar_or_list("pressure") | None = Field(
        None, description="neo-Hookean shear modulus; Ogden moduli mu_p (a list)"
    )
    alpha: _scalar_or_list("dimensionless") | None = Field(
        None, description="Ogden exponents alpha_p"
    )
    c1: Pressure | None = Field(None, description="paper's Mooney-Rivlin C1 (= 2 C10)")
    c2: Pressure | None = Field(None, description="paper's Mooney-Rivlin C2 (= 2 C01)")
    c10: Pressure | None = None
    c01: Pressure | None = None
    c20: Pressure | None = None
    c30: Pressure | None = None
    density_kg_m3: Density = Field(1070.0, alias="density")
    source: str | None = Field(None, description="where the constants come from")

    def params(self) -> dict[str, float | list[float]]:
        """The model's constants in Pa, keyed as :func:`iabcli.mechanics.energies.make_energy` wants."""
        keys = ("mu", "alpha", "c1", "c2", "c10", "c01", "c20", "c30")
        return {k: getattr(self, k) for k in keys if getattr(self, k) is not None}


class IabType(_Strict):
    """An IAB design: flat disc of radius a, wall thickness H, material, hoop ring reinforcement."""

    radius_m: Length = Field(alias="radius", description="disc radius a")
    thickness_m: Length = Field(alias="thickness", description="wall thickness H")
    material: str = Field(description="a name in `materials` or in the bundled material library")
    ring_c4_pa: NonNegativePressure = Field(
        alias="ring_c4", description="hoop ring (fabric) stiffness C4; 0 for an unreinforced IAB"
    )


class Contact(_Strict):
    """Contact model between an IAB dome and the head (eqs 32-33)."""

    model: Literal["soft-finger", "point-with-friction", "frictionless"] = "soft-finger"
    friction: _finite_number(nonnegative=True) = Field(0.5, description="Coulomb friction mu")
    torsional_friction_m: _quantity("length", nonnegative=True) | None = Field(
        None,
        alias="torsional_friction",
        description="torsional friction length gamma; default 2 mu c / 3 from the patch radius c",
    )


class PressureLimits(_Strict):
    """Gauge pressure limits shared by every valve."""

    min_pa: NonNegativePressure = Field(alias="min")
    max_pa: PositivePressure = Field(alias="max")
    max_rate_pa_s: PressureRate = Field(alias="max_rate", description="largest |dP/dt| commanded")
    time_constant_s: Time = Field(
        0.05, alias="time_constant", description="first-order pneumatic lag of a valve"
    )


class CorrectionBox(_Strict):
    """The head corrections the layout must reach: +-translation on each axis, +-rotation about each."""

    translation_m: _quantity("length", nonnegative=True) = Field(0.005, alias="translation")
    rotation_rad: NonNegativeAngle = Field(math.radians(3.0), alias="rotation")


class Iab(_Strict):
    """One IAB: its type, base centre, inflation direction (towards the head) and valve channel."""

    id: str = Field(pattern=NAME_PATTERN)
    type: str
    mount_m: Point = Field(alias="mount", description="base centre in the head frame")
    axis: Direction = Field(description="inflation direction, towards the head")
    valve: int = Field(ge=0, le=255, description="valve channel")


class MechanismSections(_Strict):
    """The sections every layout shares with a candidates file: head, IAB designs, contact and
    pressure models, and the required correction box."""

    name: str = Field(pattern=NAME_PATTERN)
    description: str | None = None
    head: Head
    materials: dict[str, Material] = Field(default_factory=dict)
    iab_types: dict[str, IabType]
    contact: Contact = Field(default_factory=Contact)
    pressure: PressureLimits
    correction_box: CorrectionBox = Field(default_factory=CorrectionBox)
    requirements: RequirementsBlock = Field(
        default_factory=RequirementsBlock,
        description="what the clinic needs (docs/requirements.md)",
    )
    supports: list[SupportSpec] = Field(
        default_factory=list, description="passive supports: headrest, cushion"
    )


class Layout(MechanismSections):
    """A layout file: the shared sections plus the IABs."""

    iabs: list[Iab] = Field(min_length=1)
    pneumatics: PneumaticsSection | None = None  # valve-to-IAB chain (layout/pneumatics.py)


def layout_json_schema() -> dict:
    """JSON Schema of the layout file (YAML key names), for editors."""
    schema = Layout.model_json_schema(by_alias=True, mode="validation")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "iab layout"
    return schema


from .pneumatics import PneumaticsSection  # noqa: E402  (it builds on the types above)

Layout.model_rebuild()
