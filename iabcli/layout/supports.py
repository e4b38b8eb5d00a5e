"""The ``supports:`` section of layouts and candidate sets: passive contacts (issue 13 item 3).

::

    supports:
      - id: headrest
        kind: headrest                 # or cushion
        mount: [0 mm, -40 mm, -140 mm] # a point of the support's base, head frame
        axis: [0, 0, 1]                # its push direction, towards the head
        area: 60 cm^2                  # or radius: 4.4 cm
        stiffness: 10 kN/m             # or force_indentation: [[2 mm, 8 N], [5 mm, 30 N]]
        indentation: 5 mm              # how far the head sinks into it at the nominal pose

A support meets the head where its axis does (like an IAB), pushes with its force–indentation
curve and takes no pressure input; it enters the grasp matrix, stiffness, closure, operating
point and simulator, but not the control inputs. Its friction is the layout's ``contact``
friction; its skin pressure is its force over its area.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, WithJsonSchema, model_validator

from .units import bounded_quantity
from .validation import NAME_PATTERN

__all__ = ["SupportSpec", "with_supports"]


class _Strict(BaseModel):
    # the schema's settings (this module is imported by the schema, so it cannot import it)
    model_config = ConfigDict(
        extra="forbid", frozen=True, populate_by_name=True, str_strip_whitespace=True
    )


#: Largest value of each kind a support may carry (SI): their job is to refuse what no solver can
#: use (a 1e300 N/m cushion) with a line naming the key. Supports and table rows are few.
SUPPORT_MAX = {"length": 1.0, "area": 1.0, "stiffness": 1e9, "force": 1e4, "dimensionless": 1e6}
MAX_SUPPORTS = 16
MAX_TABLE_ROWS = 1000


def _positive_parser(kind: str) -> BeforeValidator:
    def parse(value: Any) -> float:
        return bounded_quantity(value, kind, positive=True, upper=SUPPORT_MAX[kind])

    return BeforeValidator(parse)


def _positive_schema(kind: str) -> WithJsonSchema:
    return WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}], "description": kind})


# Field types spelled as aliases (not built by a call in the annotation) so mypy can read them.
PositiveLength = Annotated[float, _positive_parser("length"), _positive_schema("length")]
PositiveStiffness = Annotated[float, _positive_parser("stiffness"), _positive_schema("stiffness")]
PositiveArea = Annotated[float, _positive_parser("area"), _positive_schema("area")]


def _vector(value: Any, kind: str) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ValueError(f"expected a list of 3 values, got {value!r}")
    out = []
    for i, v in enumerate(value):
        try:
            out.append(bounded_quantity(v, kind, magnitude=SUPPORT_MAX[kind]))
        except ValueError as exc:
            raise ValueError(f"component {i}: {exc}") from None
    return (out[0], out[1], out[2])


def _direction(value: Any) -> tuple[float, float, float]:
    v = np.array(_vector(value, "dimensionless"))
    norm = float(np.linalg.norm(v))
    if not norm > 1e-12:
        raise ValueError(f"must be a non-zero direction (got {value!r})")
    return tuple(float(c) for c in v / norm)  # type: ignore[return-value]


def _table(value: Any) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, list | tuple) or not value:
        raise ValueError("expected a list of [indentation, force] pairs")
    if len(value) > MAX_TABLE_ROWS:
        raise ValueError(f"too many rows (got {len(value)}, expected at most {MAX_TABLE_ROWS})")
    rows = []
    for i, row in enumerate(value):
        if not isinstance(row, list | tuple) or len(row) != 2:
            raise ValueError(f"row {i}: expected [indentation, force], got {row!r}")
        try:
            rows.append(
                (
                    bounded_quantity(row[0], "length", upper=SUPPORT_MAX["length"]),
                    bounded_quantity(row[1], "force", upper=SUPPORT_MAX["force"]),
                )
            )
        except ValueError as exc:
            raise ValueError(f"row {i}: {exc}") from None
    x = [r[0] for r in rows]
    f = [r[1] for r in rows]
    if x[0] <= 0 or any(b <= a for a, b in itertools.pairwise(x)):
        raise ValueError("indentations must be positive and increasing")
    if f[0] < 0 or any(b < a for a, b in itertools.pairwise(f)):
        raise ValueError("forces must be non-negative and non-decreasing")
    return tuple(rows)


def _json(kind: str) -> dict[str, Any]:
    return {
        "anyOf": [{"type": "array"}, {"type": "number"}, {"type": "string"}],
        "description": kind,
    }


class SupportSpec(_Strict):
    """One passive support: where it touches, how big, how stiff, how deep the head sinks in."""

    id: str = Field(pattern=NAME_PATTERN)
    kind: Literal["headrest", "cushion"] = "headrest"
    mount_m: Annotated[
        tuple[float, float, float],
        BeforeValidator(lambda v: _vector(v, "length")),
        WithJsonSchema(_json("3-vector of lengths")),
    ] = Field(alias="mount")
    axis: Annotated[
        tuple[float, float, float], BeforeValidator(_direction), WithJsonSchema(_json("direction"))
    ]
    area_m2: PositiveArea | None = Field(None, alias="area")
    radius_m: PositiveLength | None = Field(None, alias="radius")
    stiffness_n_per_m: PositiveStiffness | None = Field(None, alias="stiffness")
    force_indentation: (
        Annotated[
            tuple[tuple[float, float], ...],
            BeforeValidator(_table),
            WithJsonSchema(_json("[[indentation, force], ...]")),
        ]
        | None
    ) = Field(None, description="measured force–indentation curve")
    indentation_m: PositiveLength = Field(alias="indentation")

    @model_validator(mode="after")
    def _one_of_each(self) -> SupportSpec:
        if (self.area_m2 is None) == (self.radius_m is None):
            raise ValueError("give exactly one of area or radius")
        if (self.stiffness_n_per_m is None) == (self.force_indentation is None):
            raise ValueError("give exactly one of stiffness or force_indentation")
        return self

    @property
    def contact_area_m2(self) -> float:
        return self.area_m2 if self.area_m2 is not None else math.pi * self.radius_m**2  # type: ignore[operator]

    def force_model(self, standoff_m: float) -> Any:
        """The :class:`~iabcli.grasp.actuators.PassiveSupport` at the contact's standoff."""
        from ..grasp.actuators import PassiveSupport

        if self.force_indentation is not None:
            x = tuple(r[0] for r in self.force_indentation)
            f = tuple(r[1] for r in self.force_indentation)
        else:
            x, f = (1.0,), (float(self.stiffness_n_per_m),)  # type: ignore[arg-type]
        return PassiveSupport(
            standoff_m + self.indentation_m, x, f, math.sqrt(self.contact_area_m2 / math.pi)
        )


