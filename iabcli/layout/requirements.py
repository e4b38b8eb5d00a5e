"""The ``requirements:`` block of layouts and candidate sets (issue 13; docs/requirements.md).

::

    requirements:
      correction_box:            # per axis: ± one value, or [minus, plus]; units required
        x: 3 mm
        y: [2 mm, 4 mm]          # 2 mm inferior, 4 mm superior
        z: 3 mm
        rx: 2 deg
        ry: 2 deg
        rz: 2 deg
      poses:                     # every pose the same hold must keep (default: supine)
        - supine
        - {name: head-up, couch_pitch: 5 deg}
      skin_pressure_max: 10 kPa  # sustained skin pressure at every contact
      squeeze_max: 3             # Σ F_n / head weight
      stiffness:                 # the largest displacement a disturbance may cause
        force: 5 N
        moment: 0.25 N m
        max_translation: 1 mm
        max_rotation: 1 deg
      holding:
        objective: peak-skin-pressure   # or total-squeeze, mid-range
        cone_margin: 0.2
        min_normal_force: 0.1 N

Every key has a default (the bundled requirements). The box may also be written
``{translation: 3 mm, rotation: 2 deg}`` (the same on every axis). Box values must carry units:
a bare number is ambiguous between mm and m, degrees and radians.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from .units import KINDS, bounded_quantity, parse_quantity
from .validation import NAME_PATTERN

__all__ = [
    "NAMED_POSES",
    "BoxSpec",
    "HoldingSpec",
    "PoseSpec",
    "RequirementsBlock",
    "StiffnessSpec",
]


class _Strict(BaseModel):
    # the schema's settings (this module is imported by the schema, so it cannot import it)
    model_config = ConfigDict(
        extra="forbid", frozen=True, populate_by_name=True, str_strip_whitespace=True
    )


#: Largest value of each kind a requirement may name (SI): generous for any head manipulator
#: (a 100 kg head weighs 981 N); their job is to refuse values no solver can use (1e300 N).
REQUIREMENT_MAX = {
    "force": 1e4,
    "moment": 1e3,
    "length": 1.0,
    "angle": math.pi,
    "pressure": 999_999.0,  # the widest pressure the valve protocol carries
    "dimensionless": 1e3,
}


def _quantity_parser(
    kind: str, *, positive: bool = False, nonnegative: bool = False
) -> BeforeValidator:
    """A quantity in SI (units optional, bare numbers SI) within its :data:`REQUIREMENT_MAX`."""

    def parse(value: Any) -> float:
        return bounded_quantity(
            value, kind, positive=positive, nonnegative=nonnegative, upper=REQUIREMENT_MAX[kind]
        )

    return BeforeValidator(parse)


def _quantity_schema(kind: str) -> WithJsonSchema:
    return WithJsonSchema(
        {"anyOf": [{"type": "number"}, {"type": "string"}], "description": KINDS[kind][1]}
    )


# Field types spelled as aliases (not built by a call in the annotation) so mypy can read them.
NonNegativeForce = Annotated[
    float, _quantity_parser("force", nonnegative=True), _quantity_schema("force")
]
PositiveForce = Annotated[
    float, _quantity_parser("force", positive=True), _quantity_schema("force")
]
NonNegativeMoment = Annotated[
    float, _quantity_parser("moment", nonnegative=True), _quantity_schema("moment")
]
PositiveLength = Annotated[
    float, _quantity_parser("length", positive=True), _quantity_schema("length")
]
PositiveAngle = Annotated[
    float, _quantity_parser("angle", positive=True), _quantity_schema("angle")
]
PositivePressure = Annotated[
    float, _quantity_parser("pressure", positive=True), _quantity_schema("pressure")
]
NonNegativeNumber = Annotated[
    float, _quantity_parser("dimensionless", nonnegative=True), _quantity_schema("dimensionless")
]
PositiveNumber = Annotated[
    float, _quantity_parser("dimensionless", positive=True), _quantity_schema("dimensionless")
]


#: Poses that may be named without angles.
NAMED_POSES = {"supine": (0.0, 0.0)}
MAX_TILT_DEG = 30.0
#: Most poses one hold must keep: each is a full operating-point solve.
MAX_POSES = 16


def _pair_parser(kind: str) -> BeforeValidator:
    """A non-negative quantity that must carry its units (``"3 mm"``, not ``3``)."""
    _si, human = KINDS[kind]

    def one(value: Any) -> float:
        if not isinstance(value, str) or _is_bare_number(value):
            example = "'3 mm'" if kind == "length" else "'2 deg'"
            raise ValueError(f"needs units (got {value!r}, expected {human} such as {example})")
        return bounded_quantity(value, kind, nonnegative=True, upper=REQUIREMENT_MAX[kind])

    def parse(value: Any) -> tuple[float, float]:
        if isinstance(value, list | tuple):
            if len(value) != 2:
                raise ValueError(
                    f"expected one value (±) or [minus, plus], got {len(value)} values"
                )
            return one(value[0]), one(value[1])
        v = one(value)
        return v, v

    return BeforeValidator(parse)


def _pair_schema(kind: str) -> WithJsonSchema:
    return WithJsonSchema(
        {
            "anyOf": [{"type": "string"}, {"type": "array", "minItems": 2, "maxItems": 2}],
            "description": f"{KINDS[kind][1]} with units, ± or [minus, plus]",
        }
    )


def _is_bare_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


LengthPair = Annotated[tuple[float, float], _pair_parser("length"), _pair_schema("length")]
AnglePair = Annotated[tuple[float, float], _pair_parser("angle"), _pair_schema("angle")]


class BoxSpec(_Strict):
    """The required correction box: per axis ± or [minus, plus], or one translation / rotation."""

    x: LengthPair | None = None
    y: LengthPair | None = None
    z: LengthPair | None = None
    rx: AnglePair | None = None
    ry: AnglePair | None = None
    rz: AnglePair | None = None
    translation: LengthPair | None = Field(default=None, description="the same on x, y and z")
    rotation: AnglePair | None = Field(default=None, description="the same on rx, ry and rz")

    @model_validator(mode="after")
    def _one_form(self) -> BoxSpec:
        per_t = any(getattr(self, k) is not None for k in ("x", "y", "z"))
        per_r = any(getattr(self, k) is not None for k in ("rx", "ry", "rz"))
        if (per_t and self.translation is not None) or (per_r and self.rotation is not None):
            raise ValueError("give either per-axis values or translation/rotation, not both")
        return self

    def minus_plus(self) -> tuple[np.ndarray, np.ndarray]:
        """(6,) reach required in the − and + direction [m, m, m, rad, rad, rad]."""
        t_default, r_default = (0.003, 0.003), (math.radians(2.0),) * 2
        t = self.translation or t_default
        r = self.rotation or r_default
        pairs = [self.x or t, self.y or t, self.z or t, self.rx or r, self.ry or r, self.rz or r]
        arr = np.array(pairs, dtype=float)
        return arr[:, 0].copy(), arr[:, 1].copy()


def _tilt(value: Any) -> float:
    out = parse_quantity(value, "angle")
    if abs(math.degrees(out)) > MAX_TILT_DEG:
        raise ValueError(f"couch tilt beyond ±{MAX_TILT_DEG:g} deg (got {value!r})")
    return out


Tilt = Annotated[
    float,
    BeforeValidator(_tilt),
    WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}], "description": "an angle"}),
]


class PoseSpec(_Strict):
    """A head pose to hold: a couch tilt."""

    name: str = Field(pattern=NAME_PATTERN)
    couch_pitch_rad: Tilt = Field(
        default=0.0, alias="couch_pitch", description="about x, head end up > 0"
    )
    couch_roll_rad: Tilt = Field(
        default=0.0, alias="couch_roll", description="about y, left side down > 0"
    )


def _pose(value: Any) -> Any:
    if isinstance(value, str):
        if value not in NAMED_POSES:
            raise ValueError(
                f"unknown pose {value!r} (expected one of: {', '.join(NAMED_POSES)}, "
                f"or {{name, couch_pitch, couch_roll}})"
            )
        pitch, roll = NAMED_POSES[value]
        return {"name": value, "couch_pitch": pitch, "couch_roll": roll}
    return value


Pose = Annotated[PoseSpec, BeforeValidator(_pose)]


class StiffnessSpec(_Strict):
    """Holding-stiffness floor: a disturbance and the largest displacement it may cause."""

    force_n: NonNegativeForce = Field(default=5.0, alias="force")
    moment_nm: NonNegativeMoment = Field(default=0.25, alias="moment")
    max_translation_m: PositiveLength = Field(default=1e-3, alias="max_translation")
    max_rotation_rad: PositiveAngle = Field(default=math.radians(1.0), alias="max_rotation")


class HoldingSpec(_Strict):
    """How the operating point holds the head."""

    objective: Literal["peak-skin-pressure", "total-squeeze", "mid-range"] = "peak-skin-pressure"
    cone_margin: NonNegativeNumber = Field(
        default=0.2, description="friction-cone utilisation at most 1 - margin"
    )

    @field_validator("cone_margin")
    @classmethod
    def _below_one(cls, value: float) -> float:
        if value >= 1.0:
            raise ValueError(f"must be below 1 (got {value:g}: no friction left to hold with)")
        return value

    min_normal_force_n: PositiveForce = Field(default=0.1, alias="min_normal_force")


class RequirementsBlock(_Strict):
    """What the clinic needs (defaults: the bundled requirements, docs/requirements.md)."""

    correction_box: BoxSpec | None = Field(
        default=None, description="required corrections (default ±3 mm / ±2 deg on every axis)"
    )
    poses: list[Pose] = Field(
        default_factory=lambda: [PoseSpec(name="supine")], min_length=1, max_length=MAX_POSES
    )
    skin_pressure_max_pa: PositivePressure = Field(
        default=10e3, alias="skin_pressure_max", description="sustained skin pressure limit"
    )
    squeeze_max: PositiveNumber = Field(
        default=3.0, description="largest total normal force over the head weight"
    )
    stiffness: StiffnessSpec = Field(default_factory=StiffnessSpec)
    holding: HoldingSpec = Field(default_factory=HoldingSpec)

    @model_validator(mode="after")
    def _check(self) -> RequirementsBlock:
        names = [p.name for p in self.poses]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate pose names in {names}")
        return self

    def to_core(self) -> Any:
        """The numeric core's :class:`~iabcli.grasp.requirements.ClinicalRequirements`."""
        from ..grasp.operating import HoldObjective
        from ..grasp.requirements import ClinicalRequirements, Pose

        box = self.correction_box or BoxSpec()
        minus, plus = box.minus_plus()
        return ClinicalRequirements(
            box_minus=minus,
            box_plus=plus,
            poses=tuple(Pose(p.name, p.couch_pitch_rad, p.couch_roll_rad) for p in self.poses),
            skin_pressure_max_pa=self.skin_pressure_max_pa,
            squeeze_max=self.squeeze_max,
            disturbance_force_n=self.stiffness.force_n,
            disturbance_moment_nm=self.stiffness.moment_nm,
            max_translation_m=self.stiffness.max_translation_m,
            max_rotation_rad=self.stiffness.max_rotation_rad,
            objective=HoldObjective(self.holding.objective),
            cone_margin=self.holding.cone_margin,
            min_normal_force_n=self.holding.min_normal_force_n,
        )
