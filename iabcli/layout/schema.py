"""The layout file as a pydantic schema.

YAML keys are the user's names (``radius``, ``mount``); the validated model holds SI floats under
names that carry their unit (``radius_m``, ``mount_m``). Quantities may be written with units
(``"2.75 cm"``, ``"15 psi"``); bare numbers are SI. Unknown keys are refused everywhere.

Every quantity has a physical range (the ``*_MAX`` constants below): finite, of the right sign,
and no larger than a head manipulator can mean (a 100 kg head, a 1 m disc, a pressure the valve
protocol can carry). ``iab check`` and every command validate through this one schema, so a value
check accepts is one the numerics can use.

Checks that need more than one field (duplicate ids, shared valves, references between sections,
mesh files) live in :mod:`iabcli.layout.loader`, which knows the line of every key.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Any, Literal, TypeAlias

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, WithJsonSchema

from ..control.pneumatics import PneumaticParameters
from ..rig import protocol
from .requirements import RequirementsBlock
from .supports import MAX_SUPPORTS, SupportSpec
from .units import KINDS, bounded_quantity
from .validation import NAME_PATTERN

# Physical ranges (SI). Generous for any real head manipulator; their job is to refuse values no
# solver can use (1e308 kg, 1e12 psi) with a line naming the key, not a traceback later.
LENGTH_MAX_M = 1.0  # any length or coordinate in the head frame
MASS_MAX_KG = 100.0
PRESSURE_MAX_PA = float(protocol.MAX_PRESSURE_PA)  # the widest pressure the valve protocol carries
MODULUS_MAX_PA = 1e10  # material constants and ring stiffness
PRESSURE_RATE_MAX_PA_S = 1e7
TIME_CONSTANT_MAX_S = 10.0
DENSITY_MAX_KG_M3 = 25_000.0
INERTIA_MAX_KG_M2 = 100.0
FRICTION_MAX = 10.0
ANGLE_MAX_RAD = math.pi
VALVE_MAX = protocol.MAX_CHANNELS - 1  # the highest channel protocol v1 addresses


def _quantity(
    kind: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    upper: float | None = None,
    magnitude: float | None = None,
) -> Any:
    si, human = KINDS[kind]

    def parse(value: Any) -> float:
        return bounded_quantity(
            value,
            kind,
            positive=positive,
            nonnegative=nonnegative,
            upper=upper,
            magnitude=magnitude,
        )

    schema = {
        "anyOf": [{"type": "number"}, {"type": "string"}],
        "description": f"{human}: a number in {si or 'SI'} or a string with units",
    }
    return Annotated[float, BeforeValidator(parse), WithJsonSchema(schema)]


def _parse_items(
    values: list[Any] | tuple[Any, ...], kind: str, label: str, magnitude: float | None = None
) -> list[float]:
    """Each value in SI; an error names the position (``component 1: ...``)."""
    out = []
    for i, v in enumerate(values):
        try:
            out.append(bounded_quantity(v, kind, magnitude=magnitude))
        except ValueError as exc:
            raise ValueError(f"{label} {i}: {exc}") from None
    return out


def _vector(kind: str, *, unit_direction: bool = False, magnitude: float | None = None) -> Any:
    _si, human = KINDS[kind]

    def parse(value: Any) -> tuple[float, float, float]:
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ValueError(f"expected a list of 3 values, got {value!r}")
        if len(value) != 3:
            raise ValueError(f"expected 3 values, got {len(value)}")
        out = _parse_items(value, kind, "component", magnitude)
        if unit_direction:
            norm = math.sqrt(sum(c * c for c in out))
            if not norm > 1e-12:
                raise ValueError(f"must be a non-zero direction (got {value!r})")
            out = [c / norm for c in out]
        return (out[0], out[1], out[2])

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


def _scalar_or_list(kind: str, magnitude: float) -> Any:
    _si, human = KINDS[kind]

    def parse(value: Any) -> float | list[float]:
        if isinstance(value, (list, tuple)):
            if not value:
                raise ValueError(f"expected {human} or a non-empty list of them, got []")
            if len(value) > 16:
                raise ValueError(f"too many items (got {len(value)}, expected at most 16)")
            return _parse_items(value, kind, "item", magnitude)
        return _parse_items([value], kind, "value", magnitude)[0]

    schema = {
        "anyOf": [{"type": "number"}, {"type": "string"}, {"type": "array"}],
        "description": f"{human} (or a list, for Ogden terms)",
    }
    return Annotated[Any, BeforeValidator(parse), WithJsonSchema(schema)]


def _finite_number(
    *, positive: bool = False, nonnegative: bool = False, upper: float | None = None
) -> Any:
    return _quantity("dimensionless", positive=positive, nonnegative=nonnegative, upper=upper)


# The quantity types. mypy sees the plain Python types; pydantic sees the annotated parsers
# (a type built by a function call is not a static type).
if TYPE_CHECKING:
    Length: TypeAlias = float
    NonNegativeLength: TypeAlias = float
    LengthAny: TypeAlias = float
    Pressure: TypeAlias = float
    Modulus: TypeAlias = float
    PositivePressure: TypeAlias = float
    NonNegativePressure: TypeAlias = float
    PressureRate: TypeAlias = float
    Mass: TypeAlias = float
    Time: TypeAlias = float
    Angle: TypeAlias = float
    NonNegativeAngle: TypeAlias = float
    Density: TypeAlias = float
    InertiaEntry: TypeAlias = float
    MeshScale: TypeAlias = float
    Stiffness: TypeAlias = float
    Friction: TypeAlias = float
    Quality: TypeAlias = float
    Point: TypeAlias = tuple[float, float, float]
    Direction: TypeAlias = tuple[float, float, float]
    Moduli: TypeAlias = float | list[float]
    Exponents: TypeAlias = float | list[float]
else:
    Length = _quantity("length", positive=True, upper=LENGTH_MAX_M)
    NonNegativeLength = _quantity("length", nonnegative=True, upper=LENGTH_MAX_M)
    LengthAny = _quantity("length", magnitude=LENGTH_MAX_M)
    Pressure = _quantity("pressure", magnitude=MODULUS_MAX_PA)  # a material constant
    Modulus = _quantity("pressure", nonnegative=True, upper=MODULUS_MAX_PA)
    PositivePressure = _quantity("pressure", positive=True, upper=PRESSURE_MAX_PA)
    NonNegativePressure = _quantity("pressure", nonnegative=True, upper=PRESSURE_MAX_PA)
    PressureRate = _quantity("pressure_rate", positive=True, upper=PRESSURE_RATE_MAX_PA_S)
    Mass = _quantity("mass", positive=True, upper=MASS_MAX_KG)
    Time = _quantity("time", positive=True, upper=TIME_CONSTANT_MAX_S)
    Angle = _quantity("angle", magnitude=ANGLE_MAX_RAD)
    NonNegativeAngle = _quantity("angle", nonnegative=True, upper=ANGLE_MAX_RAD)
    Density = _quantity("density", positive=True, upper=DENSITY_MAX_KG_M3)
    InertiaEntry = _quantity("inertia", magnitude=INERTIA_MAX_KG_M2)
    MeshScale = _finite_number(positive=True, upper=1000.0)
    Stiffness = _quantity("stiffness", positive=True, upper=1e9)  # N/m; steel-on-steel is ~1e9
    Friction = _finite_number(nonnegative=True, upper=FRICTION_MAX)
    Quality = _finite_number(nonnegative=True, upper=1e6)
    Point = _vector("length", magnitude=LENGTH_MAX_M)
    Direction = _vector("dimensionless", unit_direction=True, magnitude=1e6)
    Moduli = _scalar_or_list("pressure", MODULUS_MAX_PA)
    Exponents = _scalar_or_list("dimensionless", 100.0)
Valve = Annotated[int, Field(strict=True, ge=0, le=VALVE_MAX)]
Count = Annotated[int, Field(strict=True, ge=1, le=1000)]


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
    mesh_scale: MeshScale = Field(
        1.0, description="factor from mesh units to metres (0.001 for a mesh in mm)"
    )
    mass_kg: Mass = Field(alias="mass")
    inertia_kg_m2: (
        tuple[
            tuple[InertiaEntry, InertiaEntry, InertiaEntry],
            tuple[InertiaEntry, InertiaEntry, InertiaEntry],
            tuple[InertiaEntry, InertiaEntry, InertiaEntry],
        ]
        | None
    ) = Field(
        None,
        alias="inertia",
        description="3x3 inertia about the head origin in kg m^2; default: uniform density",
    )


class Material(_Strict):
    """A hyperelastic material: model, constants (Pa), density and the constants' source."""

    model: Literal["neo-hookean", "mooney-rivlin", "yeoh", "ogden"]
    mu: Moduli | None = Field(
        None, description="neo-Hookean shear modulus; Ogden moduli mu_p (a list)"
    )
    alpha: Exponents | None = Field(None, description="Ogden exponents alpha_p")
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
    ring_c4_pa: Modulus = Field(
        alias="ring_c4", description="hoop ring (fabric) stiffness C4; 0 for an unreinforced IAB"
    )


