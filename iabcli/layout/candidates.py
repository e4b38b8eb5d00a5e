"""Candidate-site files for mechanism synthesis.

A candidates file has the sections of a layout that every synthesised layout shares (``head``,
``materials``, ``iab_types``, ``contact``, ``pressure``, ``correction_box``) plus:

- ``sites``: candidate IAB sites — id, anatomical ``region``, ``mount``, ``axis``, ``mirror``
  (the id of its partner across the mid-sagittal plane, or absent for a site on that plane), and
  the IAB ``types`` allowed there (default: all);
- ``count``: the range of IAB numbers to consider;
- ``sizes``: the ranges size synthesis may choose within: disc radius, wall thickness,
  standoff, ring stiffness ``ring_c4`` and the regulator's pressure floor / ceiling
  (``pressure_min`` / ``pressure_max``; values with units);
- ``supports``: passive supports as in a layout, each optionally ``optional: true`` (designs
  are judged with and without it) and with ``stiffness_range`` / ``area_range`` bounds the
  synthesis may choose within;
- ``requirements``: the DOFs to control, whether the head must be held (force closure and/or
  static feasibility under gravity), the minimum quality, and the correction box;
- ``objective``: what synthesis ranks layouts by.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, WithJsonSchema, model_validator

from ..errors import InputError, raise_all, sorted_errors
from .requirements import RequirementsBlock, _is_bare_number
from .schema import (
    MODULUS_MAX_PA,
    NAME_PATTERN,
    Count,
    Direction,
    Length,
    MechanismSections,
    Point,
    Quality,
    _Strict,
)
from .supports import SupportSpec
from .textfile import InputKind
from .units import KINDS, bounded_quantity
from .validation import validate_model
from .yamlsource import SourceMap

REGIONS = (
    "occiput",
    "neck",
    "temple",
    "forehead",
    "chin",
    "vertex",
    "parietal",
    "cheek",
    "jaw",
    "mastoid",
    "nose-bridge",
)
Dof = Literal["x", "y", "z", "rx", "ry", "rz"]
#: Most candidate sites a file may list (synthesis enumerates subsets of them).
MAX_SITES = 256
DOF_NAMES: tuple[Dof, ...] = ("x", "y", "z", "rx", "ry", "rz")


class Site(_Strict):
    """A candidate IAB site."""

    id: str = Field(pattern=NAME_PATTERN)
    region: str = Field(description=f"anatomical region, one of: {', '.join(REGIONS)}")
    mount_m: Point = Field(alias="mount")
    axis: Direction
    mirror: str | None = Field(None, description="id of the mirror-image site (x -> -x), if any")
    types: list[str] | None = Field(None, description="IAB types allowed here (default: all)")


class CountRange(_Strict):
    min: Count = 1
    max: Count


class Range(_Strict):
    """A closed interval [lo, hi] of a length."""

    lo_m: Length = Field(alias="min")
    hi_m: Length = Field(alias="max")


#: Upper ends of the design-space bounds (SI), as the layout schema's: a modulus, a support's
#: stiffness and its contact area.
_UNITS_MAX = {"pressure": MODULUS_MAX_PA, "stiffness": 1e9, "area": 1.0}


def _with_units(kind: str, example: str) -> BeforeValidator:
    """A positive quantity that must carry its units (``"1 kPa"``, not ``1000``): a bare number
    in a pressure or stiffness bound is too easily meant in psi or kPa."""
    human = KINDS[kind][1]

    def parse(value: Any) -> float:
        if not isinstance(value, str) or _is_bare_number(value):
            raise ValueError(f"needs units (got {value!r}, expected {human} such as {example!r})")
        return bounded_quantity(value, kind, positive=True, upper=_UNITS_MAX[kind])

    return BeforeValidator(parse)


def _units_schema(kind: str) -> WithJsonSchema:
    return WithJsonSchema({"type": "string", "description": f"{KINDS[kind][1]} with units"})


# Field types spelled as aliases so mypy can read them.
PressureWithUnits = Annotated[
    float, _with_units("pressure", "1 kPa"), _units_schema("pressure")
]  # fmt: skip
StiffnessWithUnits = Annotated[
    float, _with_units("stiffness", "10 kN/m"), _units_schema("stiffness")
]  # fmt: skip
AreaWithUnits = Annotated[
    float, _with_units("area", "60 cm^2"), _units_schema("area")
]  # fmt: skip


class PressureRange(_Strict):
    """A closed interval [lo, hi] of a pressure (or modulus), with units."""

    lo_pa: PressureWithUnits = Field(alias="min")
    hi_pa: PressureWithUnits = Field(alias="max")


class StiffnessRange(_Strict):
    lo_n_per_m: StiffnessWithUnits = Field(alias="min")
    hi_n_per_m: StiffnessWithUnits = Field(alias="max")


class AreaRange(_Strict):
    lo_m2: AreaWithUnits = Field(alias="min")
    hi_m2: AreaWithUnits = Field(alias="max")


class Sizes(_Strict):
    """Ranges size synthesis may choose within (defaults: the paper's 2.75 +- 0.5 cm etc.)."""

    radius: Range = Field(default_factory=lambda: Range(min=0.0225, max=0.035))
    thickness: Range = Field(default_factory=lambda: Range(min=0.002, max=0.003))
    standoff: Range | None = Field(
        None, description="standoff range, if sites may move along their axis"
    )
    ring_c4: PressureRange | None = Field(
        None,
        description="ring (fabric mesh) stiffness C4 range, one value per design; absent: each "
        "IAB type's own",
    )
    pressure_min: PressureRange | None = Field(
        None, description="range of the regulator's pressure floor; absent: pressure.min"
    )
    pressure_max: PressureRange | None = Field(
        None, description="range of the regulator's pressure ceiling; absent: pressure.max"
    )


class CandidateSupport(SupportSpec):
    """A passive support a design may use: optionally optional, optionally with bounds."""

    optional: bool = Field(
        False, strict=True, description="judge designs with and without this support"
    )
    stiffness_range: StiffnessRange | None = Field(
        None, description="stiffness bounds the synthesis may choose within (linear supports)"
    )
    area_range: AreaRange | None = Field(
        None, description="contact-area bounds the synthesis may choose within"
    )

    @model_validator(mode="after")
    def _bounded_linear(self) -> CandidateSupport:
        if self.stiffness_range is not None and self.force_indentation is not None:
            raise ValueError("stiffness_range needs a linear stiffness, not force_indentation")
        return self


class MinQuality(_Strict):
    sigma_min_mm: Quality = Field(
        default=0.0,
        description="smallest translational singular value of M over the pressure ranges, mm",
    )
    sigma_min_deg: Quality = Field(
        default=0.0,
        description="smallest rotational singular value of M over the pressure ranges, deg",
    )


class Requirements(RequirementsBlock):
    """The clinical requirements (:class:`~.requirements.RequirementsBlock`) plus what number
    synthesis screens by."""

    dofs: list[Literal["x", "y", "z", "rx", "ry", "rz"]] = Field(
        default_factory=lambda: list(DOF_NAMES), description="DOFs the layout must control"
    )
    hold: Literal["closure", "gravity", "both", "none"] = Field(
        "gravity",
        description="force closure, static feasibility under gravity within the pressure "
        "limits, both, or neither",
    )
    min_quality: MinQuality = Field(default_factory=MinQuality)
    workspace: bool = Field(
        False, strict=True, description="require the correction box to be reachable"
    )


class Candidates(MechanismSections):
    """A candidates file: the sections a layout has, with candidate sites instead of IABs."""

    sites: list[Site] = Field(min_length=1)
    supports: list[CandidateSupport] = Field(  # type: ignore[assignment]
        default_factory=list,
        description="passive supports: headrest, cushion (optional, bounded: synthesis chooses)",
    )
    count: CountRange
    sizes: Sizes = Field(default_factory=lambda: Sizes.model_validate({}))
    requirements: Requirements = Field(default_factory=lambda: Requirements.model_validate({}))
    objective: Literal["sigma_min", "isotropy", "peak_pressure", "yoshikawa"] = "sigma_min"
    keep: Count = Field(5, description="how many ranked layouts to write")


@dataclass(frozen=True)
class LoadedCandidates:
    """A validated candidates file."""

    candidates: Candidates
    path: Path
    sha256: str
    source: SourceMap
    mesh_path: Path | None = None

    def summary(self) -> str:
        c = self.candidates
        regions = sorted({s.region for s in c.sites})
        return (
            f"candidates {c.name!r}: {len(c.sites)} sites in {len(regions)} regions "
            f"({', '.join(regions)}), {c.count.min}-{c.count.max} IABs"
        )

    def error(self, key: str, message: str) -> InputError:
        return self.source.error(key, message)


def load_candidates(path: str | Path) -> LoadedCandidates:
    """Read, validate and cross-check a candidates file.

    Raises
    ------
    InputError
        ``FILE:LINE: key.path: message`` for the first problem: unknown keys, unknown region,
        missing or asymmetric mirror partner, empty or inverted ranges, a count range larger than
        the number of sites, unknown IAB types or materials.
    """
    from .loader import _check, read_yaml_input  # the shared head / material / pressure checks

    path = Path(path)
    data, source, sha256 = read_yaml_input(path, InputKind.CANDIDATES)
    cand = validate_model(Candidates, data, source)
    src = source
    errs: list[InputError] = []
    if len(cand.sites) > MAX_SITES:
        errs.append(
            src.error(
                "sites", f"too many sites (got {len(cand.sites)}, expected at most {MAX_SITES})"
            )
        )
    ids: dict[str, int] = {}
    for i, site in enumerate(cand.sites):
        if site.id in ids:
            errs.append(
                src.error(
                    f"sites[{i}].id",
                    f"duplicate site id {site.id!r} (first at sites[{ids[site.id]}])",
                )
            )
        ids.setdefault(site.id, i)
        if site.region not in REGIONS:
            errs.append(
                src.error(
                    f"sites[{i}].region",
                    f"unknown region {site.region!r} (expected one of: {', '.join(REGIONS)})",
                )
            )
        for t in site.types or []:
            if t not in cand.iab_types:
                errs.append(
                    src.error(
                        f"sites[{i}].types",
                        f"unknown IAB type {t!r} (expected one of: {', '.join(cand.iab_types)})",
                    )
                )
        if site.types is not None and not site.types:
            errs.append(
                src.error(
                    f"sites[{i}].types", "empty list of allowed types (expected at least one)"
                )
            )
    for i, site in enumerate(cand.sites):
        if site.mirror is None:
            if abs(site.mount_m[0]) > 1e-6 or abs(site.axis[0]) > 1e-6:
                errs.append(
                    src.error(
                        f"sites[{i}].mirror",
                        f"site {site.id!r} is off the mid-sagittal plane "
                        f"(x = {site.mount_m[0]:g} m) but names no mirror partner",
                    )
                )
            continue
        if site.mirror not in ids:
            errs.append(
                src.error(
                    f"sites[{i}].mirror",
                    f"mirror partner {site.mirror!r} is not a site (expected one of the site ids)",
                )
            )
            continue
        partner = cand.sites[ids[site.mirror]]
        if partner.mirror != site.id:
            errs.append(
                src.error(
                    f"sites[{i}].mirror",
                    f"mirror partner {site.mirror!r} does not name "
                    f"{site.id!r} back (got {partner.mirror!r})",
                )
            )
            continue
        flip = np.array([-1.0, 1.0, 1.0])
        if not np.allclose(
            np.array(site.mount_m) * flip, partner.mount_m, atol=1e-4
        ) or not np.allclose(np.array(site.axis) * flip, partner.axis, atol=1e-3):
            errs.append(
                src.error(
                    f"sites[{i}].mirror",
                    f"site {site.id!r} and {site.mirror!r} are not mirror "
                    f"images (expected mount and axis equal with x negated, within 0.1 mm / 1e-3)",
                )
            )
        if partner.region != site.region:
            errs.append(
                src.error(
                    f"sites[{i}].mirror",
                    f"mirror partner {site.mirror!r} is in region "
                    f"{partner.region!r}, not {site.region!r}",
                )
            )
    if cand.count.min > cand.count.max:
        errs.append(
            src.error(
                "count.min", f"empty count range (got min {cand.count.min} > max {cand.count.max})"
            )
        )
    if cand.count.max > len(cand.sites):
        errs.append(
            src.error(
                "count.max",
                f"count range larger than the sites (got max {cand.count.max}, "
                f"expected at most {len(cand.sites)} sites)",
            )
        )
    for key in ("radius", "thickness", "standoff"):
        rng = getattr(cand.sizes, key)
        if rng is not None and rng.lo_m > rng.hi_m:
            errs.append(
                src.error(
                    f"sizes.{key}.min", f"empty range (got min {rng.lo_m:g} m > max {rng.hi_m:g} m)"
                )
            )
    for key in ("ring_c4", "pressure_min", "pressure_max"):
        prng = getattr(cand.sizes, key)
        if prng is not None and prng.lo_pa > prng.hi_pa:
            errs.append(
                src.error(
                    f"sizes.{key}.min",
                    f"empty range (got min {prng.lo_pa:g} Pa > max {prng.hi_pa:g} Pa)",
                )
            )
    errs.extend(_pressure_range_errors(cand, src))
    for i, sup in enumerate(cand.supports):
        for key, lo, hi, unit in (
            ("stiffness_range", "lo_n_per_m", "hi_n_per_m", "N/m"),
            ("area_range", "lo_m2", "hi_m2", "m^2"),
        ):
            brng = getattr(sup, key)
            if brng is not None and getattr(brng, lo) > getattr(brng, hi):
                errs.append(
                    src.error(
                        f"supports[{i}].{key}.min",
                        f"empty range (got min {getattr(brng, lo):g} {unit} > max "
                        f"{getattr(brng, hi):g} {unit})",
                    )
                )
    if cand.sizes.thickness.hi_m >= cand.sizes.radius.lo_m:
        errs.append(
            src.error(
                "sizes.thickness.max",
                "thickness range reaches the radius range (expected thickness < radius)",
            )
        )
    try:
        mesh_path = _check(cand, src, path)
    except InputError as exc:
        errs.append(exc)
        mesh_path = None
    raise_all(sorted_errors(errs))
    return LoadedCandidates(
        candidates=cand, path=path, sha256=sha256, source=source, mesh_path=mesh_path
    )


def _pressure_range_errors(cand: Candidates, src: SourceMap) -> list[InputError]:
    """The pressure floor's range must stay below the ceiling's (or ``pressure.max``), and the
    ceiling's above the floor's (or ``pressure.min``)."""
    sz, errs = cand.sizes, []
    floor_lo = sz.pressure_min.lo_pa if sz.pressure_min else cand.pressure.min_pa
    ceiling_hi = sz.pressure_max.hi_pa if sz.pressure_max else cand.pressure.max_pa
    if sz.pressure_min is not None and sz.pressure_min.lo_pa >= ceiling_hi:
        errs.append(
            src.error(
                "sizes.pressure_min.min",
                f"floor range starts at or above the highest ceiling (got {sz.pressure_min.lo_pa:g}"
                f" Pa >= {ceiling_hi:g} Pa)",
            )
        )
    if sz.pressure_max is not None and sz.pressure_max.hi_pa <= floor_lo:
        errs.append(
            src.error(
                "sizes.pressure_max.max",
                f"ceiling range ends at or below the lowest floor (got {sz.pressure_max.hi_pa:g}"
                f" Pa <= {floor_lo:g} Pa)",
            )
        )
    return errs


def candidates_json_schema() -> dict[str, Any]:
    """JSON Schema of the candidates file (YAML key names)."""
    schema = Candidates.model_json_schema(by_alias=True, mode="validation")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "iab candidates"
    return schema


__all__ = [
    "REGIONS",
    "CandidateSupport",
    "Candidates",
    "LoadedCandidates",
    "Site",
    "candidates_json_schema",
    "load_candidates",
]