def with_supports(mech: Any, supports: list[SupportSpec], head: Any, source: Any) -> Any:
    """``mech`` with its passive supports appended (``actuated`` False, ``support_area_m2``).

    A support whose ray misses the head (or whose mount is inside it) names its line.
    """
    if not supports:
        return mech
    from ..geometry.contacts import ContactError, contacts_from_rays

    ids = [s.id for s in supports]
    mounts = np.array([s.mount_m for s in supports], dtype=float)
    axes = np.array([s.axis for s in supports], dtype=float)
    try:
        con = contacts_from_rays(head, mounts, axes, ids)
    except ContactError as exc:
        field = "mount" if "mount" in exc.reason else "axis"
        raise source.error(
            f"supports[{exc.index}].{field}", str(exc).replace("IAB", "support", 1)
        ) from None
    k, n = len(supports), mech.n
    radius = np.sqrt(np.array([s.contact_area_m2 for s in supports]) / math.pi)

    def cat(a: Any, b: Any) -> Any:
        return np.concatenate([np.asarray(a), np.asarray(b)])

    return replace(
        mech,
        ids=(*mech.ids, *ids),
        mounts_m=cat(mech.mounts_m, mounts),
        axes=cat(mech.axes, axes),
        points_m=cat(mech.points_m, con.points_m),
        frames=cat(mech.frames, con.frames),
        standoff_m=cat(mech.standoff_m, con.standoff_m),
        curvatures_per_m=cat(mech.curvatures_per_m, np.column_stack([con.k1, con.k2])),
        actuators=(
            *mech.actuators,
            *(s.force_model(float(con.standoff_m[i])) for i, s in enumerate(supports)),
        ),
        disc_radius_m=cat(mech.disc_radius_m, radius),
        thickness_m=cat(mech.thickness_m, np.zeros(k)),  # no membrane: no IAB inertia
        valves=cat(mech.valves if mech.valves.size else np.arange(n), np.full(k, -1)).astype(int),
        iab_density_kg_m3=cat(
            mech.iab_density_kg_m3 if mech.iab_density_kg_m3.size else np.zeros(n),
            np.zeros(k),
        ),
        actuated=cat(mech.actuated_mask, np.zeros(k, bool)),
        support_area_m2=cat(
            mech.support_area_m2 if mech.support_area_m2.size else np.full(n, np.nan),
            [s.contact_area_m2 for s in supports],
        ),
    )