class Contact(_Strict):
    """Contact model between an IAB dome and the head (eqs 32-33)."""

    model: Literal["soft-finger", "point-with-friction", "frictionless"] = "soft-finger"
    friction: Friction = Field(default=0.5, description="Coulomb friction mu")
    torsional_friction_m: NonNegativeLength | None = Field(
        default=None,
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

    translation_m: NonNegativeLength = Field(default=0.005, alias="translation")
    rotation_rad: NonNegativeAngle = Field(default=math.radians(3.0), alias="rotation")


class Iab(_Strict):
    """One IAB: its type, base centre, inflation direction (towards the head) and valve channel."""

    id: str = Field(pattern=NAME_PATTERN)
    type: str
    mount_m: Point = Field(alias="mount", description="base centre in the head frame")
    axis: Direction = Field(description="inflation direction, towards the head")
    valve: Valve = Field(description="valve channel (a whole number, 0 to 31)")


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
        default_factory=lambda: RequirementsBlock.model_validate({}),
        description="what the clinic needs (docs/requirements.md)",
    )
    supports: list[SupportSpec] = Field(
        default_factory=list,
        max_length=MAX_SUPPORTS,
        description="passive supports: headrest, cushion",
    )


class Layout(MechanismSections):
    """A layout file: the shared sections plus the IABs."""

    iabs: list[Iab] = Field(min_length=1)
    pneumatics: PneumaticsSection | None = None  # valve-to-IAB chain (layout/pneumatics.py)


def layout_json_schema() -> dict[str, Any]:
    """JSON Schema of the layout file (YAML key names), for editors."""
    schema = Layout.model_json_schema(by_alias=True, mode="validation")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "iab layout"
    return schema


# --- the pneumatics: section (tubing, regulator, gas; defaults in docs/pneumatics.md) ---------
# Defined here, not in layout/pneumatics.py, so that the schema never imports a module that
# imports the schema (importing either first then works).


_DEFAULT = PneumaticParameters()


class PneumaticsSection(_Strict):
    """Tubing, regulator and gas of the valve channels (defaults: docs/pneumatics.md)."""

    line_length_m: NonNegativeLength = Field(
        _DEFAULT.line_length_m, alias="line_length", description="tubing length valve to IAB"
    )
    line_bore_m: Length = Field(
        _DEFAULT.line_bore_m, alias="line_bore", description="tubing inner diameter"
    )
    supply_pa: NonNegativePressure = Field(
        _DEFAULT.supply_pa, alias="supply", description="regulator supply pressure (gauge)"
    )
    # strict: a YAML true is not 1 L/min, nor a quoted '5' a number (as for valves)
    regulator_flow_l_min: float = Field(
        _DEFAULT.regulator_flow_m3_s * 60e3,
        gt=0,
        le=10_000,  # beyond any proportional regulator; also refuses inf
        allow_inf_nan=False,
        strict=True,
        description="largest standard (ANR) volume flow of a regulator, L/min",
    )
    polytropic_index: float = Field(
        _DEFAULT.polytropic_index,
        ge=1.0,
        le=1.67,
        allow_inf_nan=False,
        strict=True,
        description="n of the gas (1.4 adiabatic)",
    )
    gas_stiffness: bool = Field(
        _DEFAULT.gas_stiffness,
        strict=True,
        description="the domes' gas volume follows their motion",
    )
    line_segments: int = Field(
        _DEFAULT.segments, ge=1, le=12, strict=True, description="lumped sections of the line model"
    )
    tissue_stiffness_n_per_m: Stiffness | None = Field(
        None, alias="tissue_stiffness", description="scalp tissue in series with each contact"
    )


Layout.model_rebuild()
